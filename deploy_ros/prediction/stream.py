"""The timeline's expected configuration at stream rate: microseconds per sample instead of ~0.25 ms.

During a release every arm's configuration is a function of one number, the progress tau of the
released folds on that arm. ReleaseTable evaluates the exact model once on a grid of tau and
answers each sample from a cubic spline through it (scipy); held configurations (before, between
and after releases) are evaluated exactly once and reused. The spline's error against the exact
model is pinned by test_prediction_stream.py (1e-9 m at the default 257 entries), far below the
1 mm the live monitor scene needs (config/scenes.yaml).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..model.structure import CHANNELS, StructureSample
from ..kinematics.module import module_from_progress
from .timeline import DeploymentTimeline, StepProgress, channel_values

DEFAULT_ENTRIES = 257
"""Grid points in tau per release table (2 ms to build for the 3-square module)."""


@dataclass(frozen=True)
class ReleaseTable:
    """Channels and key points of one arm against the progress tau of one release.

    `spline(tau)` rows: the CHANNELS (c-major, N each) then the key points (N x 8 x 3); the phase
    of each square is `phase_held` at tau = 0, `phase_moving` inside, `phase_latched` at tau = 1.
    """

    spline: CubicSpline
    phase_held: np.ndarray
    phase_moving: np.ndarray
    phase_latched: np.ndarray

    @classmethod
    def build(cls, timeline: DeploymentTimeline, release_index: int, entries: int = DEFAULT_ENTRIES) -> "ReleaseTable":
        if entries < 4:
            raise ValueError(f"a release table needs at least 4 entries, got {entries}")
        grid = np.linspace(0.0, 1.0, entries)
        state = module_from_progress(timeline.module, *timeline.release_path(release_index, release_index, grid))
        rows = np.concatenate([channel_values(state).transpose(1, 0, 2).reshape(entries, -1),
                               state.points.reshape(entries, -1)], axis=1)
        phases = state.phases.astype(np.uint8)
        return cls(CubicSpline(grid, rows, axis=0), phases[0], phases[entries // 2], phases[-1])

    def sample(self, stamp_s: float, step_index: int, tau: np.ndarray) -> StructureSample:
        """The structure sample with each arm's folds at its progress tau (arms,)."""
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
        rows = self.spline(tau)
        arms, n = tau.shape[0], self.phase_held.shape[0]
        channels = len(CHANNELS) * n
        values = rows[:, :channels].reshape(arms, len(CHANNELS), n).transpose(1, 0, 2)
        points = rows[:, channels:].reshape(arms, n, 8, 3)
        phases = np.where((tau <= 0.0)[:, None], self.phase_held,
                          np.where((tau >= 1.0)[:, None], self.phase_latched, self.phase_moving))
        return StructureSample(float(stamp_s), int(step_index), np.ascontiguousarray(values), phases, points)


class PredictionStream:
    """Samples of a timeline for a stream: a release from its table, a held configuration exact and cached."""

    def __init__(self, timeline: DeploymentTimeline, entries: int = DEFAULT_ENTRIES):
        self.timeline = timeline
        self._tables = [ReleaseTable.build(timeline, release, entries) for release in range(len(timeline.scheme))]
        self._held: dict[tuple[int, bytes], StructureSample] = {}

    def sample(self, stamp_s: float, step_index: int, progress: StepProgress) -> StructureSample:
        """The expected sample at `stamp_s` for the timeline's `progress` of step `step_index`."""
        if progress.release_index is not None:
            return self._tables[progress.release_index].sample(stamp_s, step_index, progress.tau)
        key = (step_index, progress.full.tobytes() + progress.partial.tobytes())
        held = self._held.get(key)
        if held is None:
            held = self._held[key] = self.timeline.sample(stamp_s, step_index, progress.partial, progress.full)
        return StructureSample(float(stamp_s), held.step_index, held.values, held.phases, held.points)
