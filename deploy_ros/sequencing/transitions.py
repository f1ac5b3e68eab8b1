"""The sequencer's two machines as data: its states (SequenceState) and what the current step
awaits (StepAwaits), with every change each may make.

SequencerCore changes its state only through `transition`, refused unless TRANSITIONS has the
row, and what its step awaits, with that wait's deadline, only through `step_transition`,
refused unless STEP_TRANSITIONS has it. `drawings()` draws both tables for docs/sequencer.md
(tools/draw_sequencer.py writes them there; test_transitions fails when the doc differs).
A core begins in IDLE and leaves it as it opens over its journal; ABORTED is final for a core
(the supervisor opens a new one, which begins in IDLE again).
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from deploy_ros.model.messages import SequencerState, Stage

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


class StepAwaits(Enum):
    """What the current step awaits (finer than the public Stage); the value says it in words."""

    BEGIN = "not started"
    CONFIRMATION = "awaiting confirmation"
    RESUME = "made safe by a hold; its commands go out again on resume"
    ARM_ACKS = "ARM sent, awaiting ACCEPTED"
    FIRE_ACKS = "FIRE sent, awaiting RELEASED"
    COIL_ACCEPTANCE = "coil command sent, awaiting its acceptance"
    SETTLED = "awaiting the step's end configuration"


STAGE_OF = {
    StepAwaits.BEGIN: Stage.NONE, StepAwaits.CONFIRMATION: Stage.NONE, StepAwaits.RESUME: Stage.NONE,
    StepAwaits.ARM_ACKS: Stage.COMMANDING, StepAwaits.FIRE_ACKS: Stage.COMMANDING,
    StepAwaits.COIL_ACCEPTANCE: Stage.COMMANDING, StepAwaits.SETTLED: Stage.SETTLING,
}
"""The stage SequenceState shows for what the step awaits (DONE: the sequence is COMPLETE)."""


class Deadline(Enum):
    """The deadline a step change sets on what the step awaits next."""

    ACK = "now + ack_timeout_s"
    SETTLE = "now + settle_timeout_s while RUNNING, else none"
    NONE = "none"
    KEPT = "kept"


@dataclass(frozen=True)
class StepTransition:
    """One allowed change of what the step awaits: from `source`, on `trigger`, to `target`, with
    the deadline it sets; `when` says when."""

    source: StepAwaits
    trigger: str
    target: StepAwaits
    deadline: Deadline
    when: str


BEGIN, CONFIRMATION, RESUME = StepAwaits.BEGIN, StepAwaits.CONFIRMATION, StepAwaits.RESUME
ARM_ACKS, FIRE_ACKS, COIL_ACCEPTANCE, SETTLED = (
    StepAwaits.ARM_ACKS, StepAwaits.FIRE_ACKS, StepAwaits.COIL_ACCEPTANCE, StepAwaits.SETTLED)
ACK, SETTLE, NO_DEADLINE, KEPT = Deadline.ACK, Deadline.SETTLE, Deadline.NONE, Deadline.KEPT

STEP_TRANSITIONS = (
    StepTransition(BEGIN, "await_confirm", CONFIRMATION, NO_DEADLINE, "step mode: the step runs only once confirmed"),
    StepTransition(BEGIN, "command_coil", COIL_ACCEPTANCE, ACK, "a coil step begins: UNCOIL or TENSION_CORDS sent"),
    StepTransition(CONFIRMATION, "command_coil", COIL_ACCEPTANCE, ACK, "the same, once confirmed"),
    StepTransition(RESUME, "command_coil", COIL_ACCEPTANCE, ACK, "resumed: the coil command sent again"),
    StepTransition(BEGIN, "arm", ARM_ACKS, ACK, "a release step begins: ARM sent to every actuator of the set not "
                                                "known released"),
    StepTransition(CONFIRMATION, "arm", ARM_ACKS, ACK, "the same, once confirmed"),
    StepTransition(RESUME, "arm", ARM_ACKS, ACK, "resumed: a new ARM round, with new tokens"),
    StepTransition(BEGIN, "interlock", RESUME, NO_DEADLINE, "the monitor's verdict lets no ARM go out: held, the "
                                                            "ARMs go out on resume"),
    StepTransition(CONFIRMATION, "interlock", RESUME, NO_DEADLINE, "the same, once confirmed"),
    StepTransition(BEGIN, "nothing_to_arm", SETTLED, SETTLE, "every actuator of the set is known released"),
    StepTransition(CONFIRMATION, "nothing_to_arm", SETTLED, SETTLE, "the same, once confirmed"),
    StepTransition(RESUME, "nothing_to_arm", SETTLED, SETTLE, "the same, on resume"),
    StepTransition(ARM_ACKS, "fire", FIRE_ACKS, ACK, "every ARM answered: FIRE sent to those armed"),
    StepTransition(ARM_ACKS, "nothing_to_fire", SETTLED, SETTLE, "every ARM answered, none armed and not out"),
    StepTransition(ARM_ACKS, "hold", RESUME, NO_DEADLINE, "a hold, or the interlock before the FIRE: DISARM"),
    StepTransition(FIRE_ACKS, "released", SETTLED, SETTLE, "every FIRE answered"),
    StepTransition(FIRE_ACKS, "hold", FIRE_ACKS, KEPT, "a hold: the FIREs out still count, their ack timeout runs"),
    StepTransition(COIL_ACCEPTANCE, "coil_accepted", SETTLED, SETTLE, "the coil mechanism took the command"),
    StepTransition(COIL_ACCEPTANCE, "hold", RESUME, NO_DEADLINE, "a hold: STOP"),
    StepTransition(SETTLED, "finish", BEGIN, NO_DEADLINE, "settled (the monitor's step_settled, or the coil at its "
                                                          "target state): on to the next step"),
    StepTransition(SETTLED, "resume", SETTLED, SETTLE, "resumed: a fresh settle window"),
    StepTransition(SETTLED, "hold", SETTLED, NO_DEADLINE, "a hold in a release step: the settle window suspended"),
    StepTransition(SETTLED, "hold", RESUME, NO_DEADLINE, "a hold in a coil step: STOP"),
    StepTransition(CONFIRMATION, "hold", CONFIRMATION, NO_DEADLINE, "a hold while the step awaits confirmation"),
    StepTransition(RESUME, "hold", RESUME, NO_DEADLINE, "the interlock's hold"),
    *(StepTransition(source, "abort", BEGIN, NO_DEADLINE, "an abort: nothing more is awaited")
      for source in StepAwaits),
)
"""Every change of what the step awaits, and the deadline each sets."""

STEP_ROWS = {(t.source, t.trigger, t.target): t for t in STEP_TRANSITIONS}


class TransitionError(RuntimeError):
    """A change not in TRANSITIONS or STEP_TRANSITIONS: a sequencer bug, never an input's fault."""


def transition(state: SequencerState, trigger: str, target: SequencerState) -> SequencerState:
    """`target`, if TRANSITIONS allows going there from `state` on `trigger`; else TransitionError."""
    if (state, trigger, target) not in ALLOWED:
        raise TransitionError(f"sequencer bug: no transition from {state.name} on {trigger!r} to {target.name}")
    return target


def step_transition(awaits: StepAwaits, trigger: str, target: StepAwaits) -> StepTransition:
    """The row of STEP_TRANSITIONS from `awaits` on `trigger` to `target`; else TransitionError."""
    row = STEP_ROWS.get((awaits, trigger, target))
    if row is None:
        raise TransitionError(f"sequencer bug: no step transition from {awaits.name} on {trigger!r} to {target.name}")
    return row


def diagram(rows, first, last=None) -> str:
    """Rows of a transition table as a mermaid stateDiagram-v2 from `first` (to `last`, if final)."""
    lines = ["stateDiagram-v2", f"    [*] --> {first.name}"]
    lines += [f"    {t.source.name} --> {t.target.name}: {t.trigger}" for t in rows]
    lines += [f"    {last.name} --> [*]"] if last is not None else []
    return "\n".join(lines) + "\n"


def table(rows, deadlines: bool = False) -> str:
    """Rows of a transition table as a markdown table (from, trigger, to, [deadline,] when)."""
    lines = ["| from | trigger | to |" + (" deadline |" if deadlines else "") + " when |",
             "|---|---|---|" + ("---|" if deadlines else "") + "---|"]
    lines += [f"| {t.source.name} | `{t.trigger}` | {t.target.name} |" + (f" {t.deadline.value} |" if deadlines else "")
              + f" {t.when} |" for t in rows]
    return "\n".join(lines) + "\n"


def drawings() -> dict[str, str]:
    """The drawings of docs/sequencer.md, by name: each table as a diagram and a table."""
    return {"states": f"```mermaid\n{diagram(TRANSITIONS, IDLE, ABORTED)}```\n\n{table(TRANSITIONS)}",
            "steps": f"```mermaid\n{diagram(STEP_TRANSITIONS, BEGIN)}```\n\n{table(STEP_TRANSITIONS, deadlines=True)}"}
