"""StructureSample <-> deploy_ros_msgs/StructureConfiguration (objects or serialized bytes), with validation of incoming data."""
from __future__ import annotations

import math
import struct

import numpy as np
from builtin_interfaces.msg import Time
from deploy_ros_msgs.msg import SquareConfiguration, StructureConfiguration
from geometry_msgs.msg import Point
from rclpy.serialization import serialize_message

from deploy_ros.configuration import ARMS, CHANNELS, DEPLOYED, StructureSample

FRAME_ID = "structure"
N_POINTS = 8


def time_msg(stamp_s: float) -> Time:
    """builtin_interfaces/Time of a time in seconds (exact to the nanosecond)."""
    sec, nanosec = divmod(int(round(stamp_s * 1e9)), 10**9)
    return Time(sec=sec, nanosec=nanosec)


def time_s(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def to_message(sample: StructureSample, step_id: str = "", step_progress: float = math.nan) -> StructureConfiguration:
    """The message of a sample, squares arm-major, numbered from 1 (innermost)."""
    msg = StructureConfiguration()
    msg.header.stamp = time_msg(sample.stamp_s)
    msg.header.frame_id = FRAME_ID
    msg.step_index = int(sample.step_index)
    msg.step_id = step_id
    msg.step_progress = float(step_progress)
    values = sample.values.tolist()
    squares = []
    for arm in range(sample.values.shape[1]):
        for k in range(sample.n_squares):
            sq = SquareConfiguration(arm=arm, square=k + 1, phase=int(sample.phases[arm, k]))
            sq.inner_fold_deg, sq.outer_fold_deg, sq.strip_rotation_deg, sq.deployed_size = (
                values[c][arm][k] for c in range(len(CHANNELS)))
            if sample.points is not None:
                sq.key_points = [Point(x=p[0], y=p[1], z=p[2]) for p in sample.points[arm, k].tolist()]
            squares.append(sq)
    msg.squares = squares
    return msg


class ConfigurationEncoder:
    """Serialized StructureConfiguration messages for a publisher's publish(bytes), written in place.

    Building 12 SquareConfiguration and 96 Point objects and converting them costs ~0.4 ms per
    message. Instead rosidl serializes one template of the message's shape (arms, squares, step
    id) once, with a distinct marker in every float64 that changes; where each field lies is read
    off the template (markers, or the one byte that changes with an integer field), and each
    message is the template with the sample's numbers written there. It deserializes to
    to_message(...) of the same sample (test_configuration_encoder.py).
    """

    def __init__(self, arms: int, n_squares: int, step_id: str):
        shape = (arms, n_squares)
        n_values = len(CHANNELS) * arms * n_squares
        markers = 1.0 + np.arange(n_values + arms * n_squares * N_POINTS * 3 + 1) * 2.0**-30
        template = StructureSample(1.0, 0, markers[:n_values].reshape((len(CHANNELS),) + shape),
                                   np.zeros(shape, dtype=np.uint8), markers[n_values:-1].reshape(shape + (N_POINTS, 3)))
        message = to_message(template, step_id, markers[-1])
        self._buffer = bytearray(serialize_message(message))
        if self._buffer[1] != 1:
            raise ValueError("the serialized StructureConfiguration is not little-endian CDR")
        offsets = np.array([self._marker_offset(struct.pack("<d", marker)) for marker in markers])
        base = int(offsets[0]) % 8
        if np.any(offsets % 8 != base):
            raise ValueError("the float64 fields of the serialized StructureConfiguration are not aligned alike")
        self._doubles = np.frombuffer(memoryview(self._buffer)[base:], dtype="<f8",
                                      count=(len(self._buffer) - base) // 8)
        slots = (offsets - base) // 8
        self._value_slots = slots[:n_values].reshape((len(CHANNELS),) + shape)
        self._point_slots = slots[n_values:-1].reshape(shape + (N_POINTS, 3))
        self._progress_slot = slots[-1]
        self._bytes = np.frombuffer(memoryview(self._buffer), dtype=np.uint8)
        self._phase_offsets = np.array([self._field_offset(message, square, "phase")
                                        for square in message.squares]).reshape(shape)
        self._step_index_offset = self._field_offset(message, message, "step_index")
        self._sec_offset = self._field_offset(message, message.header.stamp, "sec")
        self._nanosec_offset = self._field_offset(message, message.header.stamp, "nanosec")

    def _marker_offset(self, pattern: bytes) -> int:
        """Where a float64 marker lies in the template; it must be there exactly once."""
        first = self._buffer.find(pattern)
        if first < 0 or self._buffer.find(pattern, first + 1) >= 0:
            raise ValueError(f"marker {pattern.hex()} is not in the serialized template exactly once")
        return first

    def _field_offset(self, message, holder, field: str) -> int:
        """Where an integer field starts: its least significant byte, the one byte that takes the
        values 0x5A and 0xA5 when the field does (padding bytes hold whatever was in memory)."""
        kept = getattr(holder, field)
        serialized = []
        for value in (0x5A, 0xA5):
            setattr(holder, field, value)
            serialized.append(serialize_message(message))
        setattr(holder, field, kept)
        places = [i for i, (a, b) in enumerate(zip(*serialized)) if (a, b) == (0x5A, 0xA5)]
        if any(len(s) != len(self._buffer) for s in serialized) or len(places) != 1:
            raise ValueError(f"{field} is not one fixed-width field of the serialized template")
        return places[0]

    def fill(self, sample: StructureSample, step_progress: float = math.nan) -> None:
        """Write a sample of this encoder's shape, its step index and the step progress."""
        self._doubles[self._value_slots] = sample.values
        if sample.points is not None:
            self._doubles[self._point_slots] = sample.points
        self._doubles[self._progress_slot] = step_progress
        self._bytes[self._phase_offsets] = sample.phases
        struct.pack_into("<I", self._buffer, self._step_index_offset, int(sample.step_index))

    def stamped(self, stamp_s: float) -> bytes:
        """The message last filled, stamped at stamp_s (exact to the nanosecond, as time_msg)."""
        sec, nanosec = divmod(int(round(stamp_s * 1e9)), 10**9)
        struct.pack_into("<i", self._buffer, self._sec_offset, sec)
        struct.pack_into("<I", self._buffer, self._nanosec_offset, nanosec)
        return bytes(self._buffer)


def from_message(msg: StructureConfiguration, n_squares: int) -> StructureSample:
    """The sample of a message; ValueError naming what is wrong (count, ids, phase, NaN...)."""
    expected = ARMS * n_squares
    if len(msg.squares) != expected:
        raise ValueError(f"squares has {len(msg.squares)} entries, expected {ARMS} arms x {n_squares} squares = {expected}")
    values = np.full((len(CHANNELS), ARMS, n_squares), np.nan)
    phases = np.zeros((ARMS, n_squares), dtype=np.uint8)
    points = np.zeros((ARMS, n_squares, N_POINTS, 3))
    seen = set()
    for sq in msg.squares:
        arm, k = int(sq.arm), int(sq.square) - 1
        if not (0 <= arm < ARMS and 0 <= k < n_squares):
            raise ValueError(f"unknown strip arm={sq.arm} square={sq.square} (arms 0..{ARMS - 1}, squares 1..{n_squares})")
        if (arm, k) in seen:
            raise ValueError(f"strip arm={arm} square={k + 1} appears twice")
        seen.add((arm, k))
        if sq.phase > DEPLOYED:
            raise ValueError(f"strip arm={arm} square={k + 1}: unknown phase {sq.phase}")
        row = (sq.inner_fold_deg, sq.outer_fold_deg, sq.strip_rotation_deg, sq.deployed_size)
        if not all(math.isfinite(v) for v in row):
            raise ValueError(f"strip arm={arm} square={k + 1}: non-finite value in {row}")
        values[:, arm, k] = row
        phases[arm, k] = sq.phase
        points[arm, k] = [(p.x, p.y, p.z) for p in sq.key_points]
    stamp = time_s(msg.header.stamp)
    if not math.isfinite(stamp) or stamp <= 0:
        raise ValueError(f"header.stamp {stamp} is not a valid time")
    return StructureSample(stamp, int(msg.step_index), values, phases, points)
