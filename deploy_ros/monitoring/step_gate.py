"""The monitor node's gate on the sequencer's step: a measurement judged only against a prediction
of the step the sequencer was in at its stamp, and a step settled only about the step it is in.

The monitor judges against the predictor's stream. The predictor follows the sequencer's states,
and when it hears them late (a loaded machine; after a restart of the sequencer) it still
streams the previous step while the plant moves on in the next: judged against that step's path,
the motion looks FATAL. Such a measurement is not judged (the monitor counts it unaligned, and is
STALE if that lasts), and a verdict about another step than the sequencer's does not settle it.
The sequencer's step comes from its states (SequenceStateFilter: newer, not in the future), by
their stamps; before the first, measurements are judged and verdicts reported as the core gives
them. Pure: times are passed in.
"""
from __future__ import annotations

import dataclasses
from collections import deque

from deploy_ros.model.sequence_state import SequenceStateFilter, SequenceStateView
from deploy_ros.monitoring.monitor import MonitorVerdict


class StepGate:
    """Feed `add_state` the sequencer's states; pass `step_at(stamp)` with each measurement to the
    core, and `report` each verdict before publishing it."""

    def __init__(self, future_tolerance_s: float, history_s: float):
        """`history_s`: how far back of the newest state the sequencer's step is kept (the
        monitor's expected-stream history)."""
        self._states = SequenceStateFilter(future_tolerance_s=future_tolerance_s)
        self._history_s = history_s
        self._changes: deque[tuple[float, int]] = deque()  # (stamp, step) where the step changed
        self.reported: MonitorVerdict | None = None

    def add_state(self, view: SequenceStateView, now: float) -> str | None:
        """A state of the sequencer (at stamp reading `now`): why it is refused, changing nothing, or None."""
        reason = self._states.admit(view, now)
        if reason is None:
            if not self._changes or self._changes[-1][1] != view.step_index:
                self._changes.append((view.stamp_s, view.step_index))
            while len(self._changes) > 1 and self._changes[1][0] <= view.stamp_s - self._history_s:
                self._changes.popleft()
        return reason

    @property
    def sequence_step(self) -> int | None:
        """The step of the newest state admitted (None: none yet)."""
        return self._changes[-1][1] if self._changes else None

    def step_at(self, stamp_s: float) -> int | None:
        """The sequencer's step at `stamp_s`, by its states' stamps (None: before any kept)."""
        for stamp, step in reversed(self._changes):
            if stamp <= stamp_s:
                return step
        return None

    def report(self, verdict: MonitorVerdict) -> tuple[MonitorVerdict, bool]:
        """The verdict to publish, not settled unless about the sequencer's step (when known), and
        whether its level differs from the last one reported (True for the first)."""
        step = self.sequence_step
        if verdict.step_settled and step is not None and verdict.step_index != step:
            verdict = dataclasses.replace(verdict, step_settled=False)
        changed = self.reported is None or verdict.level != self.reported.level
        self.reported = verdict
        return verdict, changed
