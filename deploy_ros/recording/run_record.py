"""A run's MCAP file read back with the standard readers, into what the report plots.

Records are read in one linear pass (mcap's StreamReader, chunk CRCs checked) and messages decoded
with mcap_ros2's decoders from the file's own schemas, so a file cut short by a crash still gives
everything before the cut, with the cut named in `problems`. Times are seconds from `origin_ns`:
the first STEP_STARTED event (deployment start) or, without one, the first message.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from deploy_ros.model import topics
from deploy_ros.model.messages import EventCode
from deploy_ros.model.structure import ARMS, CHANNELS, N_POINTS
from deploy_ros.model.timebase import from_sec_nanosec, nanoseconds_to_seconds

CONFIGURATION_TOPICS = (topics.EXPECTED_CONFIGURATION.name, topics.MEASURED_CONFIGURATION.name)


class RunFileError(Exception):
    """The file cannot be read as an MCAP recording at all (missing, not MCAP, no header)."""


class Timed(NamedTuple):
    """One decoded message and when it was logged (s from the run's origin)."""

    t: float
    msg: object


@dataclass(frozen=True)
class ConfigurationSeries:
    """The StructureConfiguration messages of one topic as arrays, in log-time order.

    t (n,) s from origin; stamp_s (n,) header stamps; step_index (n,); values (n, channel, arm,
    square) in the order of deploy_ros.model.structure.CHANNELS; points (n, arm, square, 8, 3) m.
    """

    t: np.ndarray
    stamp_s: np.ndarray
    step_index: np.ndarray
    values: np.ndarray
    points: np.ndarray

    @property
    def n_squares(self) -> int:
        return self.values.shape[3]


@dataclass
class RunRecord:
    """Everything of one recording the report needs."""

    path: Path
    profile: str
    origin_ns: int
    origin_label: str
    duration_s: float
    start_s: float
    metadata: dict[str, dict[str, str]]
    topic_types: dict[str, str]
    counts: Counter
    messages: dict[str, list[Timed]]
    configurations: dict[str, ConfigurationSeries | None]
    problems: list[str] = field(default_factory=list)

    def on(self, topic: str) -> list[Timed]:
        """The decoded messages of a topic (empty when none was recorded)."""
        return self.messages.get(topic, [])

    @property
    def expected(self) -> ConfigurationSeries | None:
        return self.configurations.get(topics.EXPECTED_CONFIGURATION.name)

    @property
    def measured(self) -> ConfigurationSeries | None:
        return self.configurations.get(topics.MEASURED_CONFIGURATION.name)


def load_run(path: str | Path) -> RunRecord:
    """Read a recording; RunFileError when it is not one, partial content (noted) when cut short."""
    path = Path(path)
    if not path.is_file():
        raise RunFileError(f"{path}: no such file")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata: dict[str, dict[str, str]] = {}
    raw: dict[str, list[tuple[int, object]]] = {}
    undecodable: Counter = Counter()
    problems: list[str] = []
    factory = DecoderFactory()
    profile = None
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Header):
                    profile = record.profile
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        raise McapError(f"message on channel {record.channel_id}, which has no Channel record")
                    try:
                        decoder = factory.decoder_for(channel.message_encoding, schemas.get(channel.schema_id))
                        raw.setdefault(channel.topic, []).append((record.log_time, decoder(record.data)))
                    except Exception:  # unknown encoding, bad schema or bad CDR: counted, not fatal
                        undecodable[channel.topic] += 1
        except Exception as error:  # truncation, CRC, decompression: whatever a damaged file raises
            if profile is None:
                raise RunFileError(f"{path}: not an MCAP file ({error})") from None
            problems.append(f"the file is cut short or damaged after {sum(map(len, raw.values()))} "
                            f"messages ({type(error).__name__}: {error}); the report shows what came before")
    if profile != "ros2":
        problems.append(f"the file's profile is {profile!r}, not 'ros2': topics may not decode as ROS 2 messages")
    problems.extend(f"{count} messages on {topic} could not be decoded" for topic, count in sorted(undecodable.items()))
    return _record(path, profile, metadata, {c.topic: schemas[c.schema_id].name if c.schema_id in schemas else ""
                                             for c in channels.values()}, raw, problems)


def _record(path, profile, metadata, topic_types, raw, problems) -> RunRecord:
    for items in raw.values():
        items.sort(key=lambda item: item[0])
    first_ns = min((items[0][0] for items in raw.values() if items), default=0)
    last_ns = max((items[-1][0] for items in raw.values() if items), default=0)
    starts = [log_ns for log_ns, msg in raw.get(topics.SEQUENCE_EVENTS.name, [])
              if msg.code == EventCode.STEP_STARTED]
    origin_ns, label = (starts[0], "deployment start") if starts else (first_ns, "recording start")
    seconds = {topic: [Timed(nanoseconds_to_seconds(log_ns - origin_ns), msg) for log_ns, msg in items]
               for topic, items in raw.items()}
    configurations = {}
    for topic in CONFIGURATION_TOPICS:
        configurations[topic], skipped = configuration_series(seconds.pop(topic, []))
        if skipped:
            problems.append(f"{skipped} messages on {topic} skipped: their strips differ from the first message's")
    return RunRecord(
        path=path, profile=profile or "", origin_ns=origin_ns, origin_label=label,
        start_s=nanoseconds_to_seconds(first_ns - origin_ns), duration_s=nanoseconds_to_seconds(last_ns - first_ns),
        metadata=metadata,
        topic_types=topic_types, counts=Counter({topic: len(items) for topic, items in raw.items()}),
        messages=seconds, configurations=configurations, problems=problems)


def configuration_series(items: list[Timed]) -> tuple[ConfigurationSeries | None, int]:
    """The series of decoded StructureConfiguration messages and how many were skipped because
    their set of (arm, square) strips differs from the first message's."""
    if not items:
        return None, 0
    n_squares = max((sq.square for sq in items[0].msg.squares), default=0)
    expected_strips = {(arm, square) for arm in range(ARMS) for square in range(1, n_squares + 1)}
    kept, skipped = [], 0
    for item in items:
        if {(sq.arm, sq.square) for sq in item.msg.squares} == expected_strips and len(item.msg.squares) == len(expected_strips):
            kept.append(item)
        else:
            skipped += 1
    if not kept:
        return None, skipped
    n = len(kept)
    values = np.empty((n, len(CHANNELS), ARMS, n_squares))
    points = np.empty((n, ARMS, n_squares, N_POINTS, 3))
    for i, item in enumerate(kept):
        for sq in item.msg.squares:
            a, k = sq.arm, sq.square - 1
            values[i, :, a, k] = [getattr(sq, name) for name in CHANNELS]
            points[i, a, k] = [(p.x, p.y, p.z) for p in sq.key_points]
    return ConfigurationSeries(
        t=np.array([item.t for item in kept]),
        stamp_s=np.array([from_sec_nanosec(item.msg.header.stamp.sec, item.msg.header.stamp.nanosec) for item in kept]),
        step_index=np.array([item.msg.step_index for item in kept]), values=values, points=points), skipped
