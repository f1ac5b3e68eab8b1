"""One judgement of measured configurations against the admissible paths, for a batch of runs.

Shape: the residual of each arm from its nearest admissible configuration (StepPath.project),
judged by the residual detectors (threshold, chi2, cusum). Progress: the fold progress that
projection reads off the measurement, judged by the ProgressJudge against the other arms and
the predictor's envelope. The monitor judges a batch of one; its evaluation many runs at once.
Shape arrays are laid out as the detectors take them: (rows, runs x squares).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from deploy_ros.model.structure import LATCHED_PROGRESS
from deploy_ros.monitoring.channels import STRIP_CHANNELS, PhaseTables, Residuals, compute_residuals
from deploy_ros.monitoring.detectors import (
    Detector, DetectorOutput, PersistentLevels, Rows, StatisticDetector, worst_level)
from deploy_ros.monitoring.progress import ProgressJudge, ProgressLimits, ProgressOutput
from deploy_ros.prediction.path import AdmissiblePaths


@dataclass(frozen=True)
class ShapeJudgement:
    """What one sample of every run showed of its shape: the worst shape level per run (batch,);
    fold progress (batch, arms; NaN in a held step); the shape residuals and each detector's
    outputs by channel (rows, batch x squares); whether every enabled strip channel is within
    its settle tolerance (batch,)."""

    level: np.ndarray
    tau: np.ndarray
    residuals: Residuals
    outputs: Mapping[str, Mapping[str, DetectorOutput]]
    within: np.ndarray


@dataclass(frozen=True)
class Judgement:
    """One sample's shape judgement, its progress tests (None in a held step), the worst level
    of both per run (batch,), and whether the sample is at the step's end: every arm latched
    (a release) and the shape within its settle tolerances (batch,)."""

    shape: ShapeJudgement
    progress: ProgressOutput | None
    level: np.ndarray
    at_end: np.ndarray


class ShapeJudge:
    """Projection on the step's admissible path and the residual detectors, which keep their
    state across samples and steps."""

    def __init__(self, paths: AdmissiblePaths, detectors: list[Detector], scale: np.ndarray,
                 channel_phases: Mapping[str, frozenset[int]], settle_tolerances: Mapping[str, float]):
        """`scale` (channels,): the residual spread within spec that weighs channels in the projection;
        a strip channel without a settle tolerance does not hold settling back. The rows of every
        StatisticDetector are judged in one pass, another detector on its own."""
        self.paths = paths
        self._scale = np.asarray(scale, dtype=float)
        self._tables = PhaseTables(channel_phases)
        self._settle = np.array([settle_tolerances.get(name, np.inf) for name in STRIP_CHANNELS])[:, None, None]
        stacked = [detector for detector in detectors if isinstance(detector, StatisticDetector)]
        stops = np.cumsum([detector.rows for detector in stacked], dtype=int)
        self._stacked = [(detector, slice(int(stop) - detector.rows, int(stop))) for detector, stop in zip(stacked, stops)]
        # per detector, in order: its index in self._stacked, or None for one judged on its own
        self._order = [(detector, stacked.index(detector) if detector in stacked else None) for detector in detectors]
        self._warn, self._fatal, self._persistence = (
            np.concatenate([getattr(detector, limit) for detector in stacked] or [np.zeros((0, 1))])
            for limit in ("warn", "fatal", "persistence"))
        self._enabled: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
        self._levels = PersistentLevels()

    def judge(self, stamp_s: float, step_index: int, measured: np.ndarray) -> ShapeJudgement:
        """Judge measured values (batch, channels, arms, squares) of step `step_index`."""
        tau, residual, phases = self.paths.step(step_index).project(measured, self._scale)
        batch, squares = measured.shape[0], measured.shape[-1]
        residuals = compute_residuals(_columns(residual), _columns(phases), self._tables)
        columns = batch * squares
        statistic = np.empty((len(self._warn), columns))
        samples = [detector.statistic(residuals, statistic[rows]) for detector, rows in self._stacked]
        judged = self._levels.judge("shape", statistic, self._stacked_enabled(residuals), self._warn, self._fatal,
                                    self._persistence)
        level = (np.zeros(batch, dtype=np.uint8) if judged.quiet
                 else judged.level.reshape(-1, batch, squares).max(axis=(0, 2)))
        outputs = {}
        for detector, k in self._order:
            if k is None:
                outputs[detector.name] = detected = detector.update(residuals, stamp_s)
                level = np.maximum(level, worst_level(detected, batch, squares))
            else:
                rows = self._stacked[k][1]
                judged_rows = Rows(judged, rows.start, rows.stop, (rows.stop - rows.start, columns))
                outputs[detector.name] = detector.outputs(judged_rows, samples[k])
        outside = np.abs(residuals.strip_values) > self._settle
        outside &= residuals.strip_enabled
        within = ~outside.reshape(-1, batch, squares).any(axis=(0, 2))
        return ShapeJudgement(level, tau, residuals, outputs, within)

    def _stacked_enabled(self, residuals: Residuals) -> np.ndarray:
        """The enabled flags of every StatisticDetector's rows, kept while the residuals' flags are
        the same ones (PhaseTables gives the same arrays for the same phases)."""
        strip, stacked = self._enabled
        if residuals.strip_enabled is not strip:
            stacked = np.concatenate([detector.enabled(residuals) for detector, _ in self._stacked]
                                     or [np.zeros((0, residuals.strip_enabled.shape[-1]), dtype=bool)])
            self._enabled = residuals.strip_enabled, stacked
        return stacked


def _columns(array: np.ndarray) -> np.ndarray:
    """(batch, ..., squares) as (..., batch x squares), the layout the detectors take."""
    if array.shape[0] == 1:
        return array[0]
    axes = tuple(range(1, array.ndim - 1)) + (0, array.ndim - 1)
    return array.transpose(axes).reshape(array.shape[1:-1] + (-1,))


class StructureJudge:
    """Shape and progress tests of one sequence step after another; the progress tests restart
    with each step."""

    def __init__(self, shape: ShapeJudge, progress: ProgressLimits = ProgressLimits()):
        self._shape = shape
        self._progress = ProgressJudge(progress)
        self._step: int | None = None

    def judge(self, stamp_s: float, step_index: int, measured: np.ndarray, release_s: np.ndarray,
              latest_start_s, earliest_latch_s, latest_latch_s) -> Judgement:
        """Judge measured values (batch, channels, arms, squares) of step `step_index` at one stamp;
        release_s (batch, arms) and the envelope's limits as ProgressJudge.update takes them."""
        if step_index != self._step:
            self._step = step_index
            self._progress.reset()
        shape = self._shape.judge(stamp_s, step_index, measured)
        if not self._shape.paths.step(step_index).moving:
            return Judgement(shape, None, shape.level, shape.within)
        progress = self._progress.update(stamp_s, shape.tau, release_s, latest_start_s, earliest_latch_s,
                                         latest_latch_s)
        level = np.maximum(shape.level, worst_level(progress.tests, *shape.tau.shape))
        return Judgement(shape, progress, level, shape.within & (shape.tau >= LATCHED_PROGRESS).all(axis=1))
