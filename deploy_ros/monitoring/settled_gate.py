"""What the monitor node reports of DivergenceMonitor's verdicts: a step settled only about the step
the sequencer is in.

The monitor judges the step the predictor streams; after a restart of the sequencer, the
predictor can still be streaming the previous sequencer's step for a moment, and a verdict about
that step must not settle the one the sequencer is in. The sequencer's step comes from its
states (SequenceStateFilter: newer, not in the future); before the first, a verdict is reported
as judged. Pure: times are passed in.
"""
from __future__ import annotations

import dataclasses

from deploy_ros.monitoring.monitor import MonitorVerdict
from deploy_ros.sequencing.follower import SequenceStateFilter, SequenceStateView


class SettledGate:
    """Feed `add_state` the sequencer's states; `report` each verdict before publishing it."""

    def __init__(self, future_tolerance_s: float):
        self._states = SequenceStateFilter(future_tolerance_s=future_tolerance_s)
        self.sequence_step: int | None = None
        self.reported: MonitorVerdict | None = None

    def add_state(self, view: SequenceStateView, now: float) -> str | None:
        """A state of the sequencer (at stamp reading `now`): why it is refused, changing nothing, or None."""
        reason = self._states.admit(view, now)
        if reason is None:
            self.sequence_step = view.step_index
        return reason

    def report(self, verdict: MonitorVerdict) -> tuple[MonitorVerdict, bool]:
        """The verdict to publish, not settled unless about the sequencer's step (when known), and
        whether its level differs from the last one reported (True for the first)."""
        if verdict.step_settled and self.sequence_step is not None and verdict.step_index != self.sequence_step:
            verdict = dataclasses.replace(verdict, step_settled=False)
        changed = self.reported is None or verdict.level != self.reported.level
        self.reported = verdict
        return verdict, changed
