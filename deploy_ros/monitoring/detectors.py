"""Residual detectors, all on the Detector protocol: a fixed threshold with a persistence count
(as the cFS Limit Checker does) on raw residuals, and a windowed χ² per strip and a two-sided
CUSUM per channel on noise-normalized residuals (see ResidualNoise). The monitor runs them on
shape residuals: measured minus the nearest admissible configuration."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Protocol, Sequence

import numpy as np

from deploy_ros.model.messages import DivergenceLevel
from deploy_ros.model.validation import is_finite_number
from deploy_ros.monitoring.channels import STRIP_CHANNELS, SYMMETRY_CHANNELS, Residuals


@dataclass(frozen=True)
class DetectorOutput:
    """One detector's judgement of one channel, arrays shaped like the channel's residuals:
    level (DivergenceLevel values), the statistic compared with the threshold, that threshold,
    and the consecutive samples over it."""

    level: np.ndarray
    statistic: np.ndarray
    threshold: np.ndarray
    persistence: np.ndarray


class Detector(Protocol):
    """Judges each time-aligned residual sample. `update` is called once per judged sample,
    with its stamp, and returns an output for each channel it judges, keyed by the input
    channel name (a ChannelOutputs, or any mapping); elements not enabled must come out OK.
    Detectors keep their own state."""

    name: str

    def update(self, residuals: Residuals, now: float) -> Mapping[str, DetectorOutput]:
        ...


class ChannelOutputs(Mapping[str, DetectorOutput]):
    """A detector's outputs by channel, kept as arrays stacked over channels (`stacks`: (names,
    level, statistic, threshold, persistence), the arrays with the channel first); a channel's a
    view made when asked for, since a judgement that is all OK is never looked at channel by
    channel; `levels` the stacked level arrays, for the worst level."""

    def __init__(self, *stacks: tuple):
        self._stacks = stacks
        self._where = {name: (index, k) for index, stack in enumerate(stacks) for k, name in enumerate(stack[0])}
        self.levels = [stack[1] for stack in stacks]

    def __getitem__(self, name: str) -> DetectorOutput:
        index, k = self._where[name]
        _, level, statistic, threshold, persistence = self._stacks[index]
        return DetectorOutput(level[k], statistic[k], threshold[k], persistence[k])

    def __iter__(self):
        return iter(self._where)

    def __len__(self) -> int:
        return len(self._where)


def worst_level(outputs: Mapping[str, DetectorOutput], batch: int, squares: int) -> np.ndarray:
    """The worst level of a detector's outputs per run (batch,), their elements laid out (rows,
    batch x squares)."""
    levels = outputs.levels if isinstance(outputs, ChannelOutputs) else [o.level for o in outputs.values()]
    worst = np.zeros(batch, dtype=np.uint8)
    for level in levels:
        worst = np.maximum(worst, level.reshape(-1, batch, squares).max(axis=(0, 2)))
    return worst


_OK, _WARN, _FATAL = int(DivergenceLevel.OK), int(DivergenceLevel.WARN), int(DivergenceLevel.FATAL)


class PersistentLevels:
    """Levels from a statistic per output key: WARN (FATAL) once it has been over warn (fatal)
    for `persistence` consecutive enabled samples; disabled elements are OK and restart the count.
    warn and fatal may be arrays broadcasting against the statistic."""

    def __init__(self):
        self._over: dict[tuple[str, str], np.ndarray] = {}

    def judge(self, key: str, statistic: np.ndarray, enabled: np.ndarray, warn, fatal,
              persistence: int) -> DetectorOutput:
        over_warn = self._count((key, "warn"), enabled & (statistic > warn))
        over_fatal = self._count((key, "fatal"), enabled & (statistic > fatal))
        is_fatal = over_fatal >= persistence
        level = np.where(is_fatal, _FATAL, (over_warn >= persistence) * _WARN).astype(np.uint8)
        return DetectorOutput(level=level, statistic=statistic,
                              threshold=np.where(is_fatal, fatal, warn),
                              persistence=np.where(is_fatal, over_fatal, over_warn))

    def _count(self, key: tuple[str, str], over: np.ndarray) -> np.ndarray:
        """Consecutive-over counts after this sample: +1 where over, 0 elsewhere."""
        previous = self._over.get(key)
        self._over[key] = counts = over.astype(np.int64) if previous is None else (previous + 1) * over
        return counts


def _require_warn_below_fatal(kind: str, warn: float, fatal: float) -> None:
    if not (is_finite_number(warn) and is_finite_number(fatal) and 0 < warn < fatal):
        raise ValueError(f"{kind} limits need 0 < warn < fatal, both finite; got warn={warn!r} fatal={fatal!r}")


def _require_count(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} = {value!r} must be an integer >= 1")


@dataclass(frozen=True)
class ThresholdLimits:
    """|residual| above `warn` for `persistence` consecutive samples is WARN; above `fatal`
    for `persistence` consecutive samples is FATAL. Channel units (deg or 1)."""

    warn: float
    fatal: float
    persistence: int

    def __post_init__(self):
        _require_warn_below_fatal("threshold", self.warn, self.fatal)
        _require_count("persistence", self.persistence)


class ThresholdDetector:
    """Fixed thresholds with a persistence count per channel element: a count of consecutive
    samples over each threshold, reset by a sample within it or by the element being
    disabled; a single outlier therefore never trips. Channels without limits are not judged.
    The strip channels are judged as one array, the symmetry channels as another."""

    name = "threshold"

    def __init__(self, limits: Mapping[str, ThresholdLimits]):
        self._groups = []  # (key, names, their rows of the stacked residuals, warn, fatal, persistence)
        for key, names in (("strip", STRIP_CHANNELS), ("symmetry", SYMMETRY_CHANNELS)):
            judged = [name for name in names if name in limits]
            if judged:
                warn, fatal, persistence = (np.array([getattr(limits[c], field) for c in judged])[:, None, None]
                                            for field in ("warn", "fatal", "persistence"))
                self._groups.append((key, tuple(judged), np.array([names.index(c) for c in judged]), warn, fatal,
                                     persistence))
        self._levels = PersistentLevels()

    def update(self, residuals: Residuals, now: float) -> ChannelOutputs:
        stacks = []
        for key, names, rows, warn, fatal, persistence in self._groups:
            values, enabled = ((residuals.strip_values, residuals.strip_enabled) if key == "strip"
                               else (residuals.symmetry_values, residuals.symmetry_enabled))
            output = self._levels.judge(key, np.abs(values[rows]), enabled[rows], warn, fatal, persistence)
            stacks.append((names, output.level, output.statistic, output.threshold, output.persistence))
        return ChannelOutputs(*stacks)


@dataclass(frozen=True)
class ResidualNoise:
    """What a residual within spec looks like, for noise normalization: its spread `sigma`
    (1 σ, channel units) per strip channel; z = residual / sigma."""

    sigma: Mapping[str, float]

    def __post_init__(self):
        if set(self.sigma) != set(STRIP_CHANNELS):
            raise ValueError(f"noise sigma must name exactly the channels {STRIP_CHANNELS}, got {sorted(self.sigma)}")
        for channel, sigma in self.sigma.items():
            if not (is_finite_number(sigma) and sigma > 0):
                raise ValueError(f"noise sigma[{channel!r}] = {sigma!r} must be finite and > 0")

    def scale(self, channels: Sequence[str]) -> np.ndarray:
        """The sigma of the given strip channels, shaped (channels, 1, 1) to divide stacked residuals by."""
        return np.array([self.sigma[channel] for channel in channels])[:, None, None]


@dataclass(frozen=True)
class Chi2Limits:
    """χ² per degree of freedom of one strip: the squared normalized residuals of its enabled
    strip channels summed over the last `window` samples, divided by their count (mean 1 under
    nominal Gaussian noise). Over `warn` (`fatal`) for `persistence` consecutive samples is WARN
    (FATAL); persistence > window means a single outlier sample never trips it."""

    window: int
    warn: float
    fatal: float
    persistence: int

    def __post_init__(self):
        _require_count("chi2 window", self.window)
        _require_warn_below_fatal("chi2", self.warn, self.fatal)
        _require_count("chi2 persistence", self.persistence)


class Chi2Detector:
    """Windowed χ² on noise-normalized residuals, one statistic per strip over its channels;
    reported on the channel contributing most in the current sample (the others stay OK)."""

    name = "chi2"

    def __init__(self, limits: Chi2Limits, noise: ResidualNoise):
        self._limits = limits
        self._sigma = noise.scale(STRIP_CHANNELS)
        self._channel_index = np.arange(len(STRIP_CHANNELS))[:, None, None]
        self._squares: np.ndarray | None = None  # (window, arms, squares): per-sample sums of z²
        self._dof: np.ndarray | None = None
        self._next = 0
        self._levels = PersistentLevels()

    def update(self, residuals: Residuals, now: float) -> ChannelOutputs:
        enabled = residuals.strip_enabled
        z = residuals.strip_values / self._sigma
        z_squared = np.where(enabled, z * z, 0.0)
        if self._squares is None:
            self._squares = np.zeros((self._limits.window,) + enabled.shape[1:])
            self._dof = np.zeros(self._squares.shape)
        self._squares[self._next] = z_squared.sum(axis=0)
        self._dof[self._next] = enabled.sum(axis=0)
        self._next = (self._next + 1) % self._limits.window
        dof = self._dof.sum(axis=0)
        statistic = np.divide(self._squares.sum(axis=0), dof, out=np.zeros(dof.shape), where=dof > 0)
        strip = self._levels.judge("strip", statistic, enabled.any(axis=0), self._limits.warn,
                                   self._limits.fatal, self._limits.persistence)
        dominant = np.where(enabled, z_squared, -1.0).argmax(axis=0)
        level = np.where(dominant == self._channel_index, strip.level, _OK).astype(np.uint8)
        shape = level.shape
        return ChannelOutputs((STRIP_CHANNELS, level, np.broadcast_to(strip.statistic, shape),
                               np.broadcast_to(strip.threshold, shape), np.broadcast_to(strip.persistence, shape)))


@dataclass(frozen=True)
class CusumLimits:
    """Two-sided CUSUM of one channel's normalized residual z, each sample adding at most warn/2
    so that a single outlier never trips it: S⁺ = max(0, S⁺ + min(z − drift, warn/2)), S⁻ likewise
    with −z; max(S⁺, S⁻) over `warn` is WARN, over `fatal` FATAL. drift (σ) is the bias ignored
    and the slack for samples within spec; warn/fatal (σ) trade latency against false alarms."""

    drift: float
    warn: float
    fatal: float

    def __post_init__(self):
        if not (is_finite_number(self.drift) and self.drift > 0):
            raise ValueError(f"cusum drift = {self.drift!r} must be finite and > 0")
        _require_warn_below_fatal("cusum", self.warn, self.fatal)


class CusumDetector:
    """Two-sided CUSUM per strip channel element on noise-normalized residuals; sums restart
    at zero while the element is disabled. A slow drift that never crosses a fixed threshold
    still accumulates here. Strip channels without limits are not judged."""

    name = "cusum"

    def __init__(self, limits: Mapping[str, CusumLimits], noise: ResidualNoise):
        unknown = set(limits) - set(STRIP_CHANNELS)
        if unknown:
            raise ValueError(f"cusum limits for {sorted(unknown)}: CUSUM judges only the strip channels {STRIP_CHANNELS}")
        self._channels = [channel for channel in STRIP_CHANNELS if channel in limits]
        self._drift, self._warn, self._fatal = (
            np.array([getattr(limits[channel], name) for channel in self._channels])[:, None, None]
            for name in ("drift", "warn", "fatal"))
        self._step_cap = self._warn / 2
        self._rows = np.array([STRIP_CHANNELS.index(channel) for channel in self._channels])
        self._sigma = noise.scale(self._channels)
        self._upper: np.ndarray | float = 0.0
        self._lower: np.ndarray | float = 0.0
        self._levels = PersistentLevels()

    def update(self, residuals: Residuals, now: float) -> ChannelOutputs:
        if not self._channels:
            return ChannelOutputs()
        enabled, z = residuals.strip_enabled[self._rows], residuals.strip_values[self._rows] / self._sigma
        self._upper = np.where(enabled, np.maximum(0.0, self._upper + np.minimum(z - self._drift, self._step_cap)), 0.0)
        self._lower = np.where(enabled, np.maximum(0.0, self._lower + np.minimum(-z - self._drift, self._step_cap)), 0.0)
        output = self._levels.judge("cusum", np.maximum(self._upper, self._lower), enabled, self._warn,
                                    self._fatal, 1)
        return ChannelOutputs((self._channels, output.level, output.statistic, output.threshold, output.persistence))
