"""StructureSample <-> deploy_ros_msgs/StructureConfiguration (objects or serialized bytes), with validation of incoming data."""
from __future__ import annotations

import math
import struct

import numpy as np
from builtin_interfaces.msg import Time
from deploy_ros_msgs.msg import SquareConfiguration, StructureConfiguration
from geometry_msgs.msg import Point
from rclpy.serialization import serialize_message

from deploy_ros.model.cdr import CdrReader
from deploy_ros.model.structure import ARMS, CHANNELS, DEPLOYED, N_POINTS, ReleaseEnvelope, StructureSample
from deploy_ros.model.timebase import from_sec_nanosec, sec_nanosec
from deploy_ros.model.validation import is_finite_number
from deploy_ros.nodes.sequencing_msgs import from_time, to_time

FRAME_ID = "structure"
ENVELOPE_DOUBLES = ("latest_start_s", "earliest_latch_s", "predicted_latch_s", "latest_latch_s", "time_scale",
                    "arm_spread")
"""The float64 fields of deploy_ros_msgs/ReleaseEnvelope, in message order."""


def to_message(sample: StructureSample, step_id: str = "", step_progress: float = math.nan,
               envelope: ReleaseEnvelope | None = None) -> StructureConfiguration:
    """The message of a sample, squares arm-major, numbered from 1 (innermost), with the release
    envelope of an expected configuration (None: ReleaseEnvelope.none(), no release)."""
    msg = StructureConfiguration()
    msg.header.stamp = to_time(sample.stamp_s)
    msg.header.frame_id = FRAME_ID
    msg.step_index = int(sample.step_index)
    msg.step_id = step_id
    msg.step_progress = float(step_progress)
    envelope = envelope or ReleaseEnvelope.none()
    msg.envelope.release_stamps = [Time() if math.isnan(t) else to_time(t) for t in envelope.release_stamps_s]
    for name in ENVELOPE_DOUBLES:
        setattr(msg.envelope, name, float(getattr(envelope, name)))
    msg.envelope.releases_learned = int(envelope.releases_learned)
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
        n_points = arms * n_squares * N_POINTS * 3
        markers = 1.0 + np.arange(n_values + n_points + 1 + len(ENVELOPE_DOUBLES)) * 2.0**-30
        template = StructureSample(1.0, 0, markers[:n_values].reshape((len(CHANNELS),) + shape),
                                   np.zeros(shape, dtype=np.uint8),
                                   markers[n_values:n_values + n_points].reshape(shape + (N_POINTS, 3)))
        envelope_markers = markers[n_values + n_points + 1:]
        envelope = ReleaseEnvelope(np.full(ARMS, 1.0), *envelope_markers)
        message = to_message(template, step_id, markers[n_values + n_points], envelope)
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
        self._point_slots = slots[n_values:n_values + n_points].reshape(shape + (N_POINTS, 3))
        self._progress_slot = slots[n_values + n_points]
        self._envelope_slots = slots[n_values + n_points + 1:]
        self._bytes = np.frombuffer(memoryview(self._buffer), dtype=np.uint8)
        self._phase_offsets = np.array([self._field_offset(message, square, "phase")
                                        for square in message.squares]).reshape(shape)
        self._step_index_offset = self._field_offset(message, message, "step_index")
        self._sec_offset = self._field_offset(message, message.header.stamp, "sec")
        self._nanosec_offset = self._field_offset(message, message.header.stamp, "nanosec")
        self._release_offsets = [(self._field_offset(message, stamp, "sec"), self._field_offset(message, stamp, "nanosec"))
                                 for stamp in message.envelope.release_stamps]
        self._learned_offset = self._field_offset(message, message.envelope, "releases_learned")
        self.fill_envelope(ReleaseEnvelope.none())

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

    def fill_envelope(self, envelope: ReleaseEnvelope) -> None:
        """Write the release envelope (kept until the next fill_envelope)."""
        self._doubles[self._envelope_slots] = [getattr(envelope, name) for name in ENVELOPE_DOUBLES]
        for (sec_at, nanosec_at), stamp in zip(self._release_offsets, envelope.release_stamps_s):
            sec, nanosec = (0, 0) if math.isnan(stamp) else sec_nanosec(stamp)
            struct.pack_into("<i", self._buffer, sec_at, sec)
            struct.pack_into("<I", self._buffer, nanosec_at, nanosec)
        struct.pack_into("<I", self._buffer, self._learned_offset, int(envelope.releases_learned))

    def stamped(self, stamp_s: float) -> bytes:
        """The message last filled, stamped at stamp_s (exact to the nanosecond, as time_msg)."""
        sec, nanosec = sec_nanosec(stamp_s)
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
        if not all(is_finite_number(v) for v in row):
            raise ValueError(f"strip arm={arm} square={k + 1}: non-finite value in {row}")
        values[:, arm, k] = row
        phases[arm, k] = sq.phase
        points[arm, k] = [(p.x, p.y, p.z) for p in sq.key_points]
    stamp = from_time(msg.header.stamp)
    if not is_finite_number(stamp) or stamp <= 0:
        raise ValueError(f"header.stamp {stamp} is not a valid time")
    return StructureSample(stamp, int(msg.step_index), values, phases, points)


_SQUARE_DOUBLES = len(CHANNELS) + N_POINTS * 3
"""float64 fields of one serialized SquareConfiguration, after its three uint8."""


def decode_stream_head(raw: bytes) -> tuple[float, int, float, ReleaseEnvelope]:
    """(stamp, step_index, step_progress, envelope) of a serialized StructureConfiguration, without
    its squares: what the monitor uses of the predictor's stream. ValueError on a malformed message
    or a bad stamp."""
    return _read_head(CdrReader(bytes(raw)))


def _read_head(reader: CdrReader) -> tuple[float, int, float, ReleaseEnvelope]:
    sec, nanosec = reader.stamp()
    reader.string()  # frame_id
    (step_index,) = reader.take("<I", 4)
    reader.string()  # step_id
    (step_progress,) = reader.take("<d", 8)
    releases = [reader.stamp() for _ in range(ARMS)]
    doubles = reader.take("<" + "d" * len(ENVELOPE_DOUBLES), 8)
    (learned,) = reader.take("<I", 4)
    stamp = from_sec_nanosec(sec, nanosec)
    if stamp <= 0:
        raise ValueError(f"header.stamp {stamp} is not a valid time")
    release_stamps = np.array([from_sec_nanosec(s, n) if (s, n) != (0, 0) else np.nan for s, n in releases])
    return stamp, int(step_index), float(step_progress), ReleaseEnvelope(release_stamps, *doubles,
                                                                          releases_learned=int(learned))


def decode_configuration(raw: bytes, n_squares: int) -> tuple[StructureSample, float, ReleaseEnvelope]:
    """(sample without key points, step_progress, envelope) of a serialized StructureConfiguration,
    read from the bytes without building message objects; ValueError naming what is wrong, as
    from_message (ids, phases, non-finite values or key points, a bad stamp), or a malformed message."""
    reader = CdrReader(bytes(raw))
    stamp, step_index, step_progress, envelope = _read_head(reader)
    (count,) = reader.take("<I", 4)
    expected = ARMS * n_squares
    if count != expected:
        raise ValueError(f"squares has {count} entries, expected {ARMS} arms x {n_squares} squares = {expected}")
    first = reader.at
    reader.at += 3
    reader.align(8)
    stride = 8 + 8 * _SQUARE_DOUBLES  # every square after the first: 3 uint8 padded to 8, then its float64s
    end = reader.at + (count - 1) * stride + 8 * _SQUARE_DOUBLES
    if end > len(reader.raw):
        raise ValueError(f"message ends at byte {len(reader.raw)}, inside squares (need {end})")
    fields = np.ndarray((count, _SQUARE_DOUBLES), "<f8", reader.raw, reader.at, (stride, 8))
    ids = np.ndarray((count - 1, 3), np.uint8, reader.raw, reader.at + stride - 8, (stride, 1))
    arm, square, phase = np.concatenate([np.frombuffer(reader.raw, np.uint8, 3, first)[None], ids]).T.astype(int)
    values_rows = fields[:, :len(CHANNELS)]
    bad = ~((arm < ARMS) & (square >= 1) & (square <= n_squares) & (phase <= DEPLOYED)
            & np.isfinite(fields).all(axis=1))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        where = f"strip arm={arm[k]} square={square[k]}"
        if not (arm[k] < ARMS and 1 <= square[k] <= n_squares):
            raise ValueError(f"unknown {where} (arms 0..{ARMS - 1}, squares 1..{n_squares})")
        if phase[k] > DEPLOYED:
            raise ValueError(f"{where}: unknown phase {phase[k]}")
        if not np.isfinite(values_rows[k]).all():
            raise ValueError(f"{where}: non-finite value in {tuple(values_rows[k].tolist())}")
        raise ValueError(f"{where}: non-finite key point")
    index = arm * n_squares + square - 1
    if np.bincount(index, minlength=count).max() > 1:
        raise ValueError("a strip appears twice")
    values = np.empty((len(CHANNELS), ARMS, n_squares))
    values.reshape(len(CHANNELS), -1)[:, index] = values_rows.T
    phases = np.empty(ARMS * n_squares, dtype=np.uint8)
    phases[index] = phase
    return StructureSample(stamp, step_index, values, phases.reshape(ARMS, n_squares)), step_progress, envelope
