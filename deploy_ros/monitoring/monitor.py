"""The divergence monitor core: validates measured configurations and the predictor's stream,
judges each measurement against the admissible paths of its step (StructureJudge: shape, arm
symmetry, stalls, the predictor's timing envelope), tracks step settling and staleness, and
produces the verdict published as DivergenceReport.

What it trusts of the model is the path, not the timing: the step in effect and its release
envelope come from the predictor's stream (the newest point at or before a measurement's stamp);
how far along its path each arm is, the monitor reads off the measurement itself.

Time (deploy_ros.model.timebase): `now` is a `Now` of the monitor node's two readings, or one float
used as both. Sample stamps (made by the predictor and the sensors on their clocks) are judged
against the stamp reading: future, not after the newest, and too old; how long ago the newest
sample arrived is counted on the steady reading. Either one past stale_timeout_s is STALE. So
when the monitor's clock steps back, the samples that follow look future and are refused, and
the verdict is STALE once nothing has arrived for stale_timeout_s; when it steps forward, every
sample looks old: STALE at once. Never a verdict on data that stopped coming.
"""
from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass, field, fields
from typing import Mapping, Sequence

import numpy as np

from deploy_ros.model.messages import DivergenceLevel, DivergenceReport
from deploy_ros.model.structure import (
    ARMS, CHANNELS, DEPLOYED, FOLDED, FULL, SENSOR_BIAS_SPEC, SENSOR_NOISE_SPEC, ReleaseEnvelope, StructureSample)
from deploy_ros.model.timebase import Now, readings
from deploy_ros.model.validation import is_finite_number, require_finite, require_finite_fields
from deploy_ros.monitoring.alignment import ExpectedHistory, ExpectedPoint
from deploy_ros.monitoring.channels import MONITOR_CHANNELS, STRIP_CHANNELS
from deploy_ros.monitoring.detectors import (
    Chi2Detector, Chi2Limits, CusumDetector, CusumLimits, Detector, ResidualNoise, ThresholdDetector,
    ThresholdLimits)
from deploy_ros.monitoring.judge import Judgement, ShapeJudge, StructureJudge
from deploy_ros.monitoring.progress import PROGRESS_TESTS, ProgressLimits
from deploy_ros.prediction.path import AdmissiblePaths

PHASES = frozenset(range(FOLDED, DEPLOYED + 1))
MAX_SQUARES = 64 // ARMS
"""StructureConfiguration carries at most 64 strips."""

MAX_REPORTED_CHANNELS = 512
"""DivergenceReport carries at most 512 channel results; the worst are kept."""

PROGRESS_CHANNEL = "fold_progress"
"""DivergenceChannel.channel of a progress test's result, on the innermost square the release
moves (its other squares move with it)."""


def _default_thresholds() -> dict[str, ThresholdLimits]:
    angle = ThresholdLimits(warn=10.0, fatal=20.0, persistence=5)
    size = ThresholdLimits(warn=0.05, fatal=0.10, persistence=5)
    return {name: size if name.endswith("deployed_size") else angle for name in MONITOR_CHANNELS}


def _default_channel_phases() -> dict[str, frozenset[int]]:
    return {name: frozenset({FULL}) if name.endswith("strip_rotation") else PHASES
            for name in MONITOR_CHANNELS}


def _default_settle_tolerances() -> dict[str, float]:
    return {name: 0.02 if name == "deployed_size" else 3.0 for name in STRIP_CHANNELS}


def _default_noise_sigma() -> dict[str, float]:
    """The spread of a shape residual within the sensor spec: noise (1 sigma) and bias together."""
    return {name: float(value) for name, value in zip(STRIP_CHANNELS, np.hypot(SENSOR_NOISE_SPEC, SENSOR_BIAS_SPEC))}


def _default_cusum() -> dict[str, CusumLimits]:
    return {name: CusumLimits(drift=2.0, warn=7.0, fatal=14.0) for name in STRIP_CHANNELS}


DETECTORS = {
    "threshold": lambda config: ThresholdDetector(config.thresholds),
    "chi2": lambda config: Chi2Detector(config.chi2, config.residual_noise),
    "cusum": lambda config: CusumDetector(config.cusum, config.residual_noise),
}
"""Shape detector name → its construction from a MonitorConfig."""


@dataclass(frozen=True)
class MonitorConfig:
    """Monitor settings. Times in seconds on the monitor's clock; thresholds and tolerances in
    channel units (deg, or 1 for deployed_size).

    stale_timeout_s: newest measurement, expected sample or judged sample older than this (by
        its stamp, or since it arrived on the steady clock) → STALE.
    align_tolerance_s: how far past the newest expected sample (or before the oldest) a
        measurement's stamp may be and still be judged in that sample's step.
    history_s: expected stream kept for alignment.
    future_tolerance_s: how far ahead of the monitor's clock a stamp may be.
    settle_samples: consecutive judged samples at the step's end (every arm latched, every
        enabled strip channel within settle_tolerances).
    verbose: report every enabled shape channel, not only those that are not OK.
    thresholds: ThresholdDetector limits per shape channel (a channel left out is not judged by it).
    channel_phases: strip phases in which each shape channel is judged, by every detector.
    settle_tolerances: per strip channel, |shape residual| allowed for the step to count as settled.
    detectors: the shape detectors that run, by name (DETECTORS); the verdict is the worst of
        them and of the progress tests, which always run.
    noise_sigma: per strip channel, the shape residual's spread within spec (sensor noise and
        bias) that χ² and CUSUM normalize by and the projection weighs channels with.
    chi2: Chi2Detector limits. cusum: CusumDetector limits per strip channel.
    progress: the progress tests' limits (deploy_ros.monitoring.progress).
    """

    stale_timeout_s: float = 0.3
    align_tolerance_s: float = 0.05
    history_s: float = 2.0
    future_tolerance_s: float = 0.2
    settle_samples: int = 10
    verbose: bool = False
    thresholds: Mapping[str, ThresholdLimits] = field(default_factory=_default_thresholds)
    channel_phases: Mapping[str, frozenset[int]] = field(default_factory=_default_channel_phases)
    settle_tolerances: Mapping[str, float] = field(default_factory=_default_settle_tolerances)
    detectors: tuple[str, ...] = tuple(DETECTORS)
    noise_sigma: Mapping[str, float] = field(default_factory=_default_noise_sigma)
    chi2: Chi2Limits = Chi2Limits(window=3, warn=5.0, fatal=10.0, persistence=4)
    cusum: Mapping[str, CusumLimits] = field(default_factory=_default_cusum)
    progress: ProgressLimits = ProgressLimits()

    @property
    def residual_noise(self) -> ResidualNoise:
        return ResidualNoise(self.noise_sigma)

    @property
    def scale(self) -> np.ndarray:
        """noise_sigma in CHANNELS order: how the projection weighs the channels."""
        return np.array([self.noise_sigma[name] for name in STRIP_CHANNELS])

    def __post_init__(self):
        require_finite_fields(self, ("stale_timeout_s", "align_tolerance_s", "history_s", "future_tolerance_s"),
                              allow_zero=True)
        if self.settle_samples < 1:
            raise ValueError(f"settle_samples = {self.settle_samples!r} must be >= 1")
        unknown = set(self.thresholds) - set(MONITOR_CHANNELS)
        if unknown:
            raise ValueError(f"thresholds for unknown channels {sorted(unknown)}; channels are {MONITOR_CHANNELS}")
        if set(self.channel_phases) != set(MONITOR_CHANNELS):
            raise ValueError(f"channel_phases must name exactly the channels {MONITOR_CHANNELS}")
        for name, phases in self.channel_phases.items():
            if not set(phases) <= PHASES:
                raise ValueError(f"channel_phases[{name!r}] = {sorted(phases)} has phases outside {sorted(PHASES)}")
        if set(self.settle_tolerances) != set(STRIP_CHANNELS):
            raise ValueError(f"settle_tolerances must name exactly the channels {STRIP_CHANNELS}")
        require_finite({f"settle_tolerances[{name!r}]": value for name, value in self.settle_tolerances.items()})
        if not self.detectors or len(set(self.detectors)) != len(self.detectors) \
                or not set(self.detectors) <= set(DETECTORS):
            raise ValueError(f"detectors = {list(self.detectors)} must name one or more of {list(DETECTORS)}, "
                             f"each once")
        build_detectors(self)  # refuses bad noise, chi2 or cusum settings now, not at the first sample

    @classmethod
    def from_mapping(cls, params: Mapping) -> "MonitorConfig":
        """Config from nested plain data (YAML or ROS parameters) over the defaults, e.g.
        {"stale_timeout_s": 1.0, "thresholds": {"inner_fold": {"warn": 5.0}},
        "channel_phases": {"outer_fold": [1, 2]}, "settle_tolerances": {"deployed_size": 0.01},
        "detectors": ["threshold", "chi2"], "noise_sigma": {"outer_fold": 0.3}, "chi2": {"window": 3},
        "cusum": {"outer_fold": {"drift": 1.5}}, "progress": {"stall_s": 0.3}}; a threshold, chi2,
        cusum or progress entry overrides only the fields it names. Unknown keys are errors."""
        params = dict(params)
        defaults = cls()
        nested = dict(
            thresholds=_override_fields("thresholds", defaults.thresholds, params.pop("thresholds", {})),
            cusum=_override_fields("cusum", defaults.cusum, params.pop("cusum", {})),
            chi2=_with_fields("chi2", defaults.chi2, params.pop("chi2", {})),
            progress=_with_fields("progress", defaults.progress, params.pop("progress", {})),
            channel_phases={**defaults.channel_phases,
                            **{name: frozenset(value) for name, value in params.pop("channel_phases", {}).items()}},
            settle_tolerances={**defaults.settle_tolerances, **params.pop("settle_tolerances", {})},
            noise_sigma={**defaults.noise_sigma, **params.pop("noise_sigma", {})})
        if "detectors" in params:
            params["detectors"] = tuple(params["detectors"])
        unknown = set(params) - {item.name for item in fields(cls)}
        if unknown:
            raise ValueError(f"unknown monitor parameters {sorted(unknown)}")
        return cls(**params, **nested)


def _with_fields(what: str, base, given: Mapping):
    """`base` (a limits dataclass) with the fields `given` names replaced; unknown names are errors."""
    unknown = set(given) - set(vars(base))
    if unknown:
        raise ValueError(f"{what}: unknown fields {sorted(unknown)}; fields are {sorted(vars(base))}")
    return type(base)(**{**vars(base), **given})


def _override_fields(what: str, defaults: Mapping, overrides: Mapping) -> dict:
    """Per-channel limits with the named fields of each override replacing the default's."""
    limits = dict(defaults)
    for channel, fields_given in overrides.items():
        base = limits.get(channel)
        if base is None:
            raise ValueError(f"{what}: unknown channel {channel!r}; channels are {sorted(limits)}")
        limits[channel] = _with_fields(f"{what}[{channel!r}]", base, fields_given)
    return limits


def build_detectors(config: MonitorConfig) -> list[Detector]:
    """Fresh shape detectors (no state) for config.detectors, in that order."""
    return [DETECTORS[name](config) for name in config.detectors]


def build_shape_judge(paths: AdmissiblePaths, config: MonitorConfig) -> ShapeJudge:
    """A fresh ShapeJudge of `paths` with the settings of `config`."""
    return ShapeJudge(paths, build_detectors(config), config.scale, config.channel_phases, config.settle_tolerances)


@dataclass(frozen=True)
class ChannelResult:
    """deploy_ros_msgs/DivergenceChannel: one test on one channel of one strip; square numbered as
    in SquareConfiguration (1 = innermost); a progress test's on the innermost square released."""

    arm: int
    square: int
    channel: str
    detector: str
    level: DivergenceLevel
    residual: float
    statistic: float
    threshold: float
    persistence: int


@dataclass(frozen=True)
class MonitorVerdict(DivergenceReport):
    """deploy_ros_msgs/DivergenceReport with its channels (worst first), each arm's fold progress
    in the current release (NaN: none), the time scale the predictor's envelope had learned, and
    notes: what is reported but is no fault (an early latch)."""

    channels: tuple[ChannelResult, ...] = ()
    fold_progress: tuple[float, ...] = (math.nan,) * ARMS
    time_scale: float = 1.0
    notes: str = ""


@dataclass(frozen=True)
class MonitorStats:
    """Counters for diagnostics: samples accepted, judged, unaligned (outside the expected
    stream, counted but not judged) and rejected, with the last rejection's reason."""

    expected_accepted: int
    measured_accepted: int
    judged: int
    unaligned: int
    rejected: int
    last_rejection: str


class DivergenceMonitor:
    """Feed `add_expected` and `add_measured` as samples arrive (each returns None, or the
    reason the sample was rejected, changing nothing); publish `verdict(now)` periodically."""

    def __init__(self, paths: AdmissiblePaths, config: MonitorConfig = MonitorConfig(),
                 detectors: Sequence[Detector] | None = None):
        """`detectors`: the shape detectors, if not those config.detectors names."""
        n_squares = paths.timeline.module.n
        if not 1 <= n_squares <= MAX_SQUARES:
            raise ValueError(f"{n_squares} squares: StructureConfiguration carries 1..{MAX_SQUARES} per arm")
        self.config = config
        self.paths = paths
        shape = ShapeJudge(paths, list(detectors) if detectors is not None else build_detectors(config), config.scale,
                           config.channel_phases, config.settle_tolerances)
        self._judge = StructureJudge(shape, config.progress)
        timeline = paths.timeline
        self._released_square = {step: min(timeline.scheme[release].squares) for step, release in timeline.release_of_step.items()}
        self._values_shape = (len(CHANNELS), ARMS, n_squares)
        self._valid_phases: tuple | None = None  # (dtype, shape, bytes) of the last phases found valid
        self._history = ExpectedHistory(config.history_s, config.align_tolerance_s)
        self._newest_measured_s: float | None = None
        self._newest_judged_s: float | None = None
        # Steady readings of when the newest expected, measured and judged samples arrived.
        self._expected_at = self._measured_at = self._judged_at = None
        self._level = DivergenceLevel.OK
        self._results: tuple[ChannelResult, ...] = ()
        self._tau = np.full(ARMS, np.nan)
        self._early: dict[int, float] = {}
        self._settle_step: int | None = None
        self._settle_count = 0
        self._counts = dict(expected_accepted=0, measured_accepted=0, judged=0, unaligned=0, rejected=0)
        self._last_rejection = ""

    @property
    def stats(self) -> MonitorStats:
        return MonitorStats(**self._counts, last_rejection=self._last_rejection)

    def add_expected(self, point: ExpectedPoint, now: Now | float) -> str | None:
        """Add a point of the predictor's stream: the step in effect from its stamp on, and its envelope."""
        steady, stamp = _finite_readings(now)
        newest = self._history.newest
        reason = self._point_problem(point) or self._stamp_problem(
            point.stamp_s, None if newest is None else newest.stamp_s, stamp)
        if reason is not None:
            return self._reject("expected", reason)
        self._history.add(point)
        self._expected_at = steady
        self._counts["expected_accepted"] += 1
        return None

    def add_measured(self, sample: StructureSample, now: Now | float, sequence_step: int | None = None) -> str | None:
        """Add a measured configuration and judge it in the step in effect at its stamp.
        `sequence_step`: the step the sequencer was in at that stamp, when known; a stream point
        of another step is a prediction not yet of it, and the sample is not judged (unaligned)."""
        steady, stamp = _finite_readings(now)
        reason = self._sample_problem(sample) or self._stamp_problem(sample.stamp_s, self._newest_measured_s, stamp)
        if reason is not None:
            return self._reject("measured", reason)
        self._newest_measured_s, self._measured_at = sample.stamp_s, steady
        self._counts["measured_accepted"] += 1
        point = self._history.at(sample.stamp_s)
        if point is None or (sequence_step is not None and point.step_index != sequence_step):
            self._counts["unaligned"] += 1
        else:
            self._judge_sample(sample, point)
            self._judged_at = steady
        return None

    def verdict(self, now: Now | float) -> MonitorVerdict:
        """The verdict at `now` (stamped with its stamp reading): STALE (no channels, not settled)
        when data is missing or old, else the worst level of the last judged sample.
        measurement_age_s: the newest measurement's age by its stamp, or the time since it
        arrived (steady) if that is longer."""
        steady, stamp = _finite_readings(now)
        newest = self._history.newest
        step_index = 0 if newest is None else newest.step_index
        time_scale = 1.0 if newest is None else newest.envelope.time_scale
        age = (math.inf if self._newest_measured_s is None
               else max(0.0, stamp - self._newest_measured_s, steady - self._measured_at))
        stale_reason = self._stale_reason(steady, stamp)
        if stale_reason is not None:
            return MonitorVerdict(stamp_s=stamp, level=DivergenceLevel.STALE, step_index=step_index,
                                  step_settled=False, measurement_age_s=age, summary=f"STALE: {stale_reason}",
                                  time_scale=time_scale)
        settled = self._settle_step == step_index and self._settle_count >= self.config.settle_samples
        notes = "; ".join(f"arm {arm} latched early, {elapsed:.2f} s after its release"
                          for arm, elapsed in sorted(self._early.items()))
        return MonitorVerdict(stamp_s=stamp, level=self._level, step_index=step_index, step_settled=settled,
                              measurement_age_s=age, summary=self._summary(step_index, settled),
                              channels=self._results, fold_progress=tuple(float(v) for v in self._tau),
                              time_scale=time_scale, notes=notes)

    def _point_problem(self, point) -> str | None:
        """Why a point of the predictor's stream is refused, or None."""
        if not isinstance(point, ExpectedPoint):
            return f"not an ExpectedPoint but {type(point).__name__}"
        if not (isinstance(point.step_index, numbers.Integral) and 0 <= point.step_index <= len(self.paths)):
            return f"step_index = {point.step_index!r} is not a step of the sequence (0..{len(self.paths)})"
        if not (isinstance(point.step_progress, numbers.Real) and 0 <= point.step_progress <= 1):
            return f"step_progress = {point.step_progress!r} is not within 0..1"
        return _envelope_problem(point.envelope)

    def _sample_problem(self, sample) -> str | None:
        """Why a measured sample is refused (its stamp aside), or None."""
        if not isinstance(sample, StructureSample):
            return f"not a StructureSample but {type(sample).__name__}"
        values = sample.values
        if values.shape != self._values_shape:
            return f"values shape {values.shape} is not {self._values_shape} (channels, arms, squares)"
        if not _is_number(values.dtype):
            return f"values of dtype {values.dtype} are not numbers"
        finite = np.isfinite(values)
        if np.count_nonzero(finite) != finite.size:
            return f"NaN or infinite values in {[name for name, ok in zip(CHANNELS, finite.all(axis=(1, 2))) if not ok]}"
        phases = np.asarray(sample.phases)
        key = phases.dtype, phases.shape, phases.tobytes()
        if key != self._valid_phases:  # the phases change only when a strip changes phase
            whole = _is_integer(phases.dtype) or bool(np.all(phases == np.rint(phases)))
            if not whole or np.count_nonzero((phases >= FOLDED) & (phases <= DEPLOYED)) != phases.size:
                return f"phases outside {sorted(PHASES)}"
            self._valid_phases = key
        return None

    def _stamp_problem(self, stamp_s, newest_s: float | None, now: float) -> str | None:
        """Why a stamp is refused at stamp reading `now`: not a finite number, in the future, or
        not after the newest of its kind."""
        if not is_finite_number(stamp_s):
            return f"stamp {stamp_s!r} is not a finite number"
        if stamp_s > now + self.config.future_tolerance_s:
            return f"stamped {stamp_s - now:.3f} s in the future (tolerance {self.config.future_tolerance_s} s)"
        if newest_s is not None and stamp_s <= newest_s:
            return f"stamp {stamp_s:.6f} is not after the newest {newest_s:.6f} (repeated or going backwards)"
        return None

    def _reject(self, kind: str, reason: str) -> str:
        self._counts["rejected"] += 1
        self._last_rejection = f"{kind}: {reason}"
        return reason

    def _judge_sample(self, sample: StructureSample, point: ExpectedPoint) -> None:
        envelope = point.envelope
        if point.step_index != self._settle_step:
            self._early = {}
        judgement = self._judge.judge(float(sample.stamp_s), point.step_index, sample.values[None],
                                      envelope.release_stamps_s[None], envelope.latest_start_s,
                                      envelope.earliest_latch_s, envelope.latest_latch_s)
        level = int(judgement.level[0])
        if level == _OK and not self.config.verbose:  # nothing to report
            self._results = ()
        else:
            results = self._shape_results(judgement) + self._progress_results(judgement, point.step_index)
            results.sort(key=lambda result: (-result.level, -_relative(result)))
            self._results = tuple(results[:MAX_REPORTED_CHANNELS])
        self._level = _LEVELS[level]
        self._tau = judgement.shape.tau[0]
        if judgement.progress is not None and np.count_nonzero(judgement.progress.early):
            for arm in np.flatnonzero(judgement.progress.early[0]):
                self._early[int(arm)] = float(judgement.progress.latch_elapsed_s[0, arm])
        self._update_settling(bool(judgement.at_end[0]), point.step_index, sample.stamp_s)
        self._newest_judged_s = sample.stamp_s
        self._counts["judged"] += 1

    def _shape_results(self, judgement: Judgement) -> list[ChannelResult]:
        results = []
        for detector, outputs in judgement.shape.outputs.items():
            for channel, output in outputs.items():
                residuals = judgement.shape.residuals[channel]
                shown = residuals.enabled if self.config.verbose else output.level != DivergenceLevel.OK
                for row, square in zip(*np.nonzero(shown)):
                    results.append(ChannelResult(
                        arm=int(residuals.arms[row, square]), square=int(square) + 1, channel=channel,
                        detector=detector, level=DivergenceLevel(int(output.level[row, square])),
                        residual=float(residuals.values[row, square]), statistic=float(output.statistic[row, square]),
                        threshold=float(output.threshold[row, square]),
                        persistence=int(output.persistence[row, square])))
        return results

    def _progress_results(self, judgement: Judgement, step_index: int) -> list[ChannelResult]:
        if judgement.progress is None:
            return []
        square = self._released_square[step_index]
        results = []
        for test in PROGRESS_TESTS:
            output = judgement.progress.tests[test]
            for arm in np.flatnonzero(output.level[0] != DivergenceLevel.OK):
                results.append(ChannelResult(
                    arm=int(arm), square=square, channel=PROGRESS_CHANNEL, detector=test,
                    level=DivergenceLevel(int(output.level[0, arm])), residual=float(judgement.shape.tau[0, arm]),
                    statistic=float(output.statistic[0, arm]), threshold=float(output.threshold[0, arm]),
                    persistence=int(output.persistence[0, arm])))
        return results

    def _update_settling(self, at_end: bool, step_index: int, stamp_s: float) -> None:
        """Count consecutive judged samples at the step's end; restart the count when the step
        changes or after a gap longer than stale_timeout_s, so that settling is never claimed
        across stale data."""
        gap = self._newest_judged_s is None or stamp_s - self._newest_judged_s > self.config.stale_timeout_s
        if gap or step_index != self._settle_step:
            self._settle_step, self._settle_count = step_index, 0
        self._settle_count = self._settle_count + 1 if at_end else 0

    def _stale_reason(self, steady: float, stamp: float) -> str | None:
        """Why the verdict is STALE, or None: a kind of sample never seen, or its newest older
        than stale_timeout_s by its stamp, or arrived longer ago than that (steady)."""
        timeout = self.config.stale_timeout_s
        newest_expected = self._history.newest
        ages = (
            ("measurement", self._newest_measured_s, self._measured_at),
            ("expected configuration", None if newest_expected is None else newest_expected.stamp_s,
             self._expected_at),
            ("measurement aligned with the expected configuration", self._newest_judged_s, self._judged_at),
        )
        for what, stamp_s, arrived in ages:
            if stamp_s is None:
                return f"no {what} yet"
            if stamp - stamp_s > timeout:
                return f"newest {what} is {stamp - stamp_s:.3f} s old (timeout {timeout} s)"
            if steady - arrived > timeout:
                return f"newest {what} arrived {steady - arrived:.3f} s ago (timeout {timeout} s)"
        return None

    def _summary(self, step_index: int, settled: bool) -> str:
        if not self._results or self._level == DivergenceLevel.OK:
            return f"OK: step {step_index} {'settled' if settled else 'not settled'}"
        worst = self._results[0]
        diverging = sum(result.level != DivergenceLevel.OK for result in self._results)
        unit = " s" if worst.channel == PROGRESS_CHANNEL else ""
        return (f"{self._level.name}: {diverging} result(s) diverging; worst {worst.detector} on {worst.channel} "
                f"arm {worst.arm} square {worst.square}: {worst.statistic:+.3g}{unit} over {worst.threshold:.3g}{unit} "
                f"for {worst.persistence} samples")


_OK = int(DivergenceLevel.OK)
_LEVELS = tuple(DivergenceLevel)
"""DivergenceLevel by value."""


@functools.lru_cache
def _is_number(dtype: np.dtype) -> bool:
    return np.issubdtype(dtype, np.number)


@functools.lru_cache
def _is_integer(dtype: np.dtype) -> bool:
    return np.issubdtype(dtype, np.integer)


def _relative(result: ChannelResult) -> float:
    """How far over its threshold a result is, for ordering."""
    return result.statistic / result.threshold if result.threshold > 0 else result.statistic


def _envelope_problem(envelope) -> str | None:
    """Why a release envelope is refused, or None."""
    if not isinstance(envelope, ReleaseEnvelope):
        return f"envelope is not a ReleaseEnvelope but {type(envelope).__name__}"
    stamps = np.asarray(envelope.release_stamps_s, dtype=float)
    if stamps.shape != (ARMS,) or np.isinf(stamps).any():
        return f"envelope release stamps {stamps.tolist()} are not {ARMS} finite stamps or NaN"
    limits = (envelope.earliest_latch_s, envelope.latest_start_s, envelope.latest_latch_s)
    if any(math.isnan(value) or value < 0 for value in limits) or math.isinf(envelope.earliest_latch_s):
        return f"envelope limits {limits} must be >= 0 (earliest latch finite)"
    if not envelope.latest_start_s <= envelope.latest_latch_s or not envelope.earliest_latch_s <= envelope.latest_latch_s:
        return (f"envelope out of order: latest start {envelope.latest_start_s}, earliest latch "
                f"{envelope.earliest_latch_s}, latest latch {envelope.latest_latch_s}")
    if not (is_finite_number(envelope.time_scale) and envelope.time_scale > 0):
        return f"envelope time_scale = {envelope.time_scale!r} must be finite and > 0"
    if not (is_finite_number(envelope.arm_spread) and envelope.arm_spread >= 0) or envelope.releases_learned < 0:
        return f"envelope arm_spread {envelope.arm_spread!r} / releases_learned {envelope.releases_learned!r} invalid"
    return None


def _finite_readings(now: Now | float) -> tuple[float, float]:
    """(steady, stamp) of `now`; ValueError if either is not finite."""
    steady, stamp = readings(now)
    if not (is_finite_number(steady) and is_finite_number(stamp)):
        raise ValueError(f"monitor clock {now!r} is not finite")
    return steady, stamp
