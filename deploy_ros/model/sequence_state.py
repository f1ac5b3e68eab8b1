"""What the followers of the sequencer's state (predictor, monitor, mock plant) refuse to act on.

Pure: times are passed in. SequenceState is latched and republished at a fixed rate, so every
sample is newer than the one before it; a follower that knows the sequence (the predictor and
the plant load the same file as the sequencer) also refuses the state of another sequence.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from deploy_ros.model.messages import SequencerState, Stage
from deploy_ros.model.validation import is_finite_number


@dataclass(frozen=True)
class SequenceStateView:
    """The fields of deploy_ros_msgs/SequenceState a follower uses (stamp in float seconds)."""

    stamp_s: float
    state: int
    stage: int
    step_index: int
    step_count: int
    sequence_checksum: str


class SequenceStateFilter:
    """`admit` a SequenceState before acting on it: `check` it, and record it if it passes."""

    def __init__(self, sequence_checksum: str | None = None, future_tolerance_s: float = 0.5):
        """`sequence_checksum`: the sequence this follower was built for (None = any)."""
        self.sequence_checksum = sequence_checksum
        self.future_tolerance_s = future_tolerance_s
        self._last_stamp_s = -math.inf

    def check(self, view: SequenceStateView, now: float) -> str | None:
        """None if the follower may act on `view` at `now`, else why not."""
        if not is_finite_number(view.stamp_s):
            return f"stamp {view.stamp_s!r} is not finite"
        if view.stamp_s > now + self.future_tolerance_s:
            return f"stamped {view.stamp_s - now:.3f} s in the future (tolerance {self.future_tolerance_s:g} s)"
        if view.state not in tuple(SequencerState) or view.stage not in tuple(Stage):
            return f"unknown state {view.state!r} or stage {view.stage!r}"
        if view.state != SequencerState.IDLE:  # IDLE: no sequence loaded, no step
            if not 0 <= view.step_index < view.step_count:
                return f"step_index {view.step_index} is outside the {view.step_count} steps"
            if self.sequence_checksum is not None and view.sequence_checksum != self.sequence_checksum:
                return (f"state of sequence {view.sequence_checksum or '(none)'}, not of {self.sequence_checksum} "
                        f"that this node follows")
        if view.stamp_s <= self._last_stamp_s:
            return f"stamp {view.stamp_s:.6f} is not after the last accepted {self._last_stamp_s:.6f} (repeated or out of order)"
        return None

    def admit(self, view: SequenceStateView, now: float) -> str | None:
        """`check` `view`; if it passes, record it as acted on (later states must be stamped after
        it) and return None, else return why not and record nothing."""
        reason = self.check(view, now)
        if reason is None:
            self._last_stamp_s = view.stamp_s
        return reason
