"""Residual detectors, all on the Detector protocol: a fixed threshold with a persistence count
(as the cFS Limit Checker does) on raw residuals, and a windowed χ² per strip and a two-sided
CUSUM per channel on noise-normalized residuals (see ResidualNoise). The monitor runs them on
shape residuals: measured minus the nearest admissible configuration.

Each of these is a StatisticDetector: it writes a statistic into rows of an array and has its
limits per row, so that the monitor judges the persistence of every detector's rows in one
pass; `update` judges a detector on its own."""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np

from deploy_ros.model.messages import DivergenceLevel
from deploy_ros.model.structure import ARMS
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


class Rows:
    """Rows start:stop of a Persistent's arrays (rows, columns), each shaped `shape`: one
    detector's part of a judgement of several detectors' rows."""

    def __init__(self, judged: Persistent, start: int, stop: int, shape: tuple):
        self._judged, self._rows, self._shape = judged, slice(start, stop), shape
        self.quiet = judged.quiet

    def _part(self, array: np.ndarray) -> np.ndarray:
        return array[self._rows].reshape(self._shape)

    level = property(lambda self: self._part(self._judged.level))
    statistic = property(lambda self: self._part(self._judged.statistic))
    threshold = property(lambda self: self._part(self._judged.threshold))
    persistence = property(lambda self: self._part(self._judged.persistence))


class PersistentLevels:
    """Levels from a statistic per output key: WARN (FATAL) once it has been over warn (fatal)
    for `persistence` consecutive enabled samples; disabled elements are OK and restart the count.
    warn, fatal and persistence may be arrays broadcasting against the statistic, with warn <
    fatal: so an element over fatal is over warn, and a sample with none over warn restarts every
    count."""

    def __init__(self):
        self._over: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._all_ok: dict[tuple, np.ndarray] = {}  # read-only OK levels by shape, for a quiet sample

    def judge(self, key: str, statistic: np.ndarray, enabled: np.ndarray, warn, fatal,
              persistence) -> Persistent:
        over_warn = statistic > warn
        over_warn &= enabled
        if not np.count_nonzero(over_warn):
            self._over.pop(key, None)
            return Persistent(self._ok(over_warn.shape), statistic, warn, fatal, None)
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

    def _ok(self, shape: tuple) -> np.ndarray:
        ok = self._all_ok.get(shape)
        if ok is None:
            ok = self._all_ok[shape] = np.zeros(shape, dtype=np.uint8)
            ok.flags.writeable = False
        return ok


class StatisticDetector:
    """A detector whose statistic, rows of an array (rows, columns of the residuals), is judged
    with a persistence count by whoever runs it: on its own by `update`, or together with other
    detectors' rows by the monitor. A subclass sets `name` and its limits per row, `warn`,
    `fatal` and `persistence` (rows, 1), and defines `enabled` (which elements are judged),
    `statistic` (written into `out`; returns what `outputs` needs of the sample) and `outputs`
    (its ChannelOutputs from its judged rows)."""

    name: str

    def __init__(self, warn: np.ndarray, fatal: np.ndarray, persistence: np.ndarray):
        self.warn, self.fatal, self.persistence = (np.asarray(limit).reshape(-1, 1) for limit in (warn, fatal, persistence))
        self._levels = PersistentLevels()

    @property
    def rows(self) -> int:
        return len(self.warn)

    def enabled(self, residuals: Residuals) -> np.ndarray:
        raise NotImplementedError

    def statistic(self, residuals: Residuals, out: np.ndarray):
        raise NotImplementedError

    def outputs(self, judged: Persistent | Rows, sample) -> ChannelOutputs:
        raise NotImplementedError

    def update(self, residuals: Residuals, now: float) -> ChannelOutputs:
        out = np.empty((self.rows, residuals.strip_values.shape[-1]))
        sample = self.statistic(residuals, out)
        return self.outputs(self._levels.judge(self.name, out, self.enabled(residuals), self.warn, self.fatal,
                                               self.persistence), sample)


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


class ThresholdDetector(StatisticDetector):
    """Fixed thresholds with a persistence count per channel element: a count of consecutive
    samples over each threshold, reset by a sample within it or by the element being
    disabled; a single outlier therefore never trips. Channels without limits are not judged.
    Rows: the judged strip channels' (channel by arm), then the judged symmetry channels'."""

    name = "threshold"

    def __init__(self, limits: Mapping[str, ThresholdLimits]):
        self._strip = [name for name in STRIP_CHANNELS if name in limits]
        self._symmetry = [name for name in SYMMETRY_CHANNELS if name in limits]
        self._strip_rows, self._symmetry_rows = (
            None if len(judged) == len(names) else np.array([names.index(name) for name in judged], dtype=int)
            for judged, names in ((self._strip, STRIP_CHANNELS), (self._symmetry, SYMMETRY_CHANNELS)))
        self._index = channel_index(self._strip, self._symmetry)
        per_row = [limits[name] for name in self._strip for _ in range(ARMS)] + [limits[name] for name in self._symmetry]
        super().__init__(*(np.array([getattr(limit, field) for limit in per_row], dtype=dtype)
                           for field, dtype in (("warn", float), ("fatal", float), ("persistence", int))))

    def enabled(self, residuals: Residuals) -> np.ndarray:
        strip, symmetry = residuals.strip_enabled, residuals.symmetry_enabled
        return np.concatenate([_select(strip, self._strip_rows).reshape(-1, strip.shape[-1]),
                               _select(symmetry, self._symmetry_rows).reshape(-1, symmetry.shape[-1])])

    def statistic(self, residuals: Residuals, out: np.ndarray) -> None:
        strip, columns = len(self._strip) * ARMS, out.shape[-1]
        np.abs(_select(residuals.strip_values, self._strip_rows),
               out=out[:strip].reshape(len(self._strip), ARMS, columns))
        np.abs(_select(residuals.symmetry_values, self._symmetry_rows),
               out=out[strip:].reshape(len(self._symmetry), 1, columns))

    def outputs(self, judged: Persistent | Rows, sample) -> ChannelOutputs:
        strip, columns = len(self._strip) * ARMS, judged.level.shape[-1]
        return ChannelOutputs(self._index, [] if judged.quiet else [judged.level], lambda: [
            Rows(judged, 0, strip, (len(self._strip), ARMS, columns)),
            Rows(judged, strip, self.rows, (len(self._symmetry), 1, columns))])


def _select(stacked: np.ndarray, rows: np.ndarray | None) -> np.ndarray:
    """The rows of a stack of channels, all of them for None."""
    return stacked if rows is None else stacked[rows]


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


class Chi2Detector(StatisticDetector):
    """Windowed χ² on noise-normalized residuals, one statistic per strip over its channels;
    reported on the channel contributing most in the current sample (the others stay OK).
    Rows: the arms."""

    name = "chi2"

    def __init__(self, limits: Chi2Limits, noise: ResidualNoise):
        super().__init__(np.full(ARMS, limits.warn), np.full(ARMS, limits.fatal), np.full(ARMS, limits.persistence))
        self._window = limits.window
        self._sigma = noise.scale(STRIP_CHANNELS)
        self._index = channel_index(STRIP_CHANNELS)
        self._squares: np.ndarray | None = None  # (window, arms, squares): per sample, the sums of z²
        self._dof: list[np.ndarray] = []  # per sample of the window, its enabled channels per strip
        self._next = 0
        self._enabled = _EnabledCounts(None)
        self._same_flags = 0  # samples in a row judged with the flags of self._enabled

    def enabled(self, residuals: Residuals) -> np.ndarray:
        return residuals.strip_enabled.any(axis=0)

    def statistic(self, residuals: Residuals, out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        enabled = residuals.strip_enabled
        if enabled is not self._enabled.enabled:
            self._enabled, self._same_flags = _EnabledCounts(enabled), 0
        counts = self._enabled
        self._same_flags += 1
        z = residuals.normalized(self._sigma)
        z_squared = z * z if counts.every else np.where(enabled, z * z, 0.0)
        if self._squares is None:
            self._squares = np.zeros((self._window,) + enabled.shape[1:])
            self._dof = [np.zeros(enabled.shape[1:])] * self._window
        np.add.reduce(z_squared, axis=0, out=self._squares[self._next])
        self._dof[self._next] = counts.dof
        self._next = (self._next + 1) % self._window
        # whole numbers, so in any order the same sum; no enabled channel in the window: no squares either, 0
        divisor = (counts.window_divisor(self._window) if self._same_flags >= self._window
                   else np.maximum(sum(self._dof), 1.0))
        np.divide(self._squares.sum(axis=0), divisor, out=out)
        return z_squared, enabled

    def outputs(self, judged: Persistent | Rows, sample: tuple[np.ndarray, np.ndarray]) -> ChannelOutputs:
        z_squared, enabled = sample
        return ChannelOutputs(self._index, [] if judged.quiet else [judged.level],
                              lambda: [_Dominant(judged, np.where(enabled, z_squared, -1.0).argmax(axis=0))])


class _EnabledCounts:
    """What χ² and CUSUM derive from the enabled flags of the strip channels (channels, arms,
    columns), kept while the same flags come (they change only with the expected phases): whether
    `every` element is enabled, and how many channels each strip has enabled."""

    def __init__(self, enabled: np.ndarray | None):
        self.enabled = enabled
        if enabled is not None:
            self.every = np.count_nonzero(enabled) == enabled.size
            self.dof = enabled.sum(axis=0, dtype=float)
            self._window: dict[int, np.ndarray] = {}

    def window_divisor(self, window: int) -> np.ndarray:
        """The enabled channels per strip over `window` samples of these flags, at least 1."""
        if window not in self._window:
            self._window[window] = np.maximum(self.dof * window, 1.0)
        return self._window[window]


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
        if not (is_finite_number(self.drift) and self.drift > 0):
            raise ValueError(f"cusum drift = {self.drift!r} must be finite and > 0")
        _require_warn_below_fatal("cusum", self.warn, self.fatal)


class CusumDetector(StatisticDetector):
    """Two-sided CUSUM per strip channel element on noise-normalized residuals; sums restart
    at zero while the element is disabled. A slow drift that never crosses a fixed threshold
    still accumulates here. Strip channels without limits are not judged. Rows: the judged
    channels' (channel by arm)."""

    name = "cusum"

    def __init__(self, limits: Mapping[str, CusumLimits], noise: ResidualNoise):
        unknown = set(limits) - set(STRIP_CHANNELS)
        if unknown:
            raise ValueError(f"cusum limits for {sorted(unknown)}: CUSUM judges only the strip channels {STRIP_CHANNELS}")
        self._channels = [channel for channel in STRIP_CHANNELS if channel in limits]
        self._drift, warn, fatal = (np.array([getattr(limits[channel], name) for channel in self._channels])[:, None, None]
                                    for name in ("drift", "warn", "fatal"))
        super().__init__(warn.repeat(ARMS), fatal.repeat(ARMS), np.ones(len(self._channels) * ARMS, dtype=int))
        self._step_cap = warn / 2
        self._rows = (None if len(self._channels) == len(STRIP_CHANNELS)
                      else np.array([STRIP_CHANNELS.index(channel) for channel in self._channels]))
        self._sigma = noise.scale(STRIP_CHANNELS)
        self._index = channel_index(self._channels)
        self._sign = np.array([1.0, -1.0])[:, None, None, None]
        self._sums: np.ndarray | float = 0.0  # (2, channels, arms, squares): S⁺, S⁻
        self._enabled = _EnabledCounts(None)

    def enabled(self, residuals: Residuals) -> np.ndarray:
        enabled = _select(residuals.strip_enabled, self._rows)
        return enabled.reshape(-1, enabled.shape[-1])

    def statistic(self, residuals: Residuals, out: np.ndarray) -> None:
        if not self._channels:
            return
        z, enabled = residuals.normalized(self._sigma), residuals.strip_enabled
        if enabled is not self._enabled.enabled:
            self._enabled = _EnabledCounts(enabled)
        z, enabled = _select(z, self._rows), _select(enabled, self._rows)
        sums = np.maximum(0.0, self._sums + np.minimum(z * self._sign - self._drift, self._step_cap))
        if not self._enabled.every:
            sums *= enabled  # restarts where disabled
        self._sums = sums
        np.maximum(sums[0], sums[1], out=out.reshape(sums.shape[1:]))

    def outputs(self, judged: Persistent | Rows, sample) -> ChannelOutputs:
        return ChannelOutputs(self._index, [] if judged.quiet else [judged.level],
                              lambda: [Rows(judged, 0, self.rows, (len(self._channels), ARMS, judged.level.shape[-1]))])
