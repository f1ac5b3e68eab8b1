"""The one reader of serialized ROS messages by hand: a little-endian CDR cursor, for the few
fields a node reads before (or instead of) deserializing a message."""
from __future__ import annotations

import struct

ENCAPSULATION_BYTES = 4
"""The CDR encapsulation header every serialized message starts with; alignment counts after it."""


class CdrReader:
    """Little-endian CDR read cursor over a serialized message; ValueError when it runs out."""

    def __init__(self, raw: bytes):
        if len(raw) < ENCAPSULATION_BYTES or raw[1] != 1:
            raise ValueError("not a little-endian CDR message")
        self.raw = raw
        self.at = ENCAPSULATION_BYTES

    def align(self, size: int) -> None:
        self.at += -(self.at - ENCAPSULATION_BYTES) % size

    def take(self, fmt: str, size: int):
        """The values of struct format `fmt` at the next multiple of `size`, the cursor moved past them."""
        self.align(size)
        end = self.at + struct.calcsize(fmt)
        if end > len(self.raw):
            raise ValueError(f"message ends at byte {len(self.raw)}, inside a field at {self.at}")
        values = struct.unpack_from(fmt, self.raw, self.at)
        self.at = end
        return values

    def string(self) -> str:
        """The next string (uint32 length with its NUL, then the bytes), undecodable bytes replaced."""
        (length,) = self.take("<I", 4)
        if length < 1 or self.at + length > len(self.raw):
            raise ValueError(f"string of length {length} does not fit the message")
        text = self.raw[self.at:self.at + length - 1]
        self.at += length
        return text.decode("utf-8", errors="replace")

    def stamp(self) -> tuple[int, int]:
        """The next builtin_interfaces/Time as (sec, nanosec)."""
        return self.take("<iI", 4)
