"""The timing envelope of each release, and what the releases seen so far teach about the next.

The model knows least when along its path a release gets: over the inputs' ranges the latch
moves by x0.4..x1.25 of the one-DOF prediction (docs/fidelity.md), and the nominal 2 s snap is
far from it. So the
predictor streams, with the expected configuration, an envelope around its prediction: an arm
must have started (STARTED_PROGRESS) within `slowest` times the predicted time to start, and
latched (LATCHED_PROGRESS) within `slowest` times the predicted latch, each widened by the per-arm
spread and an allowance; a latch before `fastest` times the prediction is early. Once a release
has been seen (ReleaseLearner), its time scale (observed over predicted latch) rescales the next
prediction and narrows its envelope to [scale / learned_ratio, scale * learned_ratio], never wider
than the declared one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.structure import ARMS, LATCHED_PROGRESS, STARTED_PROGRESS, ReleaseEnvelope
from ..model.validation import is_finite_number, require_finite_fields
from .path import StepPath
from .timeline import per_square


@dataclass(frozen=True)
class EnvelopeSettings:
    """How wide the envelope is around the prediction (factors of its times, s). latch_factors,
    when given, replaces fastest and slowest per release with (fastest, slowest) of its own, e.g.
    the latch-time spread of the sensitivity study (deploy_ros.benchmark.sensitivity)."""

    fastest: float = 0.5
    slowest: float = 2.0
    arm_spread: float = 0.05
    allowance_s: float = 0.1
    learned_ratio: float = 2.0
    latch_factors: tuple[tuple[float, float], ...] = ()

    def __post_init__(self):
        require_finite_fields(self, ("fastest", "slowest", "allowance_s", "learned_ratio"))
        if not self.fastest <= 1 <= self.slowest:
            raise ValueError(f"envelope factors need fastest <= 1 <= slowest, got {self.fastest}, {self.slowest}")
        if not 0 <= self.arm_spread < 0.5:
            raise ValueError(f"envelope arm_spread = {self.arm_spread!r} must be within [0, 0.5)")
        if self.learned_ratio < 1:
            raise ValueError(f"envelope learned_ratio = {self.learned_ratio!r} must be >= 1")
        for release, (fastest, slowest) in enumerate(self.latch_factors, start=1):
            if not (is_finite_number(fastest) and is_finite_number(slowest) and 0 < fastest <= slowest):
                raise ValueError(f"envelope latch_factors of release {release} = {(fastest, slowest)!r} "
                                 "need 0 < fastest <= slowest, both finite")

    def factors(self, release_index: int) -> tuple[float, float]:
        """(fastest, slowest) of release `release_index` before anything is learned."""
        if release_index < len(self.latch_factors):
            return self.latch_factors[release_index]
        return self.fastest, self.slowest


def crossing_time_s(timing, release_index: int, level: float, resolution_s: float = 1e-3,
                    max_points: int = 100_000) -> float:
    """When release `release_index` of a timing profile first reaches progress `level` (every
    released square, for a per-square profile), to resolution_s: on a grid of at most
    `max_points` over its duration, then to resolution_s within the grid step it crosses in (a
    release of 10^6 s is not 10^9 points)."""
    horizon = timing.duration_s(release_index)

    def reached(times):
        progress = np.asarray(timing.progress(release_index, times))
        return np.flatnonzero((progress.min(axis=-1) if per_square(timing) else progress) >= level)

    step = max(resolution_s, horizon / max_points)
    grid = np.arange(0.0, horizon + step, step)
    coarse = reached(grid)
    if not coarse.size:
        return float(horizon)
    first = coarse[0]
    if first == 0 or step == resolution_s:
        return float(grid[first])
    fine = np.arange(grid[first - 1], grid[first] + resolution_s, resolution_s)
    return float(fine[reached(fine)[0]])


@dataclass(frozen=True)
class Learned:
    """What the releases seen so far showed: their time scale (observed over the model's latch,
    geometric mean), the per-arm spread of the latest, and how many releases."""

    time_scale: float = 1.0
    arm_spread: float = 0.0
    releases: int = 0


class EnvelopeModel:
    """The envelope of each release of a timing profile, learning from the releases seen."""

    def __init__(self, timing, releases: int, settings: EnvelopeSettings = EnvelopeSettings()):
        self.settings = settings
        self._start_s = [crossing_time_s(timing, j, STARTED_PROGRESS) for j in range(releases)]
        self._latch_s = [crossing_time_s(timing, j, LATCHED_PROGRESS) for j in range(releases)]
        self.learned = Learned()
        self._seen: dict[int, np.ndarray] = {}

    def declared(self, release_index: int) -> ReleaseEnvelope:
        """Release `release_index`'s envelope before anything is learned (no release stamps)."""
        return self.envelope(release_index, np.full(ARMS, np.nan), Learned())

    def envelope(self, release_index: int | None, release_stamps_s, learned: Learned | None = None) -> ReleaseEnvelope:
        """The envelope of release `release_index` with each arm's release stamp (NaN: not yet),
        after what was learned (default: this model's); None: no release in this step (no
        limits, what was learned)."""
        s, learned = self.settings, learned or self.learned
        if release_index is None:
            return ReleaseEnvelope(np.full(ARMS, np.nan), time_scale=learned.time_scale,
                                   arm_spread=learned.arm_spread, releases_learned=learned.releases)
        declared_fastest, declared_slowest = s.factors(release_index)
        if learned.releases:
            fastest = learned.time_scale / s.learned_ratio
            slowest = min(declared_slowest, learned.time_scale * s.learned_ratio)
        else:
            fastest, slowest = declared_fastest, declared_slowest
        start, latch = self._start_s[release_index], self._latch_s[release_index]
        late = slowest * (1 + s.arm_spread)
        return ReleaseEnvelope(
            release_stamps_s=np.asarray(release_stamps_s, dtype=float).copy(),
            latest_start_s=late * start + s.allowance_s, earliest_latch_s=fastest * (1 - s.arm_spread) * latch,
            predicted_latch_s=learned.time_scale * latch, latest_latch_s=late * latch + s.allowance_s,
            time_scale=learned.time_scale, arm_spread=learned.arm_spread, releases_learned=learned.releases)

    def learned_from(self, seen: dict[int, np.ndarray]) -> Learned:
        """What releases seen through to the latch teach: {release index: each arm's latch, s
        after its own release}; the spread is the latest release's. ValueError for a release later
        than its declared envelope (the monitor alarms on it; learning it would turn the envelope
        inside out: earliest latch after the latest)."""
        scales, spread = [], 0.0
        for release_index, latch_elapsed_s in seen.items():
            latch = np.asarray(latch_elapsed_s, dtype=float)
            if latch.shape != (ARMS,) or not (np.isfinite(latch).all() and (latch > 0).all()):
                raise ValueError(f"latch times {latch.tolist()} must be {ARMS} finite times > 0")
            median = float(np.median(latch))
            scale = median / self._latch_s[release_index]
            latest_s = self.declared(release_index).latest_latch_s
            if median > latest_s:
                raise ValueError(f"release {release_index + 1} latched {median:.3f} s after its release, later than "
                                 f"its envelope's latest {latest_s:.3f} s: not learned (the monitor judged it late)")
            scales.append(scale)
            spread = float((latch.max() - latch.min()) / (2 * median))
        if not scales:
            return Learned()
        return Learned(float(np.exp(np.mean(np.log(scales)))), spread, len(scales))

    def learn(self, release_index: int, latch_elapsed_s) -> Learned:
        """Take a release seen through to the latch: each arm's latch, s after its own release."""
        self.learned = self.learned_from({**self._seen, release_index: latch_elapsed_s})
        self._seen[release_index] = np.asarray(latch_elapsed_s, dtype=float)
        return self.learned


class ReleaseObserver:
    """Each arm's latch in the current release, read off measured configurations: the first
    sample whose projection on the release's path reaches LATCHED_PROGRESS."""

    def __init__(self, scale: np.ndarray):
        self._scale = np.asarray(scale, dtype=float)
        self._latched_s = np.full(ARMS, np.nan)

    def reset(self) -> None:
        self._latched_s = np.full(ARMS, np.nan)

    @property
    def done(self) -> bool:
        """Whether every arm of the current release has been seen latched."""
        return bool(np.isfinite(self._latched_s).all())

    def observe(self, path: StepPath, stamp_s: float, values: np.ndarray) -> np.ndarray | None:
        """Take one measured sample (channels, arms, squares) of a release step: every arm's latch
        stamp once all have latched (then once only), else None."""
        if self.done:
            return None
        tau, _, _ = path.project(values, self._scale)
        self._latched_s = np.where(np.isnan(self._latched_s) & (tau >= LATCHED_PROGRESS), stamp_s, self._latched_s)
        return self._latched_s.copy() if np.isfinite(self._latched_s).all() else None


@dataclass(frozen=True)
class ScaledTiming:
    """A timing profile stretched by a learned time scale (> 1: slower than the model)."""

    base: object
    scale: float

    @property
    def per_square(self) -> bool:
        return per_square(self.base)

    def progress(self, release_index: int, elapsed_s) -> np.ndarray:
        return self.base.progress(release_index, np.asarray(elapsed_s, dtype=float) / self.scale)

    def duration_s(self, release_index: int) -> float:
        return self.base.duration_s(release_index) * self.scale
