"""What the sequencer decides around its SequencerCore: which core runs, who may ask what, and
the deployment goal.

Pure like the core (time injected, validate-then-apply, nothing sent: a Reply returned). It has
one method per ROS interface of the sequencer node, each given the translated message or
request, its signature (auth_tag) where it has one, and `now`; the node declares, translates,
calls and publishes, and decides nothing.
- The core: opened for a valid sequence the planner admits, over that sequence's journal; a new
  one over the same journal after an abort.
- Operator authority (OperatorGate): a goal, resume, confirm_step and a load are the operator's;
  hold, abort and a cancel are anyone's, and their events say who asked. The counter of an
  operator's request is recorded once the request has been acted on, not before.
- Liveness: what it hears of the actuators of unreleased sets and, during a coil step, of the
  coil mechanism, told the core every tick (its policy holds, resumes or aborts); an operator's
  resume is refused while one is silent.
- The goal: `begin_goal` takes one at a time; it starts at once, or from `tick`, once every node
  has been heard (preflight), and is refused once start_timeout_s has passed; its outcome comes
  back in the Reply of the call that ended it.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from deploy_ros.kinematics.module import Module
from deploy_ros.model import topics
from deploy_ros.model.messages import (
    ActuatorAck, ActuatorStatus, CoilState, ConfirmStepRequest, DivergenceReport, EventCode, OperatorCommandRequest,
    RunDeploymentGoal, SequenceEvent, SequencerSnapshot, SequencerState, Severity, ValidateSequenceRequest)
from deploy_ros.model.timebase import Now, readings
from deploy_ros.planning.admissibility import release_order_problems
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.security.operator import OperatorGate, Request
from deploy_ros.sequencing.journal import Journal, JournalError, JournalInUse, journal_name
from deploy_ros.sequencing.liveness import COIL, LivenessWatch, describe_silent
from deploy_ros.sequencing.machine import ACTIVE, Outputs, SequencerCore
from deploy_ros.sequencing.policy import LivenessPolicy, ReactionPolicy
from deploy_ros.sequencing.sequence import RELEASE, Sequence, SequenceError, load_sequence, parse_sequence, validated

TERMINAL = (SequencerState.COMPLETE, SequencerState.ABORTED)
CANCELLER = "a cancel of the goal (anyone's, not authenticated)"


def attributed(outputs: Outputs, caller: str) -> Outputs:
    """The outputs of a hold or abort with who asked for it in their HOLD and ABORTED events."""
    return replace(outputs, events=tuple(
        replace(event, detail=f"{event.detail} (requested by {caller})")
        if event.code in (EventCode.HOLD, EventCode.ABORTED) else event for event in outputs.events))


def joined(first: Outputs, second: Outputs) -> Reply:
    """Two as one, in order; accepted and message are the second's, what is to be done both's."""
    a, b = as_reply(first), as_reply(second)
    return replace(b, commands=a.commands + b.commands, events=a.events + b.events,
                   state_changed=a.state_changed or b.state_changed, rejections=a.rejections + b.rejections,
                   notes=a.notes + b.notes, outcome=a.outcome if b.outcome is None else b.outcome)


@dataclass(frozen=True)
class SupervisorConfig:
    """The sequencer's configuration as the supervisor uses it (the node's parameters)."""

    module: Module
    limits: PlanningLimits
    journal_dir: Path
    known_actuators: tuple[str, ...] | None = None  # None = not checked
    policy: ReactionPolicy = ReactionPolicy()
    monitor_timeout_s: float = 1.0
    future_tolerance_s: float = 0.5
    actuator_timeout_s: float = 2.0  # 0 = not watched
    liveness: LivenessPolicy = LivenessPolicy()
    operator_key: Ed25519PublicKey | None = None  # None = operator authentication off
    start_timeout_s: float = 5.0


@dataclass(frozen=True)
class RunOutcome:
    """How a deployment goal ended (its RunDeployment result)."""

    success: bool
    final_state: SequencerState
    steps_completed: int
    released_sets: tuple[str, ...]
    reason: str


@dataclass(frozen=True)
class Reply(Outputs):
    """What one call asks of the node: the Outputs' commands to send and events to publish, and
    whether the request was accepted (why not); `state_changed`: a new core or none, so the state
    is published at once; `rejections`: (interface, reason) to report as refused input; `notes`:
    lines to log; `outcome`: the result of the goal this call ended or refused."""

    state_changed: bool = False
    rejections: tuple[tuple[str, str], ...] = ()
    notes: tuple[str, ...] = ()
    outcome: RunOutcome | None = None


@dataclass(frozen=True)
class Validation(Reply):
    """The Reply of a ValidateSequence request: the sequence checked (None: invalid) and every
    reason it is refused or not loaded; accepted = valid and, if asked, loaded."""

    sequence: Sequence | None = None
    errors: tuple[str, ...] = ()


def as_reply(outputs: Outputs) -> Reply:
    return outputs if isinstance(outputs, Reply) else Reply(outputs.commands, outputs.events, outputs.accepted,
                                                            outputs.message)


def tagged(outputs: Outputs, interface: str) -> Reply:
    """The outputs of an input on `interface`: their INPUT_REJECTED events are its rejections."""
    reply = as_reply(outputs)
    rejected = tuple((interface, event.detail) for event in reply.events if event.code is EventCode.INPUT_REJECTED)
    return replace(reply, rejections=reply.rejections + rejected) if rejected else reply


@dataclass
class _Goal:
    """The deployment goal taken: its request; until it starts, until when it may wait (steady)."""

    request: RunDeploymentGoal
    start_by: float | None  # None once started


class SequencerSupervisor:
    """The loaded sequence, its journal and core; operator authority; the actuators' liveness; the
    one deployment goal."""

    def __init__(self, config: SupervisorConfig):
        self.config = config
        self.sequence: Sequence | None = None
        self.journal: Journal | None = None
        self.core: SequencerCore | None = None
        self.refusal = "no sequence loaded"  # why there is no core
        self._gate = OperatorGate(config.operator_key, config.future_tolerance_s)
        self._watch = LivenessWatch(config.actuator_timeout_s, config.future_tolerance_s)
        self._coil_heard_at: float | None = None  # steady
        self._monitor_heard_at: float | None = None  # steady
        self._goal: _Goal | None = None

    # ------------------------------------------------------------ the sequence

    def load_file(self, path: str, now: Now | float, interface: str = "", at_start: bool = False) -> Reply:
        """Load, check and open the journal of a sequence file (its refusal a rejection of the
        input on `interface`). At start, a journal another sequencer holds is a bad configuration
        (ValueError)."""
        sequence, errors = self._admissible(lambda: load_sequence(path))
        if errors:
            reply = self._refused_load(f"sequence {path} refused: " + "; ".join(errors), now, "; ".join(errors))
        else:
            reply = self._open(sequence, now, at_start)
        if reply.accepted:
            reply = replace(reply, notes=(self._loaded(f"from {path}"),))
        return tagged(reply, interface)

    def validate(self, request: ValidateSequenceRequest, auth_tag, now: Now | float) -> Validation:
        """Check the sequence sent as contents (no path is read; none = the loaded one); with
        `load`, which is the operator's, make a valid one the loaded one, unless a deployment runs."""
        refusal = self._refusal(request, auth_tag, "load a sequence", now) if request.load else None
        if refusal is not None:
            return self._validation(self._rejected(refusal, now), errors=(refusal,))
        sequence, errors = self._check(request.sequence_yaml)
        if errors:
            return self._validation(self._rejected("sequence refused: " + "; ".join(errors), now), errors=errors)
        if not request.load:
            return Validation(sequence=sequence)
        loaded = self._load(sequence, now)
        if not loaded.accepted:
            return self._validation(loaded, sequence, (loaded.message,))
        self._gate.admit(request)
        notes = (self._loaded(f"through {topics.VALIDATE.name}"),) if loaded.state_changed else ()
        return self._validation(replace(loaded, notes=notes), sequence)

    def _validation(self, outputs: Outputs, sequence: Sequence | None = None, errors=()) -> Validation:
        reply = tagged(outputs, topics.VALIDATE.name)
        return Validation(**{field.name: getattr(reply, field.name) for field in fields(Reply)},
                          sequence=sequence, errors=tuple(errors))

    def _admissible(self, read) -> tuple[Sequence | None, list[str]]:
        """The sequence read() gives if it is valid for this system and the planner admits its
        release order for the configured structure; else None and every reason it is refused."""
        try:
            sequence = validated(read(), self.config.known_actuators)
        except SequenceError as error:
            return None, list(error.reasons)
        problems = release_order_problems(sequence.release_groups, self.config.module, self.config.limits)
        return (None, problems) if problems else (sequence, [])

    def _check(self, sequence_yaml: str) -> tuple[Sequence | None, list[str]]:
        """The sequence sent as contents, or the loaded one when none is sent, if admissible; else
        every reason not."""
        if sequence_yaml:
            return self._admissible(lambda: parse_sequence(sequence_yaml, "sequence_yaml"))
        if self.core is None:
            return None, [f"no sequence loaded: {self.refusal}"]
        return self._admissible(lambda: self.sequence)

    def _load(self, sequence: Sequence, now: Now | float) -> Reply:
        """Make an admissible sequence the loaded one (a new core unless it already is); refused
        while a deployment runs."""
        if self.busy(now):
            reason = "valid, not loaded: a deployment is running"
            return as_reply(self._rejected(f"sequence {sequence.id!r} {reason}", now, reason))
        if self.core is not None and self.sequence.checksum == sequence.checksum:
            return Reply()
        return self._open(sequence, now)

    def _open(self, sequence: Sequence, now: Now | float, at_start: bool = False) -> Reply:
        """A new core over the sequence's journal (resuming what the journal shows done); its
        startup events, or refused with the reason (the old core closed either way)."""
        _, stamp = readings(now)
        closed = self.journal is not None
        if closed:
            self.journal.close()
            self.journal = self.core = None
        journal = None
        try:
            self.config.journal_dir.mkdir(parents=True, exist_ok=True)
            journal = Journal.open(self.config.journal_dir / journal_name(sequence), sequence, stamp)
            core = SequencerCore(sequence, journal, now, policy=self.config.policy,
                                 monitor_timeout_s=self.config.monitor_timeout_s,
                                 future_tolerance_s=self.config.future_tolerance_s, liveness=self.config.liveness)
        except (JournalError, SequenceError, OSError, ValueError) as error:
            if journal is not None:
                journal.close()  # releases its lock
            if at_start and isinstance(error, JournalInUse):
                raise ValueError(str(error)) from None
            return replace(self._refused_load(f"sequence {sequence.id!r}: {error}", now, str(error)),
                           state_changed=closed)
        self.sequence, self.journal, self.core = sequence, journal, core
        self.refusal = ""
        return Reply(events=core.startup_events, state_changed=True)

    def close(self) -> None:
        """Release the journal (its lock)."""
        if self.journal is not None:
            self.journal.close()

    def _refused_load(self, reason: str, now: Now | float, message: str) -> Reply:
        """A sequence not loaded: with no core, the reason there is none."""
        if self.core is None:
            self.refusal = reason
        return Reply(events=(self.event(Severity.ERROR, EventCode.INPUT_REJECTED, reason, now),),
                     accepted=False, message=message)

    def _loaded(self, source: str) -> str:
        sequence = self.sequence
        return (f"sequence {sequence.id!r} ({sequence.checksum}) loaded {source}: {len(sequence.steps)} steps; "
                f"journal {self.journal.path}")

    # ------------------------------------------------------------ what is published

    def snapshot(self, now: Now | float) -> SequencerSnapshot | None:
        """The core's snapshot; None without a core (IDLE, for the reason `refusal`)."""
        return None if self.core is None else self.core.snapshot(now)

    def state(self, now: Now | float) -> SequencerState:
        return SequencerState.IDLE if self.core is None else self.core.snapshot(now).state

    def event(self, severity: Severity, code: EventCode, detail: str, now: Now | float,
              actuator_id: str = "") -> SequenceEvent:
        """An event of the sequencer outside the core, at the core's step."""
        snapshot = self.snapshot(now)
        return SequenceEvent(readings(now)[1], severity, code, snapshot.step_index if snapshot else 0,
                             snapshot.step_id if snapshot else "", actuator_id, detail)

    def _rejected(self, reason: str, now: Now | float, message: str | None = None) -> Outputs:
        """A request refused before it changed anything, with its INPUT_REJECTED event."""
        return Outputs(events=(self.event(Severity.WARN, EventCode.INPUT_REJECTED, reason, now),), accepted=False,
                       message=reason if message is None else message)

    def _unloaded(self, what: str) -> Outputs:
        """Refused for want of a core: no event (there is no sequence to tell it of)."""
        return Outputs(accepted=False, message=f"cannot {what}: {self.refusal}")

    def _ended(self, outputs: Outputs, now: Now | float) -> Reply:
        """`outputs` as a Reply, with the goal's outcome if its run has now ended (COMPLETE or ABORTED:
        never without an event)."""
        reply, goal = as_reply(outputs), self._goal
        if goal is None or goal.start_by is not None or not reply.events or self.state(now) not in TERMINAL:
            return reply
        self._goal = None
        outcome = self.outcome(now)
        return replace(reply, outcome=outcome, notes=reply.notes + (
            f"run_deployment ended: success={outcome.success} released={list(outcome.released_sets)} "
            f"{outcome.reason}",))

    # ------------------------------------------------------------ inputs

    def on_ack(self, ack: ActuatorAck, now: Now | float) -> Reply:
        """An actuator's acknowledgement, to the core."""
        outputs = Outputs() if self.core is None else self.core.on_ack(ack, now)
        return self._ended(tagged(outputs, topics.ACTUATOR_ACK.name), now)

    def on_status(self, status: ActuatorStatus, now: Now | float) -> Reply:
        """An actuator's status: heard, unless refused (status_problem, or RELEASED never fired)."""
        reason = self._watch.check_status(status, self.sequence.actuator_sets if self.sequence else None, now,
                                          fired=lambda actuator: self.core is not None and self.core.fired(actuator))
        if reason is not None:
            return tagged(Outputs(events=(self.event(Severity.WARN, EventCode.INPUT_REJECTED, reason, now,
                                                     status.actuator_id),), accepted=False, message=reason),
                          topics.ACTUATOR_STATUS.name)
        self._watch.seen(status.actuator_id, status.stamp_s, now)
        return Reply()

    def on_coil_state(self, coil: CoilState, now: Now | float) -> Reply:
        """The coil mechanism's state, to the core; heard when the core takes it."""
        if self.core is None:
            return Reply()
        outputs = self.core.on_coil_state(coil, now)
        if outputs.accepted:
            self._coil_heard_at = readings(now)[0]
            self._watch.seen(COIL, coil.stamp_s, now)
        return self._ended(tagged(outputs, topics.COIL_STATE.name), now)

    def on_monitor(self, report: DivergenceReport, now: Now | float) -> Reply:
        """The monitor's report, to the core; heard when the core takes it."""
        if self.core is None:
            return Reply()
        outputs = self.core.on_monitor(report, now)
        if outputs.accepted:
            self._monitor_heard_at = readings(now)[0]
        return self._ended(tagged(outputs, topics.DIVERGENCE.name), now)

    def tick(self, now: Now | float, unmatched_topics=()) -> Reply:
        """The node's timer: start or refuse a goal waiting to start (`unmatched_topics`: the
        command topics nothing subscribes to yet), let time pass for the core (its timeouts), then
        tell it what is heard now of the actuators of unreleased sets and, in a coil step, of the
        coil mechanism (SequencerCore.on_liveness: hold, resume or abort)."""
        reply = Reply()
        if self._goal is not None and self._goal.start_by is not None:
            reply = self._try_start(now, unmatched_topics)
        if self.core is not None:
            reply = joined(reply, self.core.tick(now))
            reply = joined(reply, self.core.on_liveness(self._watch.heard(self._watched(now), now), now))
        return self._ended(reply, now)

    def _unreleased_actuators(self, now: Now | float) -> list[str]:
        released = set(self.core.snapshot(now).released_sets)
        return [a for set_id, members in self.sequence.actuator_sets.items() if set_id not in released
                for a in members]

    def _watched(self, now: Now | float) -> list[str]:
        """What must stay heard now: actuators of unreleased sets, and the coil during a coil step."""
        snapshot = self.core.snapshot(now)
        coil_step = snapshot.steps_completed < snapshot.step_count and snapshot.step_kind != RELEASE
        return self._unreleased_actuators(now) + ([COIL] if coil_step else [])

    # ------------------------------------------------------------ operator requests

    def _refusal(self, request: Request, auth_tag, what: str, now: Now | float) -> str | None:
        """Why `request` may not `what` (OperatorGate: the operator's, new and fresh); None when it may."""
        reason = self._gate.check(request, auth_tag, readings(now)[1])
        return None if reason is None else f"cannot {what}: {reason}"

    def _caller(self, request: Request, auth_tag, now: Now | float) -> tuple[bool, str]:
        """Whether the operator sent a hold or abort, and who did, for its events (anyone may)."""
        if not self._gate.enabled:
            return False, "a caller (operator authentication off)"
        reason = self._gate.check(request, auth_tag, readings(now)[1])
        return reason is None, "the operator, authenticated" if reason is None else f"a caller not authenticated ({reason})"

    def _answered(self, outputs: Outputs, name: str, interface: str, now: Now | float) -> Reply:
        """The reply to an operator service; refused for want of a sequence, it is a rejection of
        the request only (no sequencer event)."""
        reply = tagged(outputs, interface)
        if not reply.accepted and not reply.events:
            reply = replace(reply, rejections=((interface, reply.message),))
        return self._ended(reply if not reply.accepted else replace(reply, message=f"{name} done"), now)

    def hold(self, request: OperatorCommandRequest, auth_tag, now: Now | float) -> Reply:
        """Hold (anyone's); who asked is named in the HOLD event."""
        return self._stop(request, auth_tag, now, "hold", topics.HOLD.name)

    def abort(self, request: OperatorCommandRequest, auth_tag, now: Now | float) -> Reply:
        """Abort (anyone's); who asked is named in the ABORTED event."""
        return self._stop(request, auth_tag, now, "abort", topics.ABORT.name)

    def _stop(self, request: OperatorCommandRequest, auth_tag, now: Now | float, name: str, interface: str) -> Reply:
        """Hold or abort: anyone's; who asked is reported, and the operator's counter recorded."""
        authenticated, caller = self._caller(request, auth_tag, now)
        if self.core is None:
            outputs = self._unloaded(name)
        else:
            stop = self.core.hold if name == "hold" else self.core.abort
            outputs = attributed(stop(request.reason, now), caller)
        if outputs.accepted and authenticated:
            self._gate.admit(request)
        return self._answered(outputs, name, interface, now)

    def resume(self, request: OperatorCommandRequest, auth_tag, now: Now | float) -> Reply:
        """Resume (the operator's), refused from HOLD while an actuator or mechanism that must stay
        heard is silent."""
        return self._go_ahead(request, auth_tag, now, "resume", topics.RESUME.name, self._resume)

    def confirm_step(self, request: ConfirmStepRequest, auth_tag, now: Now | float) -> Reply:
        """Step mode: let the step awaiting confirmation run (the operator's)."""
        return self._go_ahead(request, auth_tag, now, "confirm", topics.CONFIRM_STEP.name, lambda now: (
            self._unloaded("confirm") if self.core is None else self.core.confirm_step(request.step_index, now)))

    def _go_ahead(self, request: Request, auth_tag, now: Now | float, name: str, interface: str, action) -> Reply:
        """Resume or confirm: the operator's only; their counter recorded once it is done."""
        refusal = self._refusal(request, auth_tag, name, now)
        if refusal is not None:
            return self._answered(self._rejected(refusal, now), name, interface, now)
        outputs = action(now)
        if outputs.accepted:
            self._gate.admit(request)
        return self._answered(outputs, name, interface, now)

    def _resume(self, now: Now | float) -> Outputs:
        if self.core is None:
            return self._unloaded("resume")
        silent = self._watch.silent(self._watched(now), now)
        if silent and self.core.snapshot(now).state is SequencerState.HOLD:
            return self._rejected(f"cannot resume: actuator status lost: {describe_silent(silent)}", now)
        return self.core.resume(now)

    # ------------------------------------------------------------ the deployment goal

    def busy(self, now: Now | float) -> bool:
        """Whether a deployment runs (a goal, or a core in an active state)."""
        return self._goal is not None or self.state(now) in ACTIVE

    def begin_goal(self, goal: RunDeploymentGoal, auth_tag, now: Now | float, unmatched_topics=()) -> Reply:
        """Take a deployment goal: one at a time, the operator's, with a core that can start it
        (after an abort, a new one over the same journal). It starts at once when nothing is
        missing for it (`tick`, preflight_problems), else from the ticks. Not accepted: refused,
        its result in `outcome`."""
        if self._goal is not None:
            return self._refused_goal(Reply(), "a deployment is already running (one goal at a time)", now)
        refusal = self._refusal(goal, auth_tag, "start a deployment", now)
        if refusal is not None:
            return self._refused_goal(Reply(), refusal, now)
        prepared = tagged(self._prepare(goal.sequence_checksum, now), topics.RUN_DEPLOYMENT.name)
        if not prepared.accepted:
            return self._refused_goal(prepared, prepared.message, now)
        self._goal = _Goal(goal, readings(now)[0] + self.config.start_timeout_s)
        return self._ended(joined(prepared, self._try_start(now, unmatched_topics)), now)

    def cancel_goal(self, now: Now | float) -> Reply:
        """The goal's cancel (anyone's): a goal not started is refused, a run not ended aborted."""
        goal = self._goal
        if goal is not None and goal.start_by is not None:
            self._goal = None
            return self._refused_goal(Reply(), "cancelled before the deployment started", now)
        if goal is None or self.core is None or self.state(now) in TERMINAL:
            return Reply()
        return self._ended(attributed(self.core.abort("run_deployment goal cancelled", now), CANCELLER), now)

    def _refused_goal(self, outputs: Outputs, reason: str, now: Now | float) -> Reply:
        """`outputs`, then the refusal of a goal, which gets the outcome as of now."""
        detail = f"run_deployment refused: {reason}"
        refused = Reply(events=(self.event(Severity.WARN, EventCode.INPUT_REJECTED, detail, now),), accepted=False,
                        message=reason, rejections=((topics.RUN_DEPLOYMENT.name, detail),),
                        outcome=self.outcome(now, reason))
        return joined(outputs, refused)

    def _prepare(self, sequence_checksum: str, now: Now | float) -> Reply:
        """Get a core that can start the goal's sequence (`sequence_checksum`, "" = the loaded one):
        after an abort, a new one over the same journal; refused with the reason."""
        if self.core is None:
            return Reply(accepted=False, message=self.refusal)
        if sequence_checksum and sequence_checksum != self.sequence.checksum:
            return Reply(accepted=False, message=f"the goal names sequence {sequence_checksum}, but the loaded "
                                                 f"one is {self.sequence.id!r} ({self.sequence.checksum})")
        reply = Reply()
        snapshot = self.core.snapshot(now)
        if snapshot.state is SequencerState.ABORTED:
            # A core is final after an abort; a new one over the same journal goes on from it.
            reply = self._open(self.sequence, now)
            if not reply.accepted:
                return reply
            snapshot = self.core.snapshot(now)
        if snapshot.state is SequencerState.COMPLETE:
            reason = f"sequence {snapshot.sequence_id!r} is already complete (journal {self.journal.path})"
        elif snapshot.state is not SequencerState.READY:
            reason = f"cannot start in state {snapshot.state.name}" + (f": {snapshot.reason}" if snapshot.reason else "")
        else:
            return reply
        return replace(reply, accepted=False, message=reason)

    def _try_start(self, now: Now | float, unmatched_topics) -> Reply:
        """Start the waiting goal once nothing is missing for it, or refuse it once its
        start_timeout_s has passed or the core refuses to start."""
        goal = self._goal
        problems = self.preflight_problems(now, unmatched_topics)
        if problems and readings(now)[0] < goal.start_by:
            return Reply()
        if problems:
            self._goal = None
            return self._refused_goal(Reply(), f"not started after waiting {self.config.start_timeout_s:g} s: "
                                      + "; ".join(problems), now)
        step_mode = bool(goal.request.step_mode)
        outputs = self.core.start(now, step_mode=step_mode)
        if not outputs.accepted:
            self._goal = None
            reason = self.core.snapshot(now).reason
            return self._refused_goal(outputs, outputs.message + (f" ({reason})" if reason else ""), now)
        self._gate.admit(goal.request)
        goal.start_by = None
        return replace(as_reply(outputs), notes=(
            f"run_deployment: {self.sequence.id} started{' in step mode' if step_mode else ''}",))

    def preflight_problems(self, now: Now | float, unmatched_topics=()) -> list[str]:
        """What must be heard before a deployment starts: every actuator of an unreleased set, the
        coil mechanism, a reader on each command topic (`unmatched_topics`: those without one),
        and a monitor report a start would not be held on at once (start_problem)."""
        steady, _ = readings(now)
        timeout = self.config.monitor_timeout_s
        problems = []
        silent = self._watch.silent(self._unreleased_actuators(now), now) if self.core is not None else {}
        if silent:
            problems.append(f"actuators not reporting status: {describe_silent(silent)}")
        if self._coil_heard_at is None or steady - self._coil_heard_at > timeout:
            problems.append("no coil mechanism state")
        problems += [f"nothing subscribed to {topic} yet" for topic in unmatched_topics]
        if self._monitor_heard_at is None or steady - self._monitor_heard_at > timeout:
            problems.append("no monitor report")
        elif self.core is not None and (held := self.core.start_problem(now)):
            problems.append(held)
        return problems

    def outcome(self, now: Now | float, reason: str = "") -> RunOutcome:
        """The goal's result as of now; `reason`: why it was refused or did not start."""
        snapshot = self.snapshot(now)
        if snapshot is None:
            return RunOutcome(False, SequencerState.IDLE, 0, (), reason)
        success = snapshot.state is SequencerState.COMPLETE and not reason
        if not reason and not success:
            reason = snapshot.reason or f"ended in state {snapshot.state.name}"
        return RunOutcome(success, snapshot.state, int(snapshot.steps_completed), tuple(snapshot.released_sets),
                          reason)
