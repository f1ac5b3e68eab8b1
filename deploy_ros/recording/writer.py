"""RunWriter: the MCAP file of one run, ROS 2 profile, written by a thread of its own.

Subscriber callbacks only append raw CDR bytes to a bounded queue (submit never waits: a full
queue drops the message and counts it); the thread wakes every DRAIN_PERIOD_S, compresses and
writes what is queued (batches, so no thread switch per message). close() writes the rest and
the summary section (schemas, channels, statistics, chunk and metadata indexes), so the file of
a normal stop is complete and indexed.
"""
from __future__ import annotations

import re
import threading
from collections import Counter, deque
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import NamedTuple

from mcap.well_known import MessageEncoding, Profile
from mcap.writer import CompressionType, Writer

from deploy_ros.recording.schema import SCHEMA_ENCODING, message_definition

RUN_METADATA = "deploy_ros.run"
LAUNCH_CONFIG_METADATA = "deploy_ros.configuration"  # the record name recorded runs carry
STRUCTURE_METADATA = "deploy_ros.structure"
SEQUENCE_METADATA = "deploy_ros.sequence"
RECORDING_METADATA = "deploy_ros.recording"
"""Names of the metadata records: run identity; the embedded launch config, structure
parameter and sequence files ({"path", "content"}); the recorder's statistics (written at close)."""

LIBRARY = "deploy_ros recorder"
QUEUE_SIZE = 20_000  # messages: ~2 min of every topic at the planned rates
DRAIN_PERIOD_S = 0.05
CHUNK_SIZE = 256 * 1024  # bytes: what a killed recorder can lose (~1 s at the planned rates)
_RUN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class _Message(NamedTuple):
    channel_id: int
    topic: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int


class _Metadata(NamedTuple):
    name: str
    data: dict


def run_file_path(directory: str | Path, run_name: str, start: datetime) -> Path:
    """directory/<run_name>-<UTC start, YYYYmmddTHHMMSSZ>.mcap; ValueError for an unsafe name."""
    if not _RUN_NAME.match(run_name):
        raise ValueError(f"run name {run_name!r}: use letters, digits, '_', '.' or '-' (not first)")
    stamp = start.astimezone(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return Path(directory) / f"{run_name}-{stamp}.mcap"


@dataclass
class RecordingStats:
    """Messages written and dropped (queue full or writer failed) per topic."""

    written: Counter = field(default_factory=Counter)
    dropped: Counter = field(default_factory=Counter)


class RunWriter:
    """Writes the messages of `topics` ((name, "pkg/msg/Type") pairs) to a new MCAP file at `path`."""

    def __init__(self, path: str | Path, topics, definition=message_definition,
                 queue_size: int = QUEUE_SIZE, chunk_size: int = CHUNK_SIZE):
        self.path = Path(path)
        self.stats = RecordingStats()
        self.error: Exception | None = None
        definitions = {type_name: definition(type_name) for _, type_name in topics}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.path, "xb")  # never overwrite another run
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=Profile.ROS2, library=LIBRARY)
        schema_ids = {type_name: self._writer.register_schema(type_name, SCHEMA_ENCODING, text.encode())
                      for type_name, text in definitions.items()}
        self._channels = {name: self._writer.register_channel(name, MessageEncoding.CDR, schema_ids[type_name])
                          for name, type_name in topics}
        self._queue: deque = deque()
        self._queue_size = queue_size
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._drain, name="mcap-writer", daemon=True)
        self._thread.start()

    def submit(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int, sequence: int = 0) -> bool:
        """Queue one serialized message; False (and counted as dropped) when it cannot be kept."""
        if self.error is None and len(self._queue) < self._queue_size:
            self._queue.append(_Message(self._channels[topic], topic, data, log_time_ns, publish_time_ns,
                                        sequence & 0xFFFFFFFF))
            return True
        self.stats.dropped[topic] += 1
        return False

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Queue a metadata record (written in order with the messages; never dropped)."""
        self._queue.append(_Metadata(name, {key: str(value) for key, value in data.items()}))

    def close(self) -> RecordingStats:
        """Write what is queued and the summary, and close the file; raises what made writing fail."""
        self._stop.set()
        self._thread.join()
        try:
            if self.error is None:
                self._writer.finish()
        finally:
            self._stream.close()
        if self.error is not None:
            raise self.error
        return self.stats

    def _drain(self) -> None:
        while True:
            stopping = self._stop.wait(DRAIN_PERIOD_S)
            while self._queue:
                item = self._queue.popleft()
                if self.error is None:
                    try:
                        self._write(item)
                        continue
                    except Exception as error:  # disk full, I/O error: stop writing, count the rest dropped
                        self.error = error
                if isinstance(item, _Message):
                    self.stats.dropped[item.topic] += 1
            if stopping:
                return

    def _write(self, item) -> None:
        if isinstance(item, _Metadata):
            self._writer.add_metadata(item.name, item.data)
            return
        self._writer.add_message(item.channel_id, item.log_time_ns, item.data, item.publish_time_ns, item.sequence)
        self.stats.written[item.topic] += 1
