"""The divergence monitor core: validates and time-aligns measured against expected
configurations, runs the detectors, tracks step settling and staleness, and produces the
verdict published as DivergenceReport (issue 4; detectors extend it for issue 7).

Time (deploy_ros.timebase; issue 8, clock jumps): `now` is a `Now` of the monitor node's two
readings, or one float used as both. Sample stamps (made by the predictor and the sensors on
their clocks) are judged against the stamp reading: future, not after the newest, and too old;
how long ago the newest sample arrived is counted on the steady reading. Either one past
stale_timeout_s is STALE. So when the monitor's clock steps back, the samples that follow look
future and are refused, and the verdict is STALE once nothing has arrived for stale_timeout_s
(by stamps alone the last sample would look ever younger); when it steps forward, every
sample looks old: STALE at once. Never a verdict on data that stopped coming.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields
from typing import Mapping, Sequence

import numpy as np

from deploy_ros.configuration import ARMS, CHANNELS, DEPLOYED, FOLDED, FULL, StructureSample
from deploy_ros.monitoring.alignment import AlignedExpected, ExpectedHistory, ExpectedPoint
from deploy_ros.monitoring.channels import (
    MONITOR_CHANNELS, STRIP_CHANNELS, ChannelResiduals, compute_residuals)
from deploy_ros.monitoring.detectors import (
    Chi2Detector, Chi2Limits, CusumDetector, CusumLimits, Detector, ResidualNoise, ThresholdDetector,
    ThresholdLimits)
from deploy_ros.sequencing.interfaces import DivergenceLevel, DivergenceReport
from deploy_ros.validation import require_finite, require_finite_fields
from deploy_ros.timebase import Now, readings

PHASES = frozenset(range(FOLDED, DEPLOYED + 1))
MAX_SQUARES = 64 // ARMS
"""StructureConfiguration carries at most 64 strips."""

MAX_REPORTED_CHANNELS = 512
"""DivergenceReport carries at most 512 channel results; the worst are kept."""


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
    """The sensor noise spec (1 σ), as the structure simulator's defaults."""
    return {name: 0.002 if name == "deployed_size" else 0.2 for name in STRIP_CHANNELS}


def _default_cusum() -> dict[str, CusumLimits]:
    return {name: CusumLimits(drift=2.0, warn=7.0, fatal=14.0) for name in STRIP_CHANNELS}


DETECTORS = {
    "threshold": lambda config: ThresholdDetector(config.thresholds),
    "chi2": lambda config: Chi2Detector(config.chi2, config.residual_noise),
    "cusum": lambda config: CusumDetector(config.cusum, config.residual_noise),
}
"""Detector name → its construction from a MonitorConfig."""


@dataclass(frozen=True)
class MonitorConfig:
    """Monitor settings. Times in seconds on the monitor's clock; thresholds and tolerances in
    channel units (deg, or 1 for deployed_size).

    stale_timeout_s: newest measurement, expected sample or judged sample older than this (by
        its stamp, or since it arrived on the steady clock) → STALE.
    align_tolerance_s: how far outside the expected history a stamp may be extrapolated.
    history_s: expected history kept for alignment.
    future_tolerance_s: how far ahead of the monitor's clock a stamp may be.
    settle_samples: consecutive judged samples at the step's end within settle_tolerances.
    verbose: report every enabled channel, not only those that are not OK.
    thresholds: ThresholdDetector limits per channel (a channel left out is not judged by it).
    channel_phases: strip phases in which each channel is judged (expected phase), by every detector.
    settle_tolerances: per strip channel, |residual| allowed for the step to count as settled.
    detectors: the detectors that run, by name (DETECTORS); the verdict is the worst of them.
    noise_sigma, timing_tolerance_s: the residual spread within spec that χ² and CUSUM
        normalize by (ResidualNoise): sensor noise per strip channel, prediction timing error.
    chi2: Chi2Detector limits. cusum: CusumDetector limits per strip channel.
    """

    n_squares: int = 3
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
    timing_tolerance_s: float = 0.05
    chi2: Chi2Limits = Chi2Limits(window=3, warn=5.0, fatal=10.0, persistence=4)
    cusum: Mapping[str, CusumLimits] = field(default_factory=_default_cusum)

    @property
    def residual_noise(self) -> ResidualNoise:
        return ResidualNoise(self.noise_sigma, self.timing_tolerance_s)

    def __post_init__(self):
        if not 1 <= self.n_squares <= MAX_SQUARES:
            raise ValueError(f"n_squares = {self.n_squares!r} must be within 1..{MAX_SQUARES}")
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
        "cusum": {"outer_fold": {"drift": 1.5}}}; a threshold, chi2 or cusum entry overrides only
        the fields it names. Unknown keys are errors."""
        params = dict(params)
        defaults = cls()
        nested = dict(
            thresholds=_override_fields("thresholds", defaults.thresholds, params.pop("thresholds", {})),
            cusum=_override_fields("cusum", defaults.cusum, params.pop("cusum", {})),
            chi2=Chi2Limits(**{**vars(defaults.chi2), **params.pop("chi2", {})}),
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


def _override_fields(what: str, defaults: Mapping, overrides: Mapping) -> dict:
    """Per-channel limits with the named fields of each override replacing the default's."""
    limits = dict(defaults)
    for channel, fields_given in overrides.items():
        base = limits.get(channel)
        if base is None:
            raise ValueError(f"{what}: unknown channel {channel!r}; channels are {sorted(limits)}")
        limits[channel] = type(base)(**{**vars(base), **fields_given})
    return limits


def build_detectors(config: MonitorConfig) -> list[Detector]:
    """Fresh detectors (no state) for config.detectors, in that order."""
    return [DETECTORS[name](config) for name in config.detectors]


@dataclass(frozen=True)
class ChannelResult:
    """deploy_ros_msgs/DivergenceChannel: one detector on one channel of one strip; square
    numbered as in SquareConfiguration (1 = innermost)."""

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
    """deploy_ros_msgs/DivergenceReport with its channels (worst first)."""

    channels: tuple[ChannelResult, ...] = ()


@dataclass(frozen=True)
class MonitorStats:
    """Counters for diagnostics: samples accepted, judged, unaligned (outside the expected
    history, counted but not judged) and rejected, with the last rejection's reason."""

    expected_accepted: int
    measured_accepted: int
    judged: int
    unaligned: int
    rejected: int
    last_rejection: str


class DivergenceMonitor:
    """Feed `add_expected` and `add_measured` as samples arrive (each returns None, or the
    reason the sample was rejected, changing nothing); publish `verdict(now)` periodically."""

    def __init__(self, config: MonitorConfig = MonitorConfig(), detectors: Sequence[Detector] | None = None):
        self.config = config
        self._detectors = list(detectors) if detectors is not None else build_detectors(config)
        self._history = ExpectedHistory(config.history_s, config.align_tolerance_s)
        self._newest_measured_s: float | None = None
        self._newest_judged_s: float | None = None
        # Steady readings of when the newest expected, measured and judged samples arrived.
        self._expected_at = self._measured_at = self._judged_at = None
        self._level = DivergenceLevel.OK
        self._results: tuple[ChannelResult, ...] = ()
        self._settle_step: int | None = None
        self._settle_count = 0
        self._counts = dict(expected_accepted=0, measured_accepted=0, judged=0, unaligned=0, rejected=0)
        self._last_rejection = ""

    @property
    def stats(self) -> MonitorStats:
        return MonitorStats(**self._counts, last_rejection=self._last_rejection)

    def add_expected(self, sample: StructureSample, step_progress: float, now: Now | float) -> str | None:
        """Add the predictor's expected configuration; step_progress = 1 marks the step's end."""
        steady, stamp = _finite_readings(now)
        newest = self._history.newest
        reason = None
        if not (isinstance(step_progress, numbers.Real) and 0 <= step_progress <= 1):
            reason = f"step_progress = {step_progress!r} is not within 0..1"
        elif not (isinstance(sample.step_index, numbers.Integral) and sample.step_index >= 0):
            reason = f"step_index = {sample.step_index!r} is not a non-negative integer"
        reason = reason or self._sample_problem(sample, None if newest is None else newest.sample.stamp_s, stamp)
        if reason is not None:
            return self._reject("expected", reason)
        self._history.add(ExpectedPoint(sample, float(step_progress)))
        self._expected_at = steady
        self._counts["expected_accepted"] += 1
        return None

    def add_measured(self, sample: StructureSample, now: Now | float) -> str | None:
        """Add a measured configuration and judge it against the expected one at its stamp."""
        steady, stamp = _finite_readings(now)
        reason = self._sample_problem(sample, self._newest_measured_s, stamp)
        if reason is not None:
            return self._reject("measured", reason)
        self._newest_measured_s, self._measured_at = sample.stamp_s, steady
        self._counts["measured_accepted"] += 1
        aligned = self._history.at(sample.stamp_s)
        if aligned is None:
            self._counts["unaligned"] += 1
        else:
            self._judge(sample, aligned)
            self._judged_at = steady
        return None

    def verdict(self, now: Now | float) -> MonitorVerdict:
        """The verdict at `now` (stamped with its stamp reading): STALE (no channels, not settled)
        when data is missing or old, else the worst level of the last judged sample.
        measurement_age_s: the newest measurement's age by its stamp, or the time since it
        arrived (steady) if that is longer."""
        steady, stamp = _finite_readings(now)
        newest = self._history.newest
        step_index = 0 if newest is None else newest.sample.step_index
        age = (math.inf if self._newest_measured_s is None
               else max(0.0, stamp - self._newest_measured_s, steady - self._measured_at))
        stale_reason = self._stale_reason(steady, stamp)
        if stale_reason is not None:
            return MonitorVerdict(stamp_s=stamp, level=DivergenceLevel.STALE, step_index=step_index,
                                  step_settled=False, measurement_age_s=age, summary=f"STALE: {stale_reason}")
        settled = self._settle_step == step_index and self._settle_count >= self.config.settle_samples
        return MonitorVerdict(stamp_s=stamp, level=self._level, step_index=step_index, step_settled=settled,
                              measurement_age_s=age, summary=self._summary(step_index, settled),
                              channels=self._results)

    def _sample_problem(self, sample, newest_s: float | None, now: float) -> str | None:
        """Why a sample is refused at stamp reading `now`, or None."""
        if not isinstance(sample, StructureSample):
            return f"not a StructureSample but {type(sample).__name__}"
        shape = (len(CHANNELS), ARMS, self.config.n_squares)
        if sample.values.shape != shape:
            return f"values shape {sample.values.shape} is not {shape} (channels, arms, squares)"
        if not (isinstance(sample.stamp_s, numbers.Real) and math.isfinite(sample.stamp_s)):
            return f"stamp {sample.stamp_s!r} is not a finite number"
        if not np.issubdtype(sample.values.dtype, np.number):
            return f"values of dtype {sample.values.dtype} are not numbers"
        finite = np.isfinite(sample.values).all(axis=(1, 2))
        if not finite.all():
            return f"NaN or infinite values in {[name for name, ok in zip(CHANNELS, finite) if not ok]}"
        if not np.isin(sample.phases, list(PHASES)).all():
            return f"phases outside {sorted(PHASES)}"
        if sample.stamp_s > now + self.config.future_tolerance_s:
            return (f"stamped {sample.stamp_s - now:.3f} s in the future "
                    f"(tolerance {self.config.future_tolerance_s} s)")
        if newest_s is not None and sample.stamp_s <= newest_s:
            return f"stamp {sample.stamp_s:.6f} is not after the newest {newest_s:.6f} (repeated or going backwards)"
        return None

    def _reject(self, kind: str, reason: str) -> str:
        self._counts["rejected"] += 1
        self._last_rejection = f"{kind}: {reason}"
        return reason

    def _judge(self, sample: StructureSample, aligned: AlignedExpected) -> None:
        residuals = compute_residuals(sample.values, aligned.values, aligned.phases, self.config.channel_phases,
                                      aligned.rates)
        results = []
        for detector in self._detectors:
            for channel, output in detector.update(residuals, sample.stamp_s).items():
                channel_residuals = residuals[channel]
                shown = channel_residuals.enabled if self.config.verbose else output.level != DivergenceLevel.OK
                for row, square in zip(*np.nonzero(shown)):
                    results.append(ChannelResult(
                        arm=int(channel_residuals.arms[row, square]), square=int(square) + 1, channel=channel,
                        detector=detector.name, level=DivergenceLevel(int(output.level[row, square])),
                        residual=float(channel_residuals.values[row, square]),
                        statistic=float(output.statistic[row, square]),
                        threshold=float(output.threshold[row, square]),
                        persistence=int(output.persistence[row, square])))
        results.sort(key=lambda result: (-result.level, -result.statistic / result.threshold))
        self._results = tuple(results[:MAX_REPORTED_CHANNELS])
        self._level = max((result.level for result in results), default=DivergenceLevel.OK)
        self._update_settling(residuals, aligned, sample.stamp_s)
        self._newest_judged_s = sample.stamp_s
        self._counts["judged"] += 1

    def _update_settling(self, residuals: Mapping[str, ChannelResiduals], aligned: AlignedExpected,
                         stamp_s: float) -> None:
        """Count consecutive judged samples at the step's end with every enabled strip channel
        within its settle tolerance; restart the count when the step changes or after a gap
        longer than stale_timeout_s, so that settling is never claimed across stale data."""
        gap = self._newest_judged_s is None or stamp_s - self._newest_judged_s > self.config.stale_timeout_s
        if gap or aligned.step_index != self._settle_step:
            self._settle_step, self._settle_count = aligned.step_index, 0
        within = all(np.all(np.abs(residuals[name].values[residuals[name].enabled]) <= tolerance)
                     for name, tolerance in self.config.settle_tolerances.items())
        self._settle_count = self._settle_count + 1 if within and aligned.step_progress >= 1 else 0

    def _stale_reason(self, steady: float, stamp: float) -> str | None:
        """Why the verdict is STALE, or None: a kind of sample never seen, or its newest older
        than stale_timeout_s by its stamp, or arrived longer ago than that (steady)."""
        timeout = self.config.stale_timeout_s
        newest_expected = self._history.newest
        ages = (
            ("measurement", self._newest_measured_s, self._measured_at),
            ("expected configuration", None if newest_expected is None else newest_expected.sample.stamp_s,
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
        return (f"{self._level.name}: {diverging} channel result(s) diverging; worst {worst.channel} "
                f"arm {worst.arm} square {worst.square}: residual {worst.residual:+.3g} over "
                f"{worst.threshold:.3g} for {worst.persistence} samples ({worst.detector})")


def _finite_readings(now: Now | float) -> tuple[float, float]:
    """(steady, stamp) of `now`; ValueError if either is not finite."""
    steady, stamp = readings(now)
    if not (math.isfinite(steady) and math.isfinite(stamp)):
        raise ValueError(f"monitor clock {now!r} is not finite")
    return steady, stamp
