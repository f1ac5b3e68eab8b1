"""What a recorded run says: its steps and their outcome, hold and divergence periods, the
measured-minus-expected residuals and the verdict. Pure functions of a RunRecord."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import yaml

from deploy_ros.model import topics
from deploy_ros.model.messages import DivergenceLevel, EventCode, SequencerState
from deploy_ros.model.structure import CHANNELS
from deploy_ros.recording.run_record import RunRecord
from deploy_ros.recording.writer import SEQUENCE_METADATA

STEP_END_EVENTS = {EventCode.SETTLED: "settled", EventCode.SETTLE_TIMEOUT: "settle timeout",
                   EventCode.ACK_TIMEOUT: "acknowledgement timeout", EventCode.ABORTED: "aborted"}
"""Events that end the running step, and the outcome each gives it."""

LEVELS = {level.value: level for level in DivergenceLevel}
SEVERITY_RANK = {DivergenceLevel.OK: 0, DivergenceLevel.WARN: 1, DivergenceLevel.STALE: 2, DivergenceLevel.FATAL: 3}
"""Divergence levels from least to most severe: STALE (no verdict) is worse than WARN, not FATAL."""


def enum_name(enum, value) -> str:
    """The name of the enum member with this value, or the value itself when there is none."""
    try:
        return enum(value).name
    except ValueError:
        return str(value)


@dataclass
class StepSpan:
    """One step of the sequence and what happened to it; times in s from the run's origin."""

    index: int
    id: str
    kind: str
    start: float | None = None
    end: float | None = None
    outcome: str = "not run"
    worst_level: DivergenceLevel | None = None
    peak_residual: dict[str, float] | None = None

    @property
    def duration(self) -> float | None:
        return None if self.start is None or self.end is None else self.end - self.start


@dataclass(frozen=True)
class Period:
    """An interval with a level: divergence of one strip channel (arm, square, channel) or, with
    arm None, of the whole monitor (STALE); or a sequencer HOLD."""

    start: float
    end: float
    level: DivergenceLevel
    arm: int | None = None
    square: int | None = None
    channel: str = ""


def planned_steps(record: RunRecord) -> list[tuple[str, str]]:
    """(id, kind) of every step of the embedded sequence file; [] when it is absent or unreadable."""
    content = record.metadata.get(SEQUENCE_METADATA, {}).get("content", "")
    try:
        steps = (yaml.safe_load(content) or {}).get("sequence", {}).get("steps", [])
        return [(str(step.get("id", "")), str(step.get("kind", ""))) for step in steps]
    except (yaml.YAMLError, AttributeError):
        return []


def step_spans(record: RunRecord) -> list[StepSpan]:
    """Every step planned or seen in events, with start, end and outcome from the sequencer's events."""
    spans = {i: StepSpan(i, step_id, kind) for i, (step_id, kind) in enumerate(planned_steps(record))}
    running: StepSpan | None = None
    for t, event in record.on(topics.SEQUENCE_EVENTS.name):
        if event.code == EventCode.STEP_STARTED:
            if running is not None:
                running.end, running.outcome = t, "left"
            running = spans.setdefault(event.step_index, StepSpan(event.step_index, event.step_id, ""))
            running.id = running.id or event.step_id
            if running.start is None:
                running.start, running.outcome = t, "running"
        elif running is not None and event.code in STEP_END_EVENTS:
            running.end, running.outcome = t, STEP_END_EVENTS[event.code]
            running = None
    if running is not None:
        running.outcome = "unfinished when the recording ended"
        running.end = record.start_s + record.duration_s
    steps = [spans[i] for i in sorted(spans)]
    divergence = record.on(topics.DIVERGENCE.name)
    times, residual = residuals(record)
    for step in steps:
        if step.start is None:
            continue
        levels = [LEVELS[m.level] for t, m in divergence if step.start <= t <= step.end and m.level in LEVELS]
        step.worst_level = max(levels, key=SEVERITY_RANK.get, default=None)
        if residual is not None:
            inside = (times >= step.start) & (times <= step.end)
            step.peak_residual = {name: float(np.abs(residual[inside, c]).max()) if inside.any() else float("nan")
                                  for c, name in enumerate(CHANNELS)}
    return steps


def residuals(record: RunRecord) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(t, measured - expected (n, channel, arm, square)) at every measured sample, the expected
    value interpolated at the measurement's header stamp; (None, None) without both series."""
    measured, expected = record.measured, record.expected
    if measured is None or expected is None or measured.values.shape[1:] != expected.values.shape[1:]:
        return None, None
    order = np.argsort(expected.stamp_s)
    stamps, flat = expected.stamp_s[order], expected.values[order].reshape(len(order), -1)
    aligned = np.stack([np.interp(measured.stamp_s, stamps, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return measured.t, measured.values - aligned.reshape(measured.values.shape)


def divergence_periods(record: RunRecord) -> list[Period]:
    """Runs of consecutive divergence reports flagging the same strip channel at the same level
    (or STALE overall); a period lasts until the first report that no longer flags it so."""
    reports = record.on(topics.DIVERGENCE.name)
    open_periods: dict[tuple, tuple[float, DivergenceLevel]] = {}
    periods = []
    for t, report in reports:
        flagged = {}
        if report.level == DivergenceLevel.STALE:
            flagged[(None, None, "")] = DivergenceLevel.STALE
        for channel in report.channels:
            if channel.level in (DivergenceLevel.WARN, DivergenceLevel.FATAL):
                key = (channel.arm, channel.square, channel.channel)
                flagged[key] = max(flagged.get(key, DivergenceLevel.OK), DivergenceLevel(channel.level))
        for key, (start, level) in list(open_periods.items()):
            if flagged.get(key) != level:
                periods.append(Period(start, t, level, *key))
                del open_periods[key]
        for key, level in flagged.items():
            open_periods.setdefault(key, (t, level))
    end = reports[-1].t if reports else 0.0
    periods.extend(Period(start, end, level, *key) for key, (start, level) in open_periods.items())
    return sorted(periods, key=lambda p: p.start)


def hold_periods(record: RunRecord) -> list[Period]:
    """Intervals the sequencer reported HOLD (or SAFE_HOLD)."""
    periods, start = [], None
    states = record.on(topics.SEQUENCE_STATE.name)
    for t, state in states:
        holding = state.state in (SequencerState.HOLD, SequencerState.SAFE_HOLD)
        if holding and start is None:
            start = t
        elif not holding and start is not None:
            periods.append(Period(start, t, DivergenceLevel.WARN))
            start = None
    if start is not None:
        periods.append(Period(start, states[-1].t, DivergenceLevel.WARN))
    return periods


STEADY_TOPICS = (topics.SEQUENCE_STATE.name, topics.ACTUATOR_STATUS.name, topics.COIL_STATE.name,
                 topics.DIVERGENCE.name, topics.EXPECTED_CONFIGURATION.name, topics.MEASURED_CONFIGURATION.name)
"""Topics a running system publishes at 2 Hz or faster all the time (docs/interfaces.md)."""
SILENCE_S = 1.5
"""A steady topic unheard for longer than this (three periods of the slowest) has a gap."""


@dataclass(frozen=True)
class Silence:
    """An interval in which the recorder took nothing of a steady topic: from the message before
    it to the message after it, s from the run's origin."""

    topic: str
    start: float
    end: float


def silences(record: RunRecord, longer_than_s: float = SILENCE_S) -> list[Silence]:
    """The gaps longer than `longer_than_s` between consecutive messages of every steady topic, by
    start: where the recording is missing what was published (a link down, a node dead, a
    starved recorder), since those topics never pause in a running system."""
    out = []
    for topic in STEADY_TOPICS:
        series = record.configurations.get(topic)
        times = series.t if series is not None else np.array([item.t for item in record.on(topic)])
        gaps = np.flatnonzero(np.diff(times) > longer_than_s)
        out += [Silence(topic, float(times[i]), float(times[i + 1])) for i in gaps]
    return sorted(out, key=lambda silence: (silence.start, silence.topic))


def verdict(record: RunRecord) -> str:
    """The run's outcome from the sequencer's last reported state."""
    states = record.on(topics.SEQUENCE_STATE.name)
    if not states:
        return "no sequencer state recorded"
    last = states[-1].msg
    name = enum_name(SequencerState, last.state)
    if last.state == SequencerState.COMPLETE:
        return f"deployed: sets {', '.join(last.released_sets) or 'none'} released"
    if last.state == SequencerState.ABORTED:
        return f"aborted at step {last.step_index} ({last.step_id}): {last.reason}"
    return f"not finished: last state {name} at step {last.step_index} ({last.step_id}){': ' + last.reason if last.reason else ''}"
