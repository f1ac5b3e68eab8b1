"""Distinctive field values for any ROS 2 message, generated from its field types.

Test helper shared by test_interfaces_smoke.py and its peer process (interfaces_peer.py), which
imports nothing of deploy_ros. ``fill(cls, seed)`` sets every field, recursively through nested
messages, arrays and sequences, to a value that depends on the field's path and on `seed`, that
differs from the default, and that uses the type's full width (64-bit integers beyond 2**53,
doubles that are not float32-representable, non-ASCII strings), so a truncation, a swapped field
or a lost element shows up as a mismatch.
"""

import array
import hashlib
import importlib
import re
import struct
import zlib

import numpy

_INT_RANGES = {
    "int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1),
    "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}
_SEQUENCE = re.compile(r"^sequence<(?P<element>.+?)(?:, (?P<bound>\d+))?>$")
_ARRAY = re.compile(r"^(?P<element>.+)\[(?P<size>\d+)\]$")
_STRING = re.compile(r"^(?P<kind>w?string)(?:<=(?P<bound>\d+))?$")


def _digest(path: str, seed: int) -> int:
    return int.from_bytes(hashlib.blake2b(f"{path}|{seed}".encode(), digest_size=8).digest(),
                          "little")


def message_class(type_name: str):
    """'pkg/Name' or 'pkg/msg/Name' -> the generated Python class."""
    parts = type_name.split("/")
    package, kind, name = (parts[0], "msg", parts[1]) if len(parts) == 2 else parts
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def value_for(field_type: str, path: str, seed: int):
    """A distinctive, non-default value of IDL type `field_type` for the field at `path`."""
    h = _digest(path, seed)
    match = _SEQUENCE.match(field_type)
    if match:
        bound = int(match["bound"]) if match["bound"] else None
        # seed 1 fills a bounded sequence to its bound; otherwise 1..3 elements
        length = bound if (bound and seed == 1) else 1 + h % 3
        if bound:
            length = min(length, bound)
        return [value_for(match["element"], f"{path}[{i}]", seed) for i in range(length)]
    match = _ARRAY.match(field_type)
    if match:
        return [value_for(match["element"], f"{path}[{i}]", seed)
                for i in range(int(match["size"]))]
    match = _STRING.match(field_type)
    if match:
        text = f"{path}#{seed}:\u00e9\u2713"
        if match["bound"]:
            text = text[-int(match["bound"]):]
        return text
    if field_type in _INT_RANGES:
        low, high = _INT_RANGES[field_type]
        value = low + h % (high - low + 1)
        return value if value != 0 else 1
    if field_type == "boolean":
        return True
    if field_type == "octet":
        return bytes([1 + h % 255])
    if field_type == "char":
        return chr(ord("a") + h % 26)
    if field_type == "double":
        return (h % 2_000_001 - 1_000_000) / 7.0 + 1e-9
    if field_type == "float":
        return struct.unpack("f", struct.pack("f", (h % 2_001 - 1_000) / 8.0 + 0.125))[0]
    if "/" in field_type:
        return fill(message_class(field_type), seed, path)
    raise ValueError(f"field_type: no value generator for {field_type!r} ({path})")


def fill(cls, seed: int, path: str = ""):
    """An instance of message class `cls` with every field set from value_for()."""
    message = cls()
    prefix = path or cls.__name__
    for field, field_type in cls.get_fields_and_field_types().items():
        setattr(message, field, value_for(field_type, f"{prefix}.{field}", seed))
    return message


def to_plain(value):
    """Nested builtins (dict/list/...) of a message, for comparisons with readable diffs."""
    if hasattr(value, "get_fields_and_field_types"):
        return {field: to_plain(getattr(value, field))
                for field in value.get_fields_and_field_types()}
    if isinstance(value, (list, tuple, array.array, numpy.ndarray)):
        return [to_plain(item) for item in value]
    if isinstance(value, numpy.generic):
        return value.item()
    return value


def seed_of(message) -> int:
    """A seed derived from a message's field values: equal messages give equal seeds. (Not from its
    serialized bytes: the serializer leaves alignment padding uninitialized.)"""
    return 1000 + zlib.crc32(repr(to_plain(message)).encode()) % 1_000_000
