"""The predictor's stream as the monitor keeps it: which step, and which release envelope, was in
effect at a measured sample's stamp (the newest point at or before it)."""
from __future__ import annotations

import bisect
from dataclasses import dataclass

from deploy_ros.model.structure import ReleaseEnvelope


@dataclass(frozen=True)
class ExpectedPoint:
    """One point of the predictor's stream: from `stamp_s` on, step `step_index` at
    `step_progress` (0..1) along its nominal path, with the release envelope."""

    stamp_s: float
    step_index: int
    step_progress: float
    envelope: ReleaseEnvelope


class ExpectedHistory:
    """Points of the last `history_s` seconds (always at least two), in stamp order. The caller
    guarantees strictly increasing stamps."""

    def __init__(self, history_s: float, tolerance_s: float):
        self._history_s = history_s
        self._tolerance_s = tolerance_s
        self._stamps: list[float] = []
        self._points: list[ExpectedPoint] = []

    @property
    def newest(self) -> ExpectedPoint | None:
        return self._points[-1] if self._points else None

    def add(self, point: ExpectedPoint) -> None:
        self._stamps.append(point.stamp_s)
        self._points.append(point)
        keep_from = min(bisect.bisect_left(self._stamps, self._stamps[-1] - self._history_s),
                        len(self._stamps) - 2)
        if keep_from > 0:
            del self._stamps[:keep_from], self._points[:keep_from]

    def at(self, stamp_s: float) -> ExpectedPoint | None:
        """The point in effect at `stamp_s` (the oldest one for a stamp just before it), or None
        if the stamp lies more than tolerance_s outside the history."""
        stamps = self._stamps
        if not stamps or not stamps[0] - self._tolerance_s <= stamp_s <= stamps[-1] + self._tolerance_s:
            return None
        return self._points[max(bisect.bisect_right(stamps, stamp_s) - 1, 0)]
