"""Signed ReleaseCommand and CoilCommand, and the gate every actuator applies before acting on
a command: only the sequencer may fire.

Canonical bytes (what the tag covers), version 2: the ASCII domain label of the command type,
one zero byte, then every field except auth_tag in message order (COMMAND_LAYOUTS), each
big-endian: time fields as int64 nanoseconds (`seconds_to_nanoseconds`), string fields as a
uint32 byte length then UTF-8, bool as one byte 0/1, uint8/uint32/uint64 as themselves,
float64 as IEEE-754 (finite only). The label makes a ReleaseCommand's bytes differ from any
CoilCommand's; the length prefixes make field boundaries unambiguous.

Times are float seconds in the cores. The tag is exact only if both ends turn a message
builtin_interfaces/Time into seconds and back with deploy_ros.model.timebase (sec_nanosec,
from_sec_nanosec), whose round trip keeps the nanoseconds (test_model checks it).

The signature is the sequencer's Ed25519 signature (deploy_ros.security.keys) over these
bytes, so an actuator holds only the sequencer's public key and cannot sign a command for any
other actuator.
"""
from __future__ import annotations

import struct
from typing import Union

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from deploy_ros.model.messages import CoilCommand, ReleaseCommand
from deploy_ros.model.timebase import seconds_to_nanoseconds
from deploy_ros.model.validation import is_finite_number, require_finite
from deploy_ros.security.keys import sign, verify

Command = Union[ReleaseCommand, CoilCommand]

COMMAND_LAYOUTS = {
    ReleaseCommand: (b"deploy_ros/ReleaseCommand/v2", (
        ("stamp_s", "time"), ("expires_s", "time"), ("actuator_id", "string"),
        ("set_id", "string"), ("step_index", "uint32"), ("action", "uint8"),
        ("command_id", "uint64"), ("arm_token", "uint64"))),
    CoilCommand: (b"deploy_ros/CoilCommand/v2", (
        ("stamp_s", "time"), ("expires_s", "time"), ("command_id", "uint64"),
        ("step_index", "uint32"), ("action", "uint8"), ("rate_rad_s", "float64"),
        ("target_extension", "float64"), ("tension_n", "float64"))),
}
"""Per command type: domain label and (field, wire type) in message order, auth_tag excluded."""

_INTEGER_FORMATS = {"bool": ">?", "uint8": ">B", "uint32": ">I", "uint64": ">Q"}


def _encode_field(name: str, wire_type: str, value) -> bytes:
    if wire_type == "time":
        return struct.pack(">q", seconds_to_nanoseconds(value))
    if wire_type == "string":
        data = value.encode("utf-8")
        return struct.pack(">I", len(data)) + data
    if wire_type == "float64":
        if not is_finite_number(value):
            raise ValueError(f"{name} = {value!r} is not finite")
        return struct.pack(">d", value)
    try:
        return struct.pack(_INTEGER_FORMATS[wire_type], value)
    except struct.error as error:
        raise ValueError(f"{name} = {value!r} does not fit {wire_type}") from error


def canonical_parts(command: Command) -> tuple[bytes, bytes]:
    """The domain label and the encoded fields (see the module docstring); ValueError for an
    unencodable field."""
    try:
        label, layout = COMMAND_LAYOUTS[type(command)]
    except KeyError:
        raise TypeError(f"no canonical layout for {type(command).__name__}") from None
    return label, encode_fields(command, layout)


def encode_fields(value, layout) -> bytes:
    """The fields of `value` named in `layout` ((field, wire type) pairs), encoded in that order
    as the module docstring says; ValueError for an unencodable field."""
    return b"".join(_encode_field(name, wire_type, getattr(value, name)) for name, wire_type in layout)


def canonical_bytes(command: Command) -> bytes:
    """The bytes the signature covers: label, a zero byte, the encoded fields."""
    label, body = canonical_parts(command)
    return label + b"\0" + body


def sign_command(key: Ed25519PrivateKey, command: Command) -> bytes:
    """The sequencer's Ed25519 signature of the command's canonical bytes: what goes in auth_tag."""
    return sign(key, *canonical_parts(command))


def verify_command(key: Ed25519PublicKey, command: Command, tag) -> bool:
    """Whether `tag` (bytes or a sequence of ints, as rclpy gives uint8[]) is the signature of
    the command by the holder of `key`'s private key."""
    return verify(key, *canonical_parts(command), bytes(tag))


class ForgedCommand(ValueError):
    """A command not signed by the sequencer: refused with no acknowledgement, because an answer
    naming its command_id would speak for the sequencer's own command of that id."""


MAX_COMMAND_LIFETIME_S = 30.0
"""Default longest validity (expires - stamp) a command may claim: the sequencer gives each
command its step's ack_timeout_s, so a longer one is stale or forged, not a slow network."""


class CommandGate:
    """Admits a command only if it is signed by the holder of `key` (the sequencer's public key;
    None = authentication off), not expired, not stamped
    in the future, valid for no longer than max_lifetime_s and newer than the last admitted one:
    the checks shared by every actuator core before it looks at the action. Checking changes
    nothing; `admit` records the id. `last_command_id` may be restored (after a restart).

    `now` is the actuator's ROS clock (the stamp reading of deploy_ros.model.timebase), because
    `stamp_s` and `expires_s` were made on the sequencer's: expiry is a comparison of two
    processes' clocks, not a local timeout. If either clock steps by more than the tolerances,
    every command is refused (expired, or stamped in the future) until they agree again: the
    sequencer then sees REJECTED acks, or none it accepts, and aborts or holds; nothing fires.
    Replay protection does not depend on time (command_id only grows)."""

    def __init__(self, key: Ed25519PublicKey | None = None, future_tolerance_s: float = 0.5,
                 max_lifetime_s: float = MAX_COMMAND_LIFETIME_S, last_command_id: int = 0):
        require_finite({"future_tolerance_s": future_tolerance_s, "max_lifetime_s": max_lifetime_s}, allow_zero=True)
        self._key = key
        self._future_tolerance_s = future_tolerance_s
        self._max_lifetime_s = max_lifetime_s
        self.last_command_id = last_command_id
        self._last_admitted: tuple[Command, bytes] | None = None

    def check(self, command: Command, auth_tag, now: float) -> str | None:
        """None if the command may be acted on at `now` (the ROS clock, s), else why it is rejected."""
        if not (is_finite_number(command.stamp_s) and is_finite_number(command.expires_s)):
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
            authentic = verify_command(self._key, command, auth_tag)
        except ValueError as error:
            return f"malformed command: {error}"
        return None if authentic else "authentication failed: auth_tag is not the sequencer's signature of the command"

    def admit(self, command: Command, auth_tag=b"") -> None:
        """Record the command as accepted: later commands must carry a larger command_id."""
        self.last_command_id = command.command_id
        self._last_admitted = (command, bytes(auth_tag))

    def is_repeat(self, command: Command, auth_tag=b"") -> bool:
        """Whether this is the last admitted command again, field for field and with the same tag:
        a copy of a command already acted on (a DDS duplicate, or a replay raced ahead of the
        original), to be answered with the first one's result rather than refused."""
        return self._last_admitted is not None and self._last_admitted == (command, bytes(auth_tag))
