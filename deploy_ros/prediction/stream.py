"""The timeline's expected configuration at stream rate: microseconds per sample instead of ~0.25 ms.

During a release every arm's configuration is a function of its released squares' progress: one
number tau per arm for a shared timing, one per released square for a per-square one (the
reference level). A square's channels depend on its own progress only, and its motion moves the
squares inside it by adding to their heights, so the configuration is the release's start plus
each released square's own change. ReleaseTable evaluates the exact model once on a grid of each
released square's progress (the others held at the start) and answers each sample from cubic
splines through them (scipy); held configurations (before, between and after releases) are
evaluated exactly once and reused. The splines' error against the exact model is pinned by
test_prediction_stream.py (1e-9 m at the default 257 entries), far below the 1 mm the live
monitor scene needs (config/scenes.yaml).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..model.structure import CHANNELS, StructureSample
from ..kinematics.module import module_from_progress
from .timeline import DeploymentTimeline, StepProgress, channel_values

DEFAULT_ENTRIES = 257
"""Grid points in progress per released square's table (a few ms to build for the 3-square module)."""


@dataclass(frozen=True)
class ReleaseTable:
    """Channels and key points of one arm against the progress of each square one release moves.

    Rows: the CHANNELS (c-major, N each) then the key points (N x 8 x 3). `start` is the row with
    every released square held; `splines[c](p)` the row with released square c (ascending) at p
    and the others held. A square's phase is its `phase_held` at 0, `phase_moving` inside and
    `phase_latched` at 1 of its own progress.
    """

    start: np.ndarray
    splines: tuple[CubicSpline, ...]
    columns: tuple[int, ...]  # 0-based square of each spline
    phase_held: np.ndarray
    phase_moving: np.ndarray
    phase_latched: np.ndarray

    @classmethod
    def build(cls, timeline: DeploymentTimeline, release_index: int, entries: int = DEFAULT_ENTRIES) -> "ReleaseTable":
        if entries < 4:
            raise ValueError(f"a release table needs at least 4 entries, got {entries}")
        grid = np.linspace(0.0, 1.0, entries)
        moving = sorted(timeline.scheme[release_index].squares)
        splines, phases = [], []
        for column in range(len(moving)):
            own = np.zeros((entries, len(moving)))
            own[:, column] = grid
            state = module_from_progress(timeline.module, *timeline.release_path(release_index, release_index, own, True))
            rows = np.concatenate([channel_values(state).transpose(1, 0, 2).reshape(entries, -1),
                                   state.points.reshape(entries, -1)], axis=1)
            splines.append(CubicSpline(grid, rows, axis=0))
            phases.append(state.phases.astype(np.uint8))
        start = splines[0](0.0)
        held, moving_phase, latched = (np.array(phases[0][index]) for index in (0, entries // 2, -1))
        for column, square in enumerate(moving):
            held[square - 1], moving_phase[square - 1], latched[square - 1] = (
                phases[column][index][square - 1] for index in (0, entries // 2, -1))
        return cls(start, tuple(splines), tuple(sq - 1 for sq in moving), held, moving_phase, latched)

    def sample(self, stamp_s: float, step_index: int, tau: np.ndarray) -> StructureSample:
        """The structure sample with each arm's released squares at their progress: tau (arms,)
        shared by the squares, or (arms, squares) each its own."""
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
        own = tau if tau.ndim == 2 else np.repeat(tau[:, None], len(self.splines), axis=1)
        rows = self.start + sum(spline(own[:, column]) - self.start for column, spline in enumerate(self.splines))
        arms, n = own.shape[0], self.phase_held.shape[0]
        channels = len(CHANNELS) * n
        values = rows[:, :channels].reshape(arms, len(CHANNELS), n).transpose(1, 0, 2)
        points = rows[:, channels:].reshape(arms, n, 8, 3)
        progress = np.zeros((arms, n))
        progress[:, list(self.columns)] = own
        held = np.ones((arms, n), dtype=bool)
        held[:, list(self.columns)] = own <= 0.0
        phases = np.where(held, self.phase_held, np.where(progress >= 1.0, self.phase_latched, self.phase_moving))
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
