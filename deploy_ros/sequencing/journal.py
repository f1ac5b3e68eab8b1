"""Durable append-only journal of a deployment: what was commanded and acknowledged, crash-proof.

One JSON object per line, each flushed and fsync'd before `append` returns, so a record the
sequencer wrote before handing out a command survives any crash after it. Every record has
`seq` (0, 1, 2, ... with no gap), `type`, `t` (the sequencer's clock, s), the fields of its type
(RECORD_FIELDS) and `crc` (CRC-32 of the record's canonical JSON without `crc`). A torn last line
(a crash mid-write) is tolerated, reported and cut off on open; any other damage is refused.

One writer at a time: `Journal.open` takes an exclusive lock (flock) on the lock file
`<journal>.lock` beside the journal, holding the opener's pid, and `close` releases it. A second
opener, in this process or another, is refused with a JournalError naming the holder, before it
reads or changes anything. The kernel drops the lock when its holder dies, however it dies, so a
restart after a crash (even SIGKILL) opens the journal again; the lock file itself stays.
"""
from __future__ import annotations

import fcntl
import json
import os
import zlib
from dataclasses import dataclass, replace
from pathlib import Path

from deploy_ros.model.durable import fsync_directory
from deploy_ros.model.messages import RELEASED_RESULTS, AckResult
from deploy_ros.sequencing.sequence import Sequence

RECORD_FIELDS = {
    "OPEN": {"sequence_id": str, "sequence_checksum": str},
    "STEP_STARTED": {"step_index": int, "step_id": str},
    "ARM_SENT": {"step_index": int, "set_id": str, "actuator_id": str, "command_id": int},
    "FIRE_SENT": {"step_index": int, "set_id": str, "actuator_id": str, "command_id": int},
    "DISARM_SENT": {"step_index": int, "set_id": str, "actuator_id": str, "command_id": int},
    "COIL_SENT": {"step_index": int, "action": int, "command_id": int},
    "ACK": {"step_index": int, "actuator_id": str, "command_id": int, "action": int, "result": int,
            "reason": str},
    "SET_RELEASED": {"step_index": int, "set_id": str},
    "STEP_DONE": {"step_index": int, "step_id": str},
    "HOLD": {"step_index": int, "reason": str},
    "RESUME": {"step_index": int},
    "ABORT": {"step_index": int, "reason": str},
    "COMPLETE": {},
}
"""Every record type and its fields (besides seq, type, t, crc). OPEN starts each run of a sequencer."""

SENT_TYPES = ("ARM_SENT", "FIRE_SENT", "DISARM_SENT", "COIL_SENT")


class JournalError(Exception):
    """The journal cannot be used: unreadable, corrupt, of another sequence, in use by another
    opener (JournalInUse), or a write failed."""


class JournalInUse(JournalError):
    """Another open Journal (another sequencer) holds the journal's lock."""


LOCK_SUFFIX = ".lock"
"""The lock file of a journal is its path with this appended."""


def journal_name(sequence: Sequence) -> str:
    """The journal file of a sequence, `<sequence id>-<checksum prefix>.jsonl`: one per sequence
    version, so a restart with the same sequence reopens (resumes) it."""
    return f"{sequence.id}-{sequence.checksum.removeprefix('sha256:')[:12]}.jsonl"


@dataclass(frozen=True)
class UnconfirmedFire:
    """A FIRE whose outcome is unknown: no acknowledgement, or FAILED, and no later release."""

    step_index: int
    actuator_id: str
    command_id: int


@dataclass(frozen=True)
class JournalState:
    """What a journal says happened, as needed to restart without firing anything twice."""

    sequence_id: str
    sequence_checksum: str
    record_count: int
    completed_steps: tuple[int, ...]
    released_sets: tuple[str, ...]
    released_actuators: frozenset[str]
    fired_actuators: frozenset[str]
    unconfirmed_fires: tuple[UnconfirmedFire, ...]
    last_command_id: int
    complete: bool
    last_run_abort_reason: str
    torn_tail: str

    @classmethod
    def empty(cls, sequence_id: str, sequence_checksum: str) -> JournalState:
        """The state of a journal with no records yet."""
        return cls(sequence_id, sequence_checksum, 0, (), (), frozenset(), frozenset(), (), 0, False, "", "")


def _record_crc(record: dict) -> int:
    """CRC-32 of a record's canonical JSON, `crc` left out."""
    body = {key: value for key, value in record.items() if key != "crc"}
    return zlib.crc32(json.dumps(body, sort_keys=True, separators=(",", ":")).encode("utf-8"))


def _encode(record: dict) -> bytes:
    """One journal line, crc included."""
    return (json.dumps({**record, "crc": _record_crc(record)}, separators=(",", ":")) + "\n").encode("utf-8")


def _parse_line(line: bytes, seq: int) -> dict:
    """Decode and check one complete line; ValueError says what is wrong with it."""
    record = json.loads(line.decode("utf-8"))
    if not isinstance(record, dict):
        raise ValueError("not a JSON object")
    if record.get("crc") != _record_crc(record):
        raise ValueError("checksum (crc) does not match the record")
    if record.get("seq") != seq:
        raise ValueError(f"record number {record.get('seq')!r} where {seq} was expected")
    fields = RECORD_FIELDS.get(record.get("type"))
    if fields is None:
        raise ValueError(f"unknown record type {record.get('type')!r}")
    if not isinstance(record.get("t"), (int, float)):
        raise ValueError("time 't' is missing or not a number")
    for name, kind in fields.items():
        if not isinstance(record.get(name), kind) or isinstance(record.get(name), bool):
            raise ValueError(f"field {name!r} is missing or not {kind.__name__}")
    return record


class _Replay:
    """Accumulates records in order into a JournalState, refusing sequences no sequencer writes."""

    def __init__(self):
        self.sequence_id = self.sequence_checksum = ""
        self.count = 0
        self.completed: list[int] = []
        self.released_sets: list[str] = []
        self.released: set[str] = set()
        self.sent: dict[int, dict] = {}
        self.acks: dict[int, dict] = {}
        self.last_command_id = 0
        self.complete = False
        self.abort_reason = ""

    def add(self, record: dict) -> None:
        """Apply one checked record; ValueError when it contradicts the records before it."""
        kind = record["type"]
        if self.count == 0 and kind != "OPEN":
            raise ValueError("the first record is not OPEN")
        self.count += 1
        if kind == "OPEN":
            if self.sequence_checksum and record["sequence_checksum"] != self.sequence_checksum:
                raise ValueError("OPEN of another sequence in the middle of the journal")
            self.sequence_id, self.sequence_checksum = record["sequence_id"], record["sequence_checksum"]
            self.abort_reason = ""
        elif kind in SENT_TYPES:
            if record["command_id"] <= self.last_command_id:
                raise ValueError(f"command_id {record['command_id']} does not increase")
            self.last_command_id = record["command_id"]
            self.sent[record["command_id"]] = record
        elif kind == "ACK":
            command = self.sent.get(record["command_id"])
            if command is None or command.get("actuator_id") != record["actuator_id"]:
                raise ValueError(f"ACK of command {record['command_id']} that no journal record sent")
            if record["command_id"] in self.acks:
                raise ValueError(f"second ACK of command {record['command_id']}")
            self.acks[record["command_id"]] = record
            if record["result"] in RELEASED_RESULTS:
                self.released.add(record["actuator_id"])
        elif kind == "SET_RELEASED":
            if record["set_id"] in self.released_sets:
                raise ValueError(f"set {record['set_id']!r} released twice")
            self.released_sets.append(record["set_id"])
        elif kind == "STEP_DONE":
            if record["step_index"] != len(self.completed):
                raise ValueError(f"step {record['step_index']} done out of order")
            self.completed.append(record["step_index"])
        elif kind == "ABORT":
            self.abort_reason = record["reason"]
        elif kind == "COMPLETE":
            self.complete = True

    def state(self, torn_tail: str) -> JournalState:
        """The JournalState of everything added so far."""
        fires = [r for r in self.sent.values() if r["type"] == "FIRE_SENT"]
        unconfirmed = {}
        for fire in fires:
            ack = self.acks.get(fire["command_id"])
            if fire["actuator_id"] not in self.released and (ack is None or ack["result"] == AckResult.FAILED):
                unconfirmed[fire["actuator_id"]] = UnconfirmedFire(
                    fire["step_index"], fire["actuator_id"], fire["command_id"])
        return JournalState(
            sequence_id=self.sequence_id, sequence_checksum=self.sequence_checksum,
            record_count=self.count, completed_steps=tuple(self.completed),
            released_sets=tuple(self.released_sets), released_actuators=frozenset(self.released),
            fired_actuators=frozenset(f["actuator_id"] for f in fires),
            unconfirmed_fires=tuple(unconfirmed.values()), last_command_id=self.last_command_id,
            complete=self.complete, last_run_abort_reason=self.abort_reason, torn_tail=torn_tail)


def _replay_bytes(data: bytes, path: Path) -> tuple[JournalState, int]:
    """Replay journal bytes; the state and the length of the intact part (a torn tail excluded)."""
    lines = data.split(b"\n")
    torn = lines.pop()  # b"" when the data ends with a newline, as every complete record does
    replay = _Replay()
    for number, line in enumerate(lines):
        try:
            replay.add(_parse_line(line, number))
        except (ValueError, UnicodeDecodeError) as error:
            raise JournalError(f"journal {path} is corrupt at line {number + 1}: {error}") from None
    torn_tail = (f"dropped a torn last record ({len(torn)} bytes at line {len(lines) + 1}), "
                 f"left by a crash while it was being written") if torn else ""
    return replay.state(torn_tail), len(data) - len(torn)


def replay(path: str | Path) -> JournalState:
    """Read a journal into a JournalState; JournalError when it is unreadable or corrupt."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise JournalError(f"cannot read journal {path}: {error}") from None
    return _replay_bytes(data, path)[0]


def lock_path(path: str | Path) -> Path:
    """The lock file of the journal at `path` (beside it, symbolic links resolved)."""
    path = Path(os.path.realpath(path))
    return path.with_name(path.name + LOCK_SUFFIX)


def _holder(fd: int) -> str:
    """Who holds the lock, as its lock file says."""
    try:
        text = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
    except OSError:
        text = ""
    if not text.isdigit():
        return "its pid is not written yet"
    return f"pid {text}" + (", this process" if int(text) == os.getpid() else "")


def _lock(path: Path):
    """Take the journal's lock (without waiting) and write this pid into the lock file; the open
    lock file, whose closing (or the process's end) releases the lock. JournalInUse when another
    opener holds it: nothing is changed then."""
    lock = lock_path(path)
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as error:
        raise JournalError(f"cannot open the lock file {lock} of journal {path}: {error}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _holder(fd)
        os.close(fd)
        raise JournalInUse(
            f"journal {path} is in use by another sequencer ({holder}; lock file {lock}); "
            f"two sequencers must not share a journal: stop the other or use another journal_dir") from None
    except OSError as error:
        os.close(fd)
        raise JournalError(f"cannot lock journal {path} ({lock}): {error}") from None
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
    except OSError as error:
        os.close(fd)
        raise JournalError(f"cannot write the lock file {lock} of journal {path}: {error}") from None
    return os.fdopen(fd, "r+b", buffering=0)


class Journal:
    """An open journal of one sequence; `state` is what it held before this run opened it.
    It holds the journal's lock until `close`."""

    def __init__(self, path: Path, file, state: JournalState, lock=None):
        self.path = path
        self.state = state
        self._file = file
        self._lock = lock  # the open lock file (see _lock)
        self._next_seq = state.record_count
        self._broken = ""

    @classmethod
    def open(cls, path: str | Path, sequence: Sequence, now: float) -> Journal:
        """Create or reopen the journal of `sequence` and record this run's OPEN.

        Refuses (JournalError) a corrupt journal or one of another sequence, and (JournalInUse)
        one another Journal holds open; cuts off a torn tail. The Journal holds the lock until
        `close`; on a refusal nothing stays locked.
        """
        path = Path(path)
        lock = _lock(path)
        try:
            return cls._open_locked(path, sequence, now, lock)
        except BaseException:
            lock.close()  # releases the lock
            raise

    @classmethod
    def _open_locked(cls, path: Path, sequence: Sequence, now: float, lock) -> Journal:
        try:
            data = path.read_bytes() if path.exists() else None
        except OSError as error:
            raise JournalError(f"cannot read journal {path}: {error}") from None
        if data is None:
            state, intact_length = JournalState.empty(sequence.id, sequence.checksum), 0
        else:
            state, intact_length = _replay_bytes(data, path)
            if state.record_count and state.sequence_checksum != sequence.checksum:
                raise JournalError(
                    f"journal {path} belongs to sequence {state.sequence_id!r} ({state.sequence_checksum}), "
                    f"not to {sequence.id!r} ({sequence.checksum}); use a new journal file for a new sequence")
            if not state.record_count:
                state = replace(JournalState.empty(sequence.id, sequence.checksum), torn_tail=state.torn_tail)
        try:
            file = open(path, "ab")
            if data is not None and intact_length < len(data):
                file.truncate(intact_length)
                os.fsync(file.fileno())
            fsync_directory(path.parent)
        except OSError as error:
            raise JournalError(f"cannot open journal {path} for writing: {error}") from None
        journal = cls(path, file, state, lock)
        try:
            journal.append("OPEN", now, sequence_id=sequence.id, sequence_checksum=sequence.checksum)
        except BaseException:
            file.close()
            raise
        return journal

    def append(self, record_type: str, now: float, **fields) -> None:
        """Write one record durably (flushed and fsync'd) before returning; JournalError if it cannot."""
        expected = RECORD_FIELDS[record_type]
        if set(fields) != set(expected):
            raise ValueError(f"{record_type} record needs fields {sorted(expected)}, got {sorted(fields)}")
        if self._broken:
            raise JournalError(f"journal {self.path} is unusable after an earlier failure: {self._broken}")
        record = {"seq": self._next_seq, "type": record_type, "t": now, **fields}
        try:
            self._file.write(_encode(record))
            self._file.flush()
            os.fsync(self._file.fileno())
        except (OSError, ValueError) as error:
            self._broken = str(error)
            raise JournalError(f"cannot write journal {self.path}: {error}") from None
        self._next_seq += 1

    def close(self) -> None:
        """Close the file and release the lock; later appends fail. Closing twice does nothing."""
        self._file.close()
        if self._lock is not None:
            self._lock.close()  # releases the lock; the file stays (removing it would race an opener)
