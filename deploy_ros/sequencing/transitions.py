"""The sequencer's states (SequenceState) and every change between them, as data.

SequencerCore changes its state only through `transition`, which refuses a change not in
TRANSITIONS; docs/sequencer.md shows `state_diagram()` of this table (a test keeps the two equal).
A core begins in IDLE and leaves it as it opens over its journal; ABORTED is final for a core
(the supervisor opens a new one, which begins in IDLE again).
"""
from __future__ import annotations

from dataclasses import dataclass

from deploy_ros.model.messages import SequencerState

IDLE, READY, RUNNING = SequencerState.IDLE, SequencerState.READY, SequencerState.RUNNING
AWAITING_CONFIRM, HOLD, SAFE_HOLD = SequencerState.AWAITING_CONFIRM, SequencerState.HOLD, SequencerState.SAFE_HOLD
COMPLETE, ABORTED = SequencerState.COMPLETE, SequencerState.ABORTED


@dataclass(frozen=True)
class Transition:
    """One allowed change of state: from `source`, on `trigger`, to `target`; `when` says when."""

    source: SequencerState
    trigger: str
    target: SequencerState
    when: str


TRANSITIONS = (
    Transition(IDLE, "open", READY, "a new core over its journal: steps to do, no FIRE unacknowledged"),
    Transition(IDLE, "open", SAFE_HOLD, "the journal shows a FIRE with no acknowledgement of release"),
    Transition(IDLE, "open", COMPLETE, "the journal shows the sequence complete"),
    Transition(READY, "start", RUNNING, "a deployment goal starts the sequence"),
    Transition(READY, "abort", ABORTED, "an operator abort before the start"),
    Transition(RUNNING, "await_confirm", AWAITING_CONFIRM, "step mode: a step runs only once confirmed"),
    Transition(RUNNING, "complete", COMPLETE, "the last step is done"),
    Transition(RUNNING, "hold", HOLD, "an operator hold, a monitor verdict, the interlock, a settle timeout (each as "
                                      "configured), or lost liveness: the monitor STALE or silent, an actuator or "
                                      "the coil silent, an ARM or coil command unanswered"),
    Transition(RUNNING, "abort", ABORTED, "an operator abort or cancel, a failed or missing acknowledgement, a "
                                          "jammed coil, a journal write failure, or what the policy aborts on"),
    Transition(AWAITING_CONFIRM, "confirm", RUNNING, "the operator confirms the step"),
    Transition(AWAITING_CONFIRM, "hold", HOLD, "as from RUNNING"),
    Transition(AWAITING_CONFIRM, "abort", ABORTED, "as from RUNNING"),
    Transition(HOLD, "resume", RUNNING, "the operator resumes, the monitor allowing it"),
    Transition(HOLD, "resume", AWAITING_CONFIRM, "resumed where the step awaited confirmation"),
    Transition(HOLD, "liveness_back", RUNNING, "a hold for lost liveness: everything heard again for "
                                               "liveness_resume_after_s"),
    Transition(HOLD, "liveness_back", AWAITING_CONFIRM, "the same, where the step awaited confirmation"),
    Transition(HOLD, "abort", ABORTED, "as from RUNNING, or the step held for lost liveness longer than "
                                       "liveness_hold_timeout_s"),
    Transition(SAFE_HOLD, "resume", READY, "the operator has checked the unacknowledged fires"),
    Transition(SAFE_HOLD, "abort", ABORTED, "the operator gives up"),
    Transition(COMPLETE, "abort", ABORTED, "a journal write fails after the end (a late acknowledgement)"),
)
"""Every state change the sequencer may make."""

ALLOWED = frozenset((t.source, t.trigger, t.target) for t in TRANSITIONS)


class TransitionError(RuntimeError):
    """A state change not in TRANSITIONS: a sequencer bug, never an input's fault."""


def transition(state: SequencerState, trigger: str, target: SequencerState) -> SequencerState:
    """`target`, if TRANSITIONS allows going there from `state` on `trigger`; else TransitionError."""
    if (state, trigger, target) not in ALLOWED:
        raise TransitionError(f"sequencer bug: no transition from {state.name} on {trigger!r} to {target.name}")
    return target


def state_diagram() -> str:
    """TRANSITIONS as a mermaid stateDiagram-v2: IDLE first, ABORTED last."""
    lines = ["stateDiagram-v2", f"    [*] --> {IDLE.name}"]
    lines += [f"    {t.source.name} --> {t.target.name}: {t.trigger}" for t in TRANSITIONS]
    lines.append(f"    {ABORTED.name} --> [*]")
    return "\n".join(lines) + "\n"


def transition_table() -> str:
    """TRANSITIONS as a markdown table (from, trigger, to, when)."""
    lines = ["| from | trigger | to | when |", "|---|---|---|---|"]
    lines += [f"| {t.source.name} | `{t.trigger}` | {t.target.name} | {t.when} |" for t in TRANSITIONS]
    return "\n".join(lines) + "\n"
