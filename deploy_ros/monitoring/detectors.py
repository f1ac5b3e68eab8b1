"""Residual detectors, all on the Detector protocol: a fixed threshold with a persistence count
(as the cFS Limit Checker does) on raw residuals, and a windowed χ² per strip and a two-sided
CUSUM per channel on noise-normalized residuals (see ResidualNoise). The monitor runs them on
shape residuals: measured minus the nearest admissible configuration."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np

from deploy_ros.model.messages import DivergenceLevel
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
    """A detector's outputs by channel, kept stacked over channels: `index` maps a channel to
    (stack, row), `stacks()` makes the stacks (each with level, statistic, threshold and
    persistence arrays, the channel first) when a channel is first asked for, since a judgement
    that is all OK is never looked at channel by channel; `levels` the arrays that may hold a
    level other than OK, laid out (..., batch x squares), for the worst level."""

    def __init__(self, index: Mapping[str, tuple[int, int]], levels: Sequence[np.ndarray],
                 stacks: Callable[[], Sequence]):
        self._index, self.levels, self._make, self._stacks = index, levels, stacks, None

    def __getitem__(self, name: str) -> DetectorOutput:
        stack, k = self._index[name]
        if self._stacks is None:
            self._stacks = self._make()
        output = self._stacks[stack]
        return DetectorOutput(output.level[k], output.statistic[k], output.threshold[k], output.persistence[k])

    def __iter__(self):
        return iter(self._index)

    def __len__(self) -> int:
        return len(self._index)


def channel_index(*stacks: Sequence[str]) -> dict[str, tuple[int, int]]:
    """ChannelOutputs.index of stacks of these channel names."""
    return {name: (index, k) for index, names in enumerate(stacks) for k, name in enumerate(names)}


def worst_level(outputs: Mapping[str, DetectorOutput], batch: int, squares: int) -> np.ndarray:
    """The worst level of a detector's outputs per run (batch,), their elements laid out (rows,
    batch x squares)."""
    levels = outputs.levels if isinstance(outputs, ChannelOutputs) else [o.level for o in outputs.values()]
    worst = np.zeros(batch, dtype=np.uint8)
    for level in levels:
        worst = np.maximum(worst, level.reshape(-1, batch, squares).max(axis=(0, 2)))
    return worst


_OK, _WARN, _FATAL = int(DivergenceLevel.OK), int(DivergenceLevel.WARN), int(DivergenceLevel.FATAL)


class Persistent:
    """A statistic judged by PersistentLevels: its level, and, made when asked for, the
    threshold in force (fatal where FATAL, else warn) and the consecutive samples over it.
    `quiet`: no element was over warn, so every level is OK."""

    def __init__(self, level: np.ndarray, statistic: np.ndarray, warn, fatal, counts: tuple | None):
        self.level, self.statistic, self.quiet = level, statistic, counts is None
        self._warn, self._fatal, self._counts = warn, fatal, counts

    @functools.cached_property
    def threshold(self) -> np.ndarray:
        if self.quiet:
            return np.broadcast_to(self._warn, self.level.shape)
        return np.where(self.level == _FATAL, self._fatal, self._warn)

    @functools.cached_property
    def persistence(self) -> np.ndarray:
        if self.quiet:
            return np.zeros(self.level.shape, dtype=np.int64)
        over_warn, over_fatal = self._counts
        return np.where(self.level == _FATAL, over_fatal, over_warn)


class PersistentLevels:
    """Levels from a statistic per output key: WARN (FATAL) once it has been over warn (fatal)
    for `persistence` consecutive enabled samples; disabled elements are OK and restart the count.
    warn and fatal may be arrays broadcasting against the statistic, with warn < fatal: so an
    element over fatal is over warn, and a sample with none over warn restarts every count."""

    def __init__(self):
        self._over: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def judge(self, key: str, statistic: np.ndarray, enabled: np.ndarray, warn, fatal,
              persistence) -> Persistent:
        over_warn = statistic > warn
        over_warn &= enabled
        if not over_warn.any():
            self._over.pop(key, None)
            return Persistent(np.zeros(over_warn.shape, dtype=np.uint8), statistic, warn, fatal, None)
        over_fatal = statistic > fatal
        over_fatal &= enabled
        previous = self._over.get(key)
        if previous is None:
            counts = over_warn.astype(np.int64), over_fatal.astype(np.int64)
        else:
            counts = (previous[0] + 1) * over_warn, (previous[1] + 1) * over_fatal
        self._over[key] = counts
        level = np.add(counts[0] >= persistence, counts[1] >= persistence, dtype=np.uint8)
        return Persistent(level, statistic, warn, fatal, counts)


def _require_warn_below_fatal(kind: str, warn: float, fatal: float) -> None:
    if not (math.isfinite(warn) and math.isfinite(fatal) and 0 < warn < fatal):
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
        self._groups = []  # (key, its rows of the stacked residuals or None for all, warn, fatal, persistence)
        judged_names = []
        for key, names in (("strip", STRIP_CHANNELS), ("symmetry", SYMMETRY_CHANNELS)):
            judged = [name for name in names if name in limits]
            if judged:
                warn, fatal, persistence = (np.array([getattr(limits[c], field) for c in judged])[:, None, None]
                                            for field in ("warn", "fatal", "persistence"))
                rows = None if len(judged) == len(names) else np.array([names.index(c) for c in judged])
                self._groups.append((key, rows, warn, fatal, persistence))
                judged_names.append(judged)
        self._index = channel_index(*judged_names)
        self._levels = PersistentLevels()

    def update(self, residuals: Residuals, now: float) -> ChannelOutputs:
        judged = []
        for key, rows, warn, fatal, persistence in self._groups:
            values, enabled = ((residuals.strip_values, residuals.strip_enabled) if key == "strip"
                               else (residuals.symmetry_values, residuals.symmetry_enabled))
            if rows is not None:
                values, enabled = values[rows], enabled[rows]
            judged.append(self._levels.judge(key, np.abs(values), enabled, warn, fatal, persistence))
        return ChannelOutputs(self._index, [output.level for output in judged if not output.quiet], lambda: judged)


@dataclass(frozen=True)
class ResidualNoise:
    """What a residual within spec looks like, for noise normalization: its spread `sigma`
    (1 σ, channel units) per strip channel; z = residual / sigma."""

    sigma: Mapping[str, float]

    def __post_init__(self):
        if set(self.sigma) != set(STRIP_CHANNELS):
            raise ValueError(f"noise sigma must name exactly the channels {STRIP_CHANNELS}, got {sorted(self.sigma)}")
        for channel, sigma in self.sigma.items():
            if not (isinstance(sigma, (int, float)) and math.isfinite(sigma) and sigma > 0):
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
        self._index = channel_index(STRIP_CHANNELS)
        self._sums: np.ndarray | None = None  # (window, 2, arms, squares): per sample, sums of z² and enabled channels
        self._next = 0
        self._levels = PersistentLevels()

    def update(self, residuals: Residuals, now: float) -> ChannelOutputs:
        enabled = residuals.strip_enabled
        z = residuals.strip_values / self._sigma
        z_squared = np.where(enabled, z * z, 0.0)
        if self._sums is None:
            self._sums = np.zeros((self._limits.window, 2) + enabled.shape[1:])
        latest = self._sums[self._next]
        np.add.reduce(z_squared, axis=0, out=latest[0])
        np.add.reduce(enabled, axis=0, out=latest[1], dtype=float)
        self._next = (self._next + 1) % self._limits.window
        squares, dof = self._sums.sum(axis=0)
        statistic = squares / np.maximum(dof, 1.0)  # no enabled channel in the window: no squares either, 0
        limits = self._limits
        strip = self._levels.judge("strip", statistic, enabled.any(axis=0), limits.warn, limits.fatal,
                                   limits.persistence)
        return ChannelOutputs(self._index, [] if strip.quiet else [strip.level],
                              lambda: [_Dominant(strip, np.where(enabled, z_squared, -1.0).argmax(axis=0))])


class _Dominant:
    """Chi2Detector's outputs, stacked over the strip channels: a strip's level on the channel
    contributing most to its χ² in the current sample, OK on the others; its statistic, threshold
    and persistence on every channel."""

    def __init__(self, strip: Persistent, dominant: np.ndarray):
        channels = (len(STRIP_CHANNELS),) + dominant.shape
        self.level = np.where(dominant == np.arange(len(STRIP_CHANNELS))[:, None, None], strip.level, _OK).astype(
            np.uint8)
        self.statistic, self.threshold, self.persistence = (
            np.broadcast_to(array, channels) for array in (strip.statistic, strip.threshold, strip.persistence))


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
        if not (math.isfinite(self.drift) and self.drift > 0):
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
        self._rows = (None if len(self._channels) == len(STRIP_CHANNELS)
                      else np.array([STRIP_CHANNELS.index(channel) for channel in self._channels]))
        self._sigma = noise.scale(self._channels)
        self._index = channel_index(self._channels)
        self._sign = np.array([1.0, -1.0])[:, None, None, None]
        self._sums: np.ndarray | float = 0.0  # (2, channels, arms, squares): S⁺, S⁻
        self._levels = PersistentLevels()

    def update(self, residuals: Residuals, now: float) -> ChannelOutputs:
        if not self._channels:
            return ChannelOutputs({}, [], list)
        values, enabled = residuals.strip_values, residuals.strip_enabled
        if self._rows is not None:
            values, enabled = values[self._rows], enabled[self._rows]
        signed = values / self._sigma * self._sign  # z, -z
        self._sums = np.where(enabled, np.maximum(0.0, self._sums + np.minimum(signed - self._drift, self._step_cap)),
                              0.0)
        output = self._levels.judge("cusum", np.maximum(self._sums[0], self._sums[1]), enabled, self._warn,
                                    self._fatal, 1)
        return ChannelOutputs(self._index, [] if output.quiet else [output.level], lambda: [output])
