"""When the launcher sends its run_deployment goal again, and when it stops waiting for a result
(pure: the launcher's clock and the sequencer's stamps are passed in).

The launcher runs one deployment. A goal is lost when no sequencer will ever answer it: it went
out before DDS matched the action server of a sequencer that had just started, or the sequencer
that accepted it died (on another host, nobody tells the launcher). A restarted sequencer keeps
no goal, but it keeps its journal: it opens a new core at the first step not done, in READY (or
SAFE_HOLD, or COMPLETE), and a goal sent to it goes on from there without firing a released
hairpin again (docs/reliability.md). So the launcher:

- sends a goal again when it has had no answer for answer_within_s;
- once the run of its accepted goal has been seen going (a state RUNNING, AWAITING_CONFIRM or
  HOLD stamped at or after the acceptance), takes a later state READY as a restarted sequencer's
  new core, and sends the goal again; a restarted sequencer in SAFE_HOLD (the journal shows a FIRE
  with no acknowledgement) or IDLE (its sequence refused) ends the run with that state's reason:
  a person checks those actuators and decides;
- ends the run as a state COMPLETE or ABORTED of its run says when no result has come within
  result_within_s of it (the sequencer died between the end and the result);
- sends at most max_goals goals in all.

An abort and a refusal end the run as they always did: they are decisions, not losses. A result
that ends a goal while another of this launcher's goals runs (refused: one goal at a time) is not
the run's end (`ends_run`).
"""
from __future__ import annotations

from dataclasses import dataclass

from deploy_ros.model.messages import SequencerState

MAX_GOALS = 4
"""Goals the launcher sends in one run at most: the first and three more."""
GOAL_ANSWER_S = 5.0
"""A goal not answered (accepted or refused) this long after it was sent counts as lost: one sent
to a restarted sequencer before DDS matched its action server never arrives."""
RESULT_WAIT_S = 5.0
"""How long after its run's COMPLETE or ABORTED state the launcher waits for the goal's result."""

RUN_STATES = (SequencerState.RUNNING, SequencerState.AWAITING_CONFIRM, SequencerState.HOLD)
"""States of a sequencer running a goal: what a refusal sent while another goal runs carries."""
END_STATES = (SequencerState.COMPLETE, SequencerState.ABORTED)


@dataclass(frozen=True)
class Verdict:
    """What to do now: send a goal (`send`: why), or end the run without a result (`end`: why;
    `deployed`: a state COMPLETE says so), or neither."""

    send: str = ""
    end: str = ""
    deployed: bool = False


class GoalAttempts:
    """The launcher's goals of one run and the sequencer states that tell whether the one it
    follows is lost (see the module docstring)."""

    def __init__(self, max_goals: int = MAX_GOALS, answer_within_s: float = GOAL_ANSWER_S,
                 result_within_s: float = RESULT_WAIT_S):
        self.max_goals, self.answer_within_s, self.result_within_s = max_goals, answer_within_s, result_within_s
        self.goals = 0
        self._pending: dict[int, float] = {}  # goal -> when it was sent (launcher clock), unanswered
        self._accepted_at: float | None = None  # stamp of the newest acceptance (sequencer clock)
        self._refused = ""
        self._run_seen_at: float | None = None  # stamp of the newest state of the accepted goal's run
        self._lost: tuple[SequencerState, str] | None = None  # the new core's state and reason
        self._ended: tuple[float, SequencerState, str] | None = None  # taken at, state, reason

    def sent(self, now: float) -> int:
        """A goal goes out now (the one before it, if any, is lost); its number."""
        self.goals += 1
        self._pending[self.goals] = now
        self._accepted_at = self._run_seen_at = self._lost = self._ended = None
        self._refused = ""
        return self.goals

    def answered(self, goal: int, accepted: bool, stamp_s: float) -> None:
        """Goal `goal` was answered, accepted at the sequencer's `stamp_s`, or refused (also one
        answered after it counted as lost)."""
        self._pending.pop(goal, None)
        if accepted:
            self._accepted_at = stamp_s if self._accepted_at is None else max(self._accepted_at, stamp_s)
            self._lost = self._ended = None
        elif self._accepted_at is None:
            self._refused = "the sequencer rejected the run_deployment goal"

    def on_state(self, state: SequencerState, stamp_s: float, reason: str, now: float) -> None:
        """A sequence state taken at `now`, stamped `stamp_s` by the sequencer."""
        if self._accepted_at is None or stamp_s < self._accepted_at:
            return
        if state in RUN_STATES:
            self._run_seen_at = max(stamp_s, self._run_seen_at or stamp_s)
        elif state in END_STATES:
            self._ended = self._ended or (now, state, reason)
        elif self._run_seen_at is not None and stamp_s > self._run_seen_at and self._lost is None:
            self._lost = (state, reason)

    @staticmethod
    def ends_run(final_state: int) -> bool:
        """Whether a goal's result ends the run: not one refused because another goal of this
        launcher runs (its final state is that run's)."""
        return final_state not in RUN_STATES

    def check(self, now: float) -> Verdict:
        """What to do at `now`."""
        for goal, sent_at in list(self._pending.items()):
            if now - sent_at > self.answer_within_s:
                del self._pending[goal]
        if self._pending:
            return Verdict()
        if self._lost is not None:
            state, reason = self._lost
            if state is SequencerState.READY:
                return self._again(f"the sequencer restarted (a new core in READY{': ' + reason if reason else ''})")
            return Verdict(end=f"the sequencer restarted in {state.name}: {reason or 'no reason given'}")
        if self._ended is not None and now - self._ended[0] > self.result_within_s:
            _, state, reason = self._ended
            return Verdict(end=reason or f"the sequencer reported {state.name}; its result never came",
                           deployed=state is SequencerState.COMPLETE)
        if self._accepted_at is None and self.goals:
            if self._refused:
                return Verdict(end=self._refused)
            return self._again(f"no answer to the run_deployment goal within {self.answer_within_s:g} s")
        return Verdict()

    def _again(self, why: str) -> Verdict:
        if self.goals >= self.max_goals:
            return Verdict(end=f"{why}; {self.goals} goals sent, the most one run sends")
        return Verdict(send=why)
