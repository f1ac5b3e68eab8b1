"""File writes that survive a crash: the sequence file, the journal and the actuators' state files
must never be half written."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path


def fsync_directory(directory: Path) -> None:
    """Make a create or rename inside `directory` durable (the entry lives in the directory)."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_text_atomically(path: Path, text: str) -> None:
    """Replace `path` with `text` all at once: temp file in the same directory, fsync, rename."""
    path = Path(path)
    fd, temp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as temp:
            temp.write(text)
            temp.flush()
            os.fsync(temp.fileno())
        os.replace(temp_name, path)
    except BaseException:
        Path(temp_name).unlink(missing_ok=True)
        raise
    fsync_directory(path.parent)


class StateFile:
    """A small JSON document that `save` replaces atomically (write_text_atomically): after a
    crash the file holds the last document saved, whole, or is absent if none ever was."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def load(self) -> dict | None:
        """The saved document, or None; ValueError when it exists but cannot be used (refuse, never guess)."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except OSError as error:
            raise ValueError(f"cannot read state file {self.path}: {error.strerror}") from None
        try:
            document = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"state file {self.path} is not valid JSON: {error}") from None
        if not isinstance(document, dict):
            raise ValueError(f"state file {self.path} does not hold a JSON object")
        return document

    def save(self, document: dict) -> None:
        """Replace the file with `document`, durably, before returning."""
        write_text_atomically(self.path, json.dumps(document, sort_keys=True))
