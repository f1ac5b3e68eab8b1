"""HMAC-SHA256 authentication of ReleaseCommand and CoilCommand, the key file, and the gate
every actuator applies before acting on a command (issue 8: only the sequencer may fire).

Canonical bytes (what the tag covers), version 1: the ASCII domain label of the command type,
one zero byte, then every field except auth_tag in message order (COMMAND_LAYOUTS), each
big-endian: time fields as int64 nanoseconds (`seconds_to_nanoseconds`), string fields as a
uint32 byte length then UTF-8, bool as one byte 0/1, uint8/uint32/uint64 as themselves,
float64 as IEEE-754 (finite only). The label makes a ReleaseCommand's bytes differ from any CoilCommand's; the length
prefixes make field boundaries unambiguous.

Times are float seconds in the cores. The tag is exact only if both ends turn a message
builtin_interfaces/Time into seconds and back with the two functions here:
sec, nanosec = divmod(seconds_to_nanoseconds(s), 10**9) and
s = nanoseconds_to_seconds(sec * 10**9 + nanosec); for any float s this round trip returns
the same nanoseconds (test_auth checks it), whereas rclpy's float helpers may be off by one.

Key file: raw bytes, the whole file is the key, at least MIN_KEY_BYTES. `load_key` refuses
(never just warns) a file that is missing, not a regular file, empty, too short, or has any
group/other permission bit set, as OpenSSH refuses a loose private key: failing closed is the
only safe answer for a key that authorises irreversible releases.
"""
from __future__ import annotations

import hashlib
import hmac
import math
import os
import secrets
import stat
import struct
from fractions import Fraction
from typing import Union

from deploy_ros.sequencing.interfaces import CoilCommand, ReleaseCommand
from deploy_ros.validation import require_finite

Command = Union[ReleaseCommand, CoilCommand]

MIN_KEY_BYTES = 32
"""Shortest key accepted: as long as the SHA-256 output, per RFC 2104's recommendation."""

_NS_PER_S = 1_000_000_000

COMMAND_LAYOUTS = {
    ReleaseCommand: (b"deploy_ros/ReleaseCommand/v1", (
        ("stamp_s", "time"), ("expires_s", "time"), ("actuator_id", "string"),
        ("set_id", "string"), ("step_index", "uint32"), ("action", "uint8"),
        ("command_id", "uint64"), ("arm_token", "uint64"))),
    CoilCommand: (b"deploy_ros/CoilCommand/v1", (
        ("stamp_s", "time"), ("expires_s", "time"), ("command_id", "uint64"),
        ("step_index", "uint32"), ("action", "uint8"), ("rate_rad_s", "float64"),
        ("target_extension", "float64"), ("tension_n", "float64"))),
}
"""Per command type: domain label and (field, wire type) in message order, auth_tag excluded."""

_INTEGER_FORMATS = {"bool": ">?", "uint8": ">B", "uint32": ">I", "uint64": ">Q"}


class KeyFileError(ValueError):
    """The key file cannot be used; the message says why and what to do."""


def seconds_to_nanoseconds(seconds: float) -> int:
    """Exact nanoseconds nearest to `seconds` (no float rounding on the way)."""
    if not math.isfinite(seconds):
        raise ValueError(f"time {seconds!r} is not finite")
    return round(Fraction(seconds) * _NS_PER_S)


def nanoseconds_to_seconds(nanoseconds: int) -> float:
    """Float seconds nearest to `nanoseconds` (correctly rounded integer division)."""
    return nanoseconds / _NS_PER_S


def _encode_field(name: str, wire_type: str, value) -> bytes:
    if wire_type == "time":
        return struct.pack(">q", seconds_to_nanoseconds(value))
    if wire_type == "string":
        data = value.encode("utf-8")
        return struct.pack(">I", len(data)) + data
    if wire_type == "float64":
        if not math.isfinite(value):
            raise ValueError(f"{name} = {value!r} is not finite")
        return struct.pack(">d", value)
    try:
        return struct.pack(_INTEGER_FORMATS[wire_type], value)
    except struct.error as error:
        raise ValueError(f"{name} = {value!r} does not fit {wire_type}") from error


def canonical_bytes(command: Command) -> bytes:
    """The bytes the tag covers (see the module docstring); ValueError for an unencodable field."""
    try:
        label, layout = COMMAND_LAYOUTS[type(command)]
    except KeyError:
        raise TypeError(f"no canonical layout for {type(command).__name__}") from None
    return label + b"\0" + encode_fields(command, layout)


def encode_fields(value, layout) -> bytes:
    """The fields of `value` named in `layout` ((field, wire type) pairs), encoded in that order
    as the module docstring says; ValueError for an unencodable field."""
    return b"".join(_encode_field(name, wire_type, getattr(value, name)) for name, wire_type in layout)


def compute_tag(key: bytes, command: Command) -> bytes:
    """HMAC-SHA256 of the command's canonical bytes: what the sender puts in auth_tag."""
    return hmac.new(key, canonical_bytes(command), hashlib.sha256).digest()


def verify_tag(key: bytes, command: Command, tag) -> bool:
    """Whether `tag` (bytes or a sequence of ints, as rclpy gives uint8[]) authenticates the
    command; constant-time comparison."""
    return hmac.compare_digest(compute_tag(key, command), bytes(tag))


def load_key(path: str) -> bytes:
    """The key in the file at `path`; KeyFileError (see the module docstring for the rules)."""
    if not path:
        raise KeyFileError("no key file configured (empty path)")
    try:
        descriptor = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        raise KeyFileError(f"key file {path} does not exist") from None
    except OSError as error:
        raise KeyFileError(f"key file {path} cannot be opened: {error.strerror}") from None
    with os.fdopen(descriptor, "rb") as key_file:
        info = os.fstat(key_file.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise KeyFileError(f"key file {path} is not a regular file")
        loose = stat.S_IMODE(info.st_mode) & 0o077
        if loose:
            raise KeyFileError(
                f"key file {path} has mode {stat.S_IMODE(info.st_mode):04o}: group/other "
                f"permissions are not allowed; run chmod 600 {path}")
        key = key_file.read()
    if not key:
        raise KeyFileError(f"key file {path} is empty")
    if len(key) < MIN_KEY_BYTES:
        raise KeyFileError(f"key file {path} holds {len(key)} bytes; at least {MIN_KEY_BYTES} needed")
    return key


def generate_key_file(path: str, length: int = MIN_KEY_BYTES) -> bytes:
    """Write a new random key readable only by its owner and return it (for tests and bench
    setup; keys are never committed). Refuses to overwrite an existing file."""
    if length < MIN_KEY_BYTES:
        raise ValueError(f"length {length} is below MIN_KEY_BYTES = {MIN_KEY_BYTES}")
    key = secrets.token_bytes(length)
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, "wb") as key_file:
        key_file.write(key)
    return key


MAX_COMMAND_LIFETIME_S = 30.0
"""Default longest validity (expires - stamp) a command may claim: the sequencer gives each
command its step's ack_timeout_s, so a longer one is stale or forged, not a slow network."""


class CommandGate:
    """Admits a command only if it is authentic (when a key is set), not expired, not stamped
    in the future, valid for no longer than max_lifetime_s and newer than the last admitted one:
    the checks shared by every actuator core before it looks at the action. Checking changes
    nothing; `admit` records the id. `last_command_id` may be restored (after a restart).

    `now` is the actuator's ROS clock (the stamp reading of deploy_ros.timebase), because
    `stamp_s` and `expires_s` were made on the sequencer's: expiry is a comparison of two
    processes' clocks, not a local timeout. If either clock steps by more than the tolerances,
    every command is refused (expired, or stamped in the future) until they agree again: the
    sequencer then sees REJECTED acks, or none it accepts, and aborts or holds; nothing fires.
    Replay protection does not depend on time (command_id only grows)."""

    def __init__(self, key: bytes | None = None, future_tolerance_s: float = 0.5,
                 max_lifetime_s: float = MAX_COMMAND_LIFETIME_S, last_command_id: int = 0):
        if key is not None and len(key) < MIN_KEY_BYTES:
            raise ValueError(f"key of {len(key)} bytes is shorter than {MIN_KEY_BYTES}")
        require_finite({"future_tolerance_s": future_tolerance_s, "max_lifetime_s": max_lifetime_s}, allow_zero=True)
        self._key = key
        self._future_tolerance_s = future_tolerance_s
        self._max_lifetime_s = max_lifetime_s
        self.last_command_id = last_command_id
        self._last_admitted: tuple[Command, bytes] | None = None

    def check(self, command: Command, auth_tag, now: float) -> str | None:
        """None if the command may be acted on at `now` (the ROS clock, s), else why it is rejected."""
        if not (math.isfinite(command.stamp_s) and math.isfinite(command.expires_s)):
            return f"stamp {command.stamp_s!r} or expiry {command.expires_s!r} is not finite"
        reason = self.authentication_problem(command, auth_tag)
        if reason is not None:
            return reason
        if command.command_id <= self.last_command_id:
            return (f"replayed or out of order: command_id {command.command_id} is not after "
                    f"the last accepted {self.last_command_id}")
        if now > command.expires_s:
            return f"expired: expires at {command.expires_s:.3f} s, now {now:.3f} s"
        lifetime = command.expires_s - command.stamp_s
        if not 0 <= lifetime <= self._max_lifetime_s:
            return (f"stale or malformed: valid for {lifetime:.3f} s from its stamp "
                    f"(0..{self._max_lifetime_s:g} s allowed)")
        if command.stamp_s > now + self._future_tolerance_s:
            return (f"stamped {command.stamp_s - now:.3f} s in the future "
                    f"(tolerance {self._future_tolerance_s} s)")
        return None

    def authentication_problem(self, command: Command, auth_tag) -> str | None:
        """Why the command is not the key holder's (None with no key, or when it is): a command that
        fails here comes from no sender of the deployment, and answering it may not move anything."""
        if self._key is None:
            return None
        if len(auth_tag) == 0:
            return "unauthenticated: auth_tag is empty and authentication is on"
        try:
            authentic = verify_tag(self._key, command, auth_tag)
        except ValueError as error:
            return f"malformed command: {error}"
        return None if authentic else "authentication failed: auth_tag does not match the command"

    def admit(self, command: Command, auth_tag=b"") -> None:
        """Record the command as accepted: later commands must carry a larger command_id."""
        self.last_command_id = command.command_id
        self._last_admitted = (command, bytes(auth_tag))

    def is_repeat(self, command: Command, auth_tag=b"") -> bool:
        """Whether this is the last admitted command again, field for field and with the same tag:
        a copy of a command already acted on (a DDS duplicate, or a replay raced ahead of the
        original), to be answered with the first one's result rather than refused."""
        return self._last_admitted is not None and self._last_admitted == (command, bytes(auth_tag))
