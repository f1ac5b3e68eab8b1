"""Tests of the fold progress read off the measurement (deploy_ros.prediction.path): the timing
the model knows least, judged without trusting it.

- symmetry: an arm later than the median of its set's other arms in reaching a progress level,
  by more than `lag_s` plus `lag_fraction` of the time since the release (the arms of a set are
  alike, but not identical: each arm's duration differs by a few per cent), until it latches;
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

_TEST_INDEX = channel_index(PROGRESS_TESTS)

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
    """The progress tests over one release step; `reset` when a new step begins."""

    def __init__(self, limits: ProgressLimits = ProgressLimits()):
        self.limits = limits
        self.reset()

    def reset(self) -> None:
        self._crossed = None  # (batch, arms, levels): stamp of the first sample at or past each level
        self._stall_progress = self._stall_since = None  # (batch, arms): progress last gained, and when
        self._levels = PersistentLevels()

    def update(self, stamp_s, tau: np.ndarray, release_s: np.ndarray, latest_start_s, earliest_latch_s,
               latest_latch_s) -> ProgressOutput:
        """Judge progress tau (batch, arms) at stamp(s) (batch,); release_s (batch, arms) each arm's
        release (NaN: not released), the envelope's limits (batch,) or scalars."""
        limits = self.limits
        t = np.broadcast_to(np.asarray(stamp_s, dtype=float), tau.shape[:1])[:, None]
        if self._crossed is None:
            self._crossed = np.full(tau.shape + PROGRESS_LEVELS.shape, np.nan)
            self._stall_progress, self._stall_since = tau.copy(), np.broadcast_to(t, tau.shape).copy()
        crossed = self._crossed
        newly = np.isnan(crossed) & (tau[..., None] >= PROGRESS_LEVELS)
        crossed[newly] = np.broadcast_to(t[..., None], crossed.shape)[newly]

        # symmetry: own crossing (or now, not yet) against the median of the other three arms
        not_crossed = np.isnan(crossed)
        reached = np.where(not_crossed, np.inf, crossed)
        a, b, c = reached[:, _OTHERS[:, 0], :], reached[:, _OTHERS[:, 1], :], reached[:, _OTHERS[:, 2], :]
        median = np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
        reference = np.minimum(np.where(np.isnan(release_s), np.inf, release_s).min(axis=1),
                               reached[:, :, 0].min(axis=1))[:, None, None]
        others_reached = np.isfinite(median)
        median_or_0 = np.where(others_reached, median, 0.0)
        lag = np.where(others_reached, np.minimum(reached, t[..., None]) - median_or_0, 0.0)
        since_release = np.where(others_reached & np.isfinite(reference),
                                 median_or_0 - np.where(np.isfinite(reference), reference, 0.0), 0.0)
        allowed = limits.lag_s + limits.lag_fraction * np.maximum(since_release, 0.0)
        worst = np.where(others_reached, lag / allowed, -np.inf).argmax(axis=2)
        rows, arms = np.indices(worst.shape, sparse=True)
        symmetry_lag, symmetry_allowed = lag[rows, arms, worst], allowed[rows, arms, worst]
        symmetry_on = others_reached[rows, arms, worst] & not_crossed[..., -1]

        # stall: started, not latched, and no gain of stall_progress for stall_s
        gained = tau > self._stall_progress + limits.stall_progress
        self._stall_progress = np.where(gained, tau, self._stall_progress)
        self._stall_since = np.where(gained, t, self._stall_since)
        moving = (tau >= STARTED_PROGRESS) & (tau < LATCHED_PROGRESS)
        stalled = np.where(moving, t - self._stall_since, 0.0)

        # envelope: counted from each arm's own release
        elapsed = t - release_s
        released = np.isfinite(elapsed)
        start_overdue = np.where(not_crossed[..., 0] & released,
                                 elapsed - np.reshape(latest_start_s, (-1, 1)), -np.inf)
        latch_overdue = np.where(not_crossed[..., -1] & released,
                                 elapsed - np.reshape(latest_latch_s, (-1, 1)), -np.inf)
        latch_elapsed = crossed[..., -1] - release_s

        # one judgement of the four tests, stacked in PROGRESS_TESTS order
        statistic, enabled, warn, fatal = self._stacks(tau.shape)
        statistic[0], statistic[1], statistic[2], statistic[3] = symmetry_lag, stalled, start_overdue, latch_overdue
        enabled[0], enabled[1], enabled[2], enabled[3] = symmetry_on, moving, released, released
        warn[0], fatal[0] = symmetry_allowed, 2 * symmetry_allowed
        output = self._levels.judge("progress", statistic, enabled, warn, fatal, limits.persistence)
        tests = ChannelOutputs(_TEST_INDEX, [] if output.quiet else [output.level], lambda: [output])
        early = latch_elapsed < np.reshape(earliest_latch_s, (-1, 1))
        return ProgressOutput(tests, early, latch_elapsed)

    def _stacks(self, shape) -> tuple[np.ndarray, ...]:
        """Arrays (tests, batch, arms) for the four tests' statistic, enabled flags, warn and fatal
        limits: new ones, since the judgement keeps them; the stall and envelope limits filled in."""
        limits = self.limits
        statistic, enabled = np.empty((4,) + shape), np.empty((4,) + shape, dtype=bool)
        warn, fatal = np.empty((4,) + shape), np.empty((4,) + shape)
        warn[1], fatal[1] = limits.stall_s, 2 * limits.stall_s
        warn[2:], fatal[2:] = 0.0, limits.overdue_fatal_s
        return statistic, enabled, warn, fatal
