"""Tests of the fold progress read off the measurement (deploy_ros.prediction.path): the timing
the model knows least, judged without trusting it.

- symmetry: an arm later than the median of its set's other arms in reaching a progress level,
  by more than `lag_s` plus `lag_fraction` of the time since the release (the arms of a set are
  alike, but not identical: each arm's duration differs by a few per cent), until it latches.
  The lag judged is the least the samples prove: an arm crossed a level after the sample before
  the one that showed it, the others at the latest when a sample showed them; so a gap in the
  measurements (a loaded sensor process) is not taken for a lag as long as the gap;
- stall: an arm that has started and not latched whose progress gains less than
  `stall_progress` for `stall_s` (a snag, a jammed coil, an incomplete square);
- late_start / late_latch: an arm not started (not latched) when the predictor's envelope says
  it must be, counted from its own release.
A latch before the envelope's earliest is reported, not judged. Every test is WARN over its limit
for `persistence` samples and FATAL over twice it (the envelope: `overdue_fatal_s` past it).
Arrays are (batch, arms): the monitor judges one run, its evaluation many at once.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from deploy_ros.model.structure import ARMS, LATCHED_PROGRESS, STARTED_PROGRESS
from deploy_ros.model.validation import require_finite_fields
from deploy_ros.monitoring.detectors import ChannelOutputs, DetectorOutput, PersistentLevels, channel_index

PROGRESS_LEVELS = np.array([STARTED_PROGRESS, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95,
                            LATCHED_PROGRESS])
"""Progress levels whose crossing times the symmetry test compares across arms."""

PROGRESS_TESTS = ("symmetry", "stall", "late_start", "late_latch")
"""The progress tests, by the name a report gives them (DivergenceChannel.detector)."""

_TEST_INDEX = channel_index(PROGRESS_TESTS[:1], PROGRESS_TESTS[1:2], PROGRESS_TESTS[2:])
"""The tests' outputs are stacked as they are judged: symmetry, stall, and the two envelope tests."""

_NEXT_LEVEL = np.append(PROGRESS_LEVELS, np.inf)
"""The level an arm crosses next, by how many it has crossed."""

_OTHERS = np.array([[b for b in range(ARMS) if b != a] for a in range(ARMS)])


@dataclass(frozen=True)
class ProgressLimits:
    """Limits of the progress tests (s, or progress 0..1); see the module docstring."""

    lag_s: float = 0.12
    lag_fraction: float = 0.12
    stall_s: float = 0.25
    stall_progress: float = 0.01
    overdue_fatal_s: float = 0.5
    persistence: int = 3

    def __post_init__(self):
        require_finite_fields(self, ("lag_s", "lag_fraction", "stall_s", "stall_progress", "overdue_fatal_s"))
        if self.stall_progress >= LATCHED_PROGRESS - STARTED_PROGRESS:
            raise ValueError(f"stall_progress = {self.stall_progress} must be below the started-to-latched span")
        if isinstance(self.persistence, bool) or not isinstance(self.persistence, int) or self.persistence < 1:
            raise ValueError(f"progress persistence = {self.persistence!r} must be an integer >= 1")


@dataclass(frozen=True)
class ProgressOutput:
    """One sample's judgement: per test (PROGRESS_TESTS) an output of (batch, arms) arrays whose
    statistic is in seconds (lag, time stalled, time overdue); per arm, whether it latched
    before the envelope's earliest, and when it latched after its release (NaN: not yet)."""

    tests: Mapping[str, DetectorOutput]
    early: np.ndarray
    latch_elapsed_s: np.ndarray


class ProgressJudge:
    """The progress tests over one release step; `reset` when a new step begins.

    What depends only on the crossing times and the release stamps (each arm's reference for
    the symmetry test, which tests are enabled, the latch time) is kept, and made again only
    when an arm crosses its next progress level or a release stamp changes; a sample judges
    what depends on its stamp."""

    def __init__(self, limits: ProgressLimits = ProgressLimits()):
        self.limits = limits
        self.reset()

    def reset(self) -> None:
        self._crossed = None  # (batch, arms, levels): stamp of the first sample at or past each level
        self._crossed_after = None  # (batch, arms, levels): stamp of the sample before it (-inf: none)
        self._previous_t = -np.inf  # stamp of the previous sample, (batch, 1) or a scalar
        self._stall_target = self._stall_since = None  # (batch, arms): progress to gain, since when
        self._levels = PersistentLevels()

    def update(self, stamp_s, tau: np.ndarray, release_s: np.ndarray, latest_start_s, earliest_latch_s,
               latest_latch_s) -> ProgressOutput:
        """Judge progress tau (batch, arms) at stamp(s) (batch,) or a scalar; release_s (batch, arms)
        each arm's release (NaN: not released), the envelope's limits (batch,) or scalars."""
        limits = self.limits
        t = _per_run(stamp_s)
        if self._crossed is None:
            self._crossed = np.full(tau.shape + PROGRESS_LEVELS.shape, np.nan)
            self._crossed_after = np.full(self._crossed.shape, -np.inf)
            self._stall_target, self._stall_since = tau + limits.stall_progress, np.zeros(tau.shape) + t
            self._cross(tau, t, release_s)
        elif np.count_nonzero(tau >= self._next_level) or release_s.tobytes() != self._release_key:
            self._cross(tau, t, release_s)

        # symmetry: own crossing at the earliest (or now, not yet) against the median of the other
        # three arms' at the latest
        others_reached, allowed = self._others_reached, self._allowed
        lag = np.where(others_reached, np.minimum(self._earliest, _per_level(t)) - self._median, 0.0)
        worst = self._flat + np.where(others_reached, lag / allowed, -np.inf).argmax(axis=2)
        symmetry_lag, symmetry_allowed = lag.reshape(-1)[worst], allowed.reshape(-1)[worst]
        symmetry_on = others_reached.reshape(-1)[worst] & self._unlatched

        # stall: started, not latched, and no gain of stall_progress for stall_s
        gained = tau > self._stall_target
        if np.count_nonzero(gained):
            self._stall_target = np.where(gained, tau + limits.stall_progress, self._stall_target)
            self._stall_since = np.where(gained, t, self._stall_since)
        moving = (tau >= STARTED_PROGRESS) & (tau < LATCHED_PROGRESS)
        stalled = np.where(moving, t - self._stall_since, 0.0)

        # envelope, counted from each arm's own release: not started, not latched
        elapsed, overdue = t - release_s, np.empty(self._overdue_on.shape)
        np.subtract(elapsed, _per_run(latest_start_s), out=overdue[0])
        np.subtract(elapsed, _per_run(latest_latch_s), out=overdue[1])
        overdue = np.where(self._overdue_on, overdue, -np.inf)

        persistence, judge = limits.persistence, self._levels.judge
        symmetry = judge("symmetry", symmetry_lag[None], symmetry_on[None], symmetry_allowed, 2 * symmetry_allowed,
                         persistence)
        stall = judge("stall", stalled[None], moving[None], limits.stall_s, 2 * limits.stall_s, persistence)
        late = judge("late", overdue, self._overdue_on, 0.0, limits.overdue_fatal_s, persistence)
        tests = ChannelOutputs(_TEST_INDEX, [output.level for output in (symmetry, stall, late) if not output.quiet],
                               lambda: [symmetry, stall, late])
        early = self._latch_elapsed < _per_run(earliest_latch_s)
        self._previous_t = t
        return ProgressOutput(tests, early, self._latch_elapsed)

    def _cross(self, tau: np.ndarray, t: np.ndarray, release_s: np.ndarray) -> None:
        """Record the levels tau crossed at t (and after the previous sample), and make again what depends only on the crossing
        times and the release stamps."""
        newly = np.isnan(self._crossed) & (tau[..., None] >= PROGRESS_LEVELS)
        crossed = self._crossed = np.where(newly, _per_level(t), self._crossed)
        self._crossed_after = np.where(newly, _per_level(self._previous_t), self._crossed_after)
        not_crossed = np.isnan(crossed)
        reached = np.where(not_crossed, np.inf, crossed)
        a, b, c = reached[:, _OTHERS[:, 0], :], reached[:, _OTHERS[:, 1], :], reached[:, _OTHERS[:, 2], :]
        median = np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
        reference = np.minimum(np.where(np.isnan(release_s), np.inf, release_s).min(axis=1),
                               reached[:, :, 0].min(axis=1))[:, None, None]
        others_reached = np.isfinite(median)
        median_or_0 = np.where(others_reached, median, 0.0)
        since_release = np.where(others_reached & np.isfinite(reference),
                                 median_or_0 - np.where(np.isfinite(reference), reference, 0.0), 0.0)
        self._earliest = np.where(not_crossed, np.inf, self._crossed_after)
        self._median, self._others_reached = median_or_0, others_reached
        self._allowed = self.limits.lag_s + self.limits.lag_fraction * np.maximum(since_release, 0.0)
        self._flat = np.arange(0, crossed.size, crossed.shape[-1]).reshape(crossed.shape[:-1])
        self._unlatched = not_crossed[..., -1]
        released = np.isfinite(release_s)
        self._overdue_on = np.stack([not_crossed[..., 0] & released, not_crossed[..., -1] & released])
        self._latch_elapsed = crossed[..., -1] - release_s
        self._next_level = _NEXT_LEVEL[(~not_crossed).sum(axis=-1)]  # levels are crossed in order
        self._release_key = release_s.tobytes()


def _per_run(limit):
    """An envelope limit, (batch,) or a scalar, to compare with (batch, arms) arrays."""
    return np.reshape(limit, (-1, 1)) if isinstance(limit, np.ndarray) else limit


def _per_level(stamp):
    """A stamp from _per_run, to compare with (batch, arms, levels) arrays."""
    return stamp[..., None] if isinstance(stamp, np.ndarray) else stamp
