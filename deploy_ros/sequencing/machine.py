"""The sequencer's pure core: an event-driven state machine that runs one validated sequence.

Every input is a method call carrying `now` (the core never reads a clock, sleeps or starts a
thread) and returns Outputs: the commands to send, in order, and the events to publish. The node
shell translates messages to and from the dataclasses of `model.messages` and calls `tick(now)`
periodically so that timeouts fire.

The core composes parts of one concern each: the release rounds (`rounds`: who was sent, armed,
fired and released), the coil mechanism's state (`coil_step`), the monitor interlock
(`interlock`), the restore from the journal (`restore`); it changes its state, and what its step
awaits with that wait's deadline, only along the two tables of `transitions`.

Time (deploy_ros.model.timebase): `now` is a `Now` of two readings, or one float
used as both. The steady reading, which must never decrease, runs everything the core measures
itself: ack and settle deadlines, the monitor's silence (time since its last accepted report),
elapsed times. The stamp reading (the ROS clock) is what commands, events and journal records
are stamped with and what every received stamp is judged against (future, stale, out of
order). So a step of the ROS clock, either way, changes no deadline; it makes the other nodes'
stamps look future or stale to this core, which refuses them: the monitor goes silent (STALE),
the actuators' acks do not count (ack timeout), and this core never fires on such a view. Its
own commands, stamped on the stepped clock, are refused by the actuators as future or expired.

Safety rules, enforced by the structure of the code:
- ARM/FIRE go out only from `_issue_step_commands`/`_fire_armed`, only for the current step, whose
  index only grows; a FIRE goes only to an actuator this core never fired and no record shows
  released (ReleaseRounds.command).
- No ARM or FIRE unless the newest monitor report is fresh and neither STALE nor FATAL; otherwise
  the core holds, saying why.
- Every command is journaled before it is handed out and every acknowledgement after it arrives.
- HOLD DISARMs what is armed and not fired and STOPs a moving coil; FIREs already out still count
  and their ack timeout still runs; the settle timeout is suspended and resume opens a fresh
  window; resume re-sends what the hold made safe (new ARM tokens, a new coil command).
- Lost liveness (a STALE or silent monitor, a silent actuator or coil, an ARM or coil command
  unanswered: LivenessHold) holds; such a hold resumes by itself once everything is heard
  again, and a step held so for longer than the liveness policy's hold timeout aborts. A FIRE
  unanswered aborts: whether its hairpin went out is not known, and no hold undoes a FIRE.
- ABORTED is final for a core: it disarms what is armed, stops the coil, and never fires again.
  To go on after an abort (or a crash), build a new core from the validated sequence and the same
  journal: it resumes at the first incomplete step without firing a released set again, or starts
  in SAFE_HOLD when the journal shows a FIRE with no acknowledgement (see `resume`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from deploy_ros.model.messages import (
    AckResult, ActuatorAck, CoilAction, CoilCommand, CoilState, CoilStatus, DivergenceLevel, DivergenceReport, EventCode,
    ReleaseAction, RELEASED_RESULTS, ReleaseCommand, SequenceEvent, SequencerSnapshot, SequencerState, Severity,
    Stage)
from deploy_ros.model.timebase import Now, readings, steady_of
from deploy_ros.model.validation import is_finite_number
from deploy_ros.sequencing.checks import Rejected, is_integer, require
from deploy_ros.sequencing.coil_step import COIL_TARGET, CoilTracker, coil_command
from deploy_ros.sequencing.interlock import MonitorInterlock
from deploy_ros.sequencing.journal import Journal, JournalError
from deploy_ros.sequencing.liveness import COIL, Heard, describe_silent
from deploy_ros.sequencing.policy import LivenessPolicy, Reaction, ReactionPolicy
from deploy_ros.sequencing.restore import restore
from deploy_ros.sequencing.rounds import ReleaseRounds
from deploy_ros.sequencing.sequence import RELEASE, UNCOIL, Sequence, SequenceError, Step, validate
from deploy_ros.sequencing.transitions import STAGE_OF, Deadline, StepAwaits, step_transition, transition

ACTIVE = (SequencerState.RUNNING, SequencerState.AWAITING_CONFIRM, SequencerState.HOLD)
MAX_REASON_CHARS = 500
"""Longest operator hold/abort reason accepted (it is journaled)."""


@dataclass(frozen=True)
class Outputs:
    """What one input produced: commands to send in this order, events to publish, and the verdict."""

    commands: tuple[ReleaseCommand | CoilCommand, ...] = ()
    events: tuple[SequenceEvent, ...] = ()
    accepted: bool = True
    message: str = ""


@dataclass(frozen=True)
class LivenessHold:
    """A hold for lost liveness: since when (steady), and the sources (actuator ids, COIL) that must
    be heard after that before it may end: those whose acknowledgement did not come."""

    since: float
    awaiting: frozenset[str] = frozenset()


def _check_reason(reason: object) -> None:
    """Refuse an operator reason that is not a string or too long to journal."""
    require(isinstance(reason, str), f"reason must be a string, not {reason!r}")
    require(len(reason) <= MAX_REASON_CHARS, f"reason of {len(reason)} characters is longer than {MAX_REASON_CHARS}")


class SequencerCore:
    """Runs one validated sequence; see the module docstring for the rules it keeps."""

    def __init__(self, sequence: Sequence, journal: Journal, now: Now | float, *,
                 policy: ReactionPolicy = ReactionPolicy(), monitor_timeout_s: float = 1.0,
                 future_tolerance_s: float = 0.5, liveness: LivenessPolicy = LivenessPolicy()):
        """Validate the sequence (SequenceError) and restore progress from the journal (JournalError).

        Inputs stamped more than `future_tolerance_s` ahead of `now`, monitor reports and coil
        states older than `monitor_timeout_s`, and any not newer than the last accepted are refused.
        `startup_events` tells what was restored; the state is READY, SAFE_HOLD or COMPLETE.
        """
        errors = validate(sequence)
        if errors:
            raise SequenceError(errors)
        if not (is_finite_number(monitor_timeout_s) and monitor_timeout_s > 0):
            raise ValueError(f"monitor_timeout_s must be a positive finite number, not {monitor_timeout_s!r}")
        if not (is_finite_number(future_tolerance_s) and future_tolerance_s >= 0):
            raise ValueError(f"future_tolerance_s must be a finite number >= 0, not {future_tolerance_s!r}")
        steady, stamp = readings(now)
        if not all(is_finite_number(t) for t in (steady, stamp)):
            raise ValueError(f"now must be a finite number, not {now!r}")
        history = journal.state
        if history.sequence_checksum != sequence.checksum:
            raise JournalError(f"journal {journal.path} is of sequence {history.sequence_checksum}, "
                               f"not {sequence.checksum}")
        restored = restore(sequence, history, journal.path)
        self._sequence, self._journal, self._policy, self._liveness = sequence, journal, policy, liveness
        self._monitor_timeout_s = float(monitor_timeout_s)
        self._future_tolerance_s = float(future_tolerance_s)
        self._now = float(steady)  # the steady reading: deadlines and durations
        self._stamp = float(stamp)  # the ROS clock: stamps out, and what stamps in are judged against
        self._state, self._reason = SequencerState.IDLE, ""  # until the journal opens it
        self._step_mode = False
        self._cursor, self._awaits, self._deadline = 0, StepAwaits.BEGIN, None  # changed by _await only
        self._run_started_at = self._step_started_at = self._stopped_at = None
        self._next_command_id = history.last_command_id + 1
        self._rounds = ReleaseRounds(history)
        self._released_sets: list[str] = list(history.released_sets)
        self._coil = CoilTracker(max((step.rate_rad_s for step in sequence.steps if step.kind == UNCOIL),
                                     default=0.0))
        self._coil_command_id: int | None = None
        self._interlock = MonitorInterlock(self._monitor_timeout_s)
        self._liveness_hold: LivenessHold | None = None
        self._live_since: float | None = None  # steady: everything heard again, while held for liveness
        self._held_in_step_s = 0.0  # held for lost liveness in the current step, ended holds
        self._lost_reported: frozenset[str] = frozenset()  # silent sources already reacted to
        self._journal_broken = False
        self._commands_out: list = []
        self._events_out: list[SequenceEvent] = []
        self._open(restored)
        self.startup_events = tuple(self._events_out)

    # ----------------------------------------------------------------- inputs

    def start(self, now: Now | float, step_mode: bool = False) -> Outputs:
        """Run the sequence from READY; with step_mode an operator confirms every step first."""
        def check():
            require(isinstance(step_mode, bool), f"step_mode must be a bool, not {step_mode!r}")
            require(self._state is SequencerState.READY, f"cannot start in state {self._state.name}")

        def apply():
            self._step_mode = step_mode
            self._run_started_at = self._now
            self._transition("start", SequencerState.RUNNING)
            self._enter_step()
        return self._handle(now, check, apply)

    def confirm_step(self, step_index: int, now: Now | float) -> Outputs:
        """Step mode: let the step awaiting confirmation run; the index must be that step's."""
        def check():
            require(self._state is SequencerState.AWAITING_CONFIRM,
                    f"no step awaits confirmation in state {self._state.name}")
            require(is_integer(step_index) and step_index == self._cursor,
                    f"step {step_index!r} confirmed, but step {self._cursor} awaits confirmation")

        def apply():
            self._transition("confirm", SequencerState.RUNNING)
            self._event(Severity.INFO, EventCode.CONFIRMED, "operator confirmed the step")
            self._begin_step()
        return self._handle(now, check, apply)

    def on_ack(self, ack: ActuatorAck, now: Now | float) -> Outputs:
        """An actuator's acknowledgement of one of this core's release commands."""
        return self._handle(now, lambda: self._rounds.check_ack(ack, self._stamp, self._future_tolerance_s),
                            lambda: self._apply_ack(ack))

    def on_coil_state(self, coil: CoilState, now: Now | float) -> Outputs:
        """The coil mechanism's periodic state."""
        return self._handle(now, lambda: self._coil.check(coil, self._stamp, self._future_tolerance_s,
                                                          self._monitor_timeout_s),
                            lambda: self._apply_coil_state(coil))

    def on_monitor(self, report: DivergenceReport, now: Now | float) -> Outputs:
        """The monitor's verdict (also its heartbeat)."""
        return self._handle(now, lambda: self._interlock.check(report, self._stamp, self._future_tolerance_s),
                            lambda: self._apply_report(report))

    def tick(self, now: Now | float) -> Outputs:
        """Let time pass: ack and settle timeouts, a silent monitor."""
        return self._handle(now, lambda: None, lambda: None)

    def on_liveness(self, heard: Heard, now: Now | float) -> Outputs:
        """What is heard now of the actuators and the mechanism the sequencer watches (the
        supervisor's LivenessWatch, every tick): a source going silent while active holds or aborts
        (policy.actuator_lost), once per change; a hold for lost liveness resumes by itself once
        everything has been heard again for liveness.resume_after_s, and is aborted once the step
        has been held so for longer than liveness.hold_timeout_s."""
        return self._handle(now, lambda: None, lambda: self._apply_liveness(heard))

    def hold(self, reason: str, now: Now | float) -> Outputs:
        """Operator hold: pause, making armed actuators and a moving coil safe; resume goes on."""
        def check():
            _check_reason(reason)
            require(self._state in (SequencerState.RUNNING, SequencerState.AWAITING_CONFIRM),
                    f"cannot hold in state {self._state.name}")
        return self._handle(now, check, lambda: self._hold(f"operator: {reason or 'hold'}"))

    def resume(self, now: Now | float) -> Outputs:
        """Go on from HOLD where it was; or, from SAFE_HOLD, accept the operator's decision.

        SAFE_HOLD means the journal shows a FIRE with no acknowledgement. The operator first checks
        those actuators' status (ActuatorStatus); resuming then returns to READY, and the next start
        ARMs and FIREs again only the actuators of the interrupted step not known released: a
        hairpin that did release answers ALREADY_RELEASED and does nothing (actuators are
        idempotent). To give up instead, abort.
        """
        def check():
            require(self._state in (SequencerState.HOLD, SequencerState.SAFE_HOLD),
                    f"cannot resume in state {self._state.name}")
            if self._state is SequencerState.HOLD:
                refusal = self._resume_refusal()
                require(not refusal, f"cannot resume: {refusal}")
        return self._handle(now, check, self._resume)

    def abort(self, reason: str, now: Now | float) -> Outputs:
        """Operator abort: safe state, final for this core."""
        def check():
            _check_reason(reason)
            require(self._state not in (SequencerState.COMPLETE, SequencerState.ABORTED),
                    f"cannot abort in state {self._state.name}")
        return self._handle(now, check, lambda: self._abort(f"operator: {reason or 'abort'}"))

    def fired(self, actuator_id: str) -> bool:
        """Whether this sequence ever FIREd the actuator (this core or, by the journal, an earlier
        life) or counted it released: only then may it plausibly report its hairpin out."""
        return self._rounds.fired(actuator_id)

    def snapshot(self, now: Now | float) -> SequencerSnapshot:
        """The state to publish as SequenceState (and RunDeployment feedback/result): stamped
        with the stamp reading, elapsed times on the steady one."""
        steady, stamp = readings(now)
        steps = self._sequence.steps
        step = steps[min(self._cursor, len(steps) - 1)]
        clock = self._stopped_at if self._stopped_at is not None else steady
        return SequencerSnapshot(
            stamp_s=stamp, state=self._state,
            stage=Stage.DONE if self._state is SequencerState.COMPLETE else STAGE_OF[self._awaits],
            sequence_id=self._sequence.id, sequence_checksum=self._sequence.checksum,
            step_index=step.index, step_count=len(steps), step_id=step.id, step_kind=step.kind,
            step_mode=self._step_mode, released_sets=tuple(self._released_sets),
            step_elapsed_s=clock - self._step_started_at if self._step_started_at is not None else 0.0,
            reason=self._reason,
            elapsed_s=clock - self._run_started_at if self._run_started_at is not None else 0.0,
            steps_completed=self._cursor)

    def start_problem(self, now: Now | float) -> str:
        """Why a start at `now` would be held at once ("" when it would not); changes nothing. A
        start waits for "" as for every node to be heard: a monitor verdict an ARM could go out
        on, about the step the sequence begins at. (A monitor that has not seen measurements yet
        is STALE; after a restart, the predictor and monitor judge the previous sequencer's step
        until they hear this one, and the plant moving on would look FATAL to them.)"""
        step = self._sequence.steps[min(self._cursor, len(self._sequence.steps) - 1)]
        return self._interlock.start_problem(max(self._now, steady_of(now)), self._run_started_at, step.index)

    # ------------------------------------------------------- input plumbing

    def _handle(self, now: Now | float, check, apply) -> Outputs:
        """Validate time, let deadlines pass, then check (may refuse, changing nothing) and apply.
        The steady reading may not go back; the stamp reading may (a step of the ROS clock)."""
        self._commands_out, self._events_out = [], []
        steady, stamp = readings(now)
        try:
            require(all(is_finite_number(t) for t in (steady, stamp)),
                    f"time {now!r} is not a finite number")
            require(steady >= self._now, f"time {steady} is before the previous input's {self._now}: "
                                         f"the core needs a monotonic (steady) clock")
        except Rejected as rejection:
            return self._rejected(rejection)
        self._now, self._stamp = float(steady), float(stamp)
        try:
            self._check_deadlines()
            try:
                check()
            except Rejected as rejection:
                return self._rejected(rejection)
            apply()
        except JournalError as error:
            self._journal_failed(error)
        return Outputs(tuple(self._commands_out), tuple(self._events_out))

    def _rejected(self, rejection: Rejected) -> Outputs:
        """Outputs of a refused input: what time already did, plus an INPUT_REJECTED event."""
        self._event(Severity.WARN, EventCode.INPUT_REJECTED, str(rejection))
        return Outputs(tuple(self._commands_out), tuple(self._events_out), accepted=False, message=str(rejection))

    def _event(self, severity: Severity, code: EventCode, detail: str, actuator_id: str = "") -> None:
        step = self._sequence.steps[min(self._cursor, len(self._sequence.steps) - 1)]
        self._events_out.append(SequenceEvent(self._stamp, severity, code, step.index, step.id, actuator_id, detail))

    def _record(self, record_type: str, **fields) -> None:
        """Journal a record durably; after a journal failure records are skipped (the core is ABORTED)."""
        if self._journal_broken:
            return
        try:
            self._journal.append(record_type, self._stamp, **fields)
        except JournalError:
            self._journal_broken = True
            raise

    def _journal_failed(self, error: JournalError) -> None:
        """A journal write failed: nothing more may fire, so abort (DISARM and STOP still go out)."""
        self._event(Severity.ERROR, EventCode.JOURNAL_FAILED, str(error))
        if self._state is not SequencerState.ABORTED:
            self._abort(f"journal write failed: {error}")

    def _transition(self, trigger: str, target: SequencerState) -> None:
        """The one place the state changes: only along a row of TRANSITIONS (else TransitionError)."""
        self._state = transition(self._state, trigger, target)

    def _await(self, trigger: str, target: StepAwaits) -> None:
        """The one place what the step awaits changes, and its deadline: only along a row of
        STEP_TRANSITIONS (else TransitionError), which sets the deadline."""
        deadline = step_transition(self._awaits, trigger, target).deadline
        if deadline is Deadline.ACK:
            self._deadline = self._now + self._step.ack_timeout_s
        elif deadline is Deadline.SETTLE and self._state is SequencerState.RUNNING:
            self._deadline = self._now + self._step.settle_timeout_s
        elif deadline is not Deadline.KEPT:
            self._deadline = None
        self._awaits = target

    @property
    def _step(self) -> Step:
        return self._sequence.steps[self._cursor]

    def _open(self, restored) -> None:
        """Take over what the journal shows done (restore): IDLE to READY, SAFE_HOLD or COMPLETE."""
        if restored.torn_tail:
            self._event(Severity.WARN, EventCode.JOURNAL_TORN_TAIL, restored.torn_tail)
        self._cursor = restored.cursor
        for severity, code, detail in restored.notes:
            self._event(severity, code, detail)
        self._transition("open", restored.state)
        self._reason = restored.reason
        if restored.state is SequencerState.COMPLETE:
            self._stopped_at = self._now

    # ------------------------------------------------------------- steps

    def _enter_step(self) -> None:
        """Go to the step at the cursor: complete, await confirmation (step mode) or begin it."""
        if self._cursor == len(self._sequence.steps):
            self._complete()
        elif self._step_mode:
            self._await("await_confirm", StepAwaits.CONFIRMATION)
            self._transition("await_confirm", SequencerState.AWAITING_CONFIRM)
            self._event(Severity.INFO, EventCode.AWAITING_CONFIRM, f"confirm step {self._cursor} to run it")
        else:
            self._begin_step()

    def _begin_step(self) -> None:
        step = self._step
        self._record("STEP_STARTED", step_index=step.index, step_id=step.id)
        self._step_started_at = self._now
        self._held_in_step_s = 0.0
        self._event(Severity.INFO, EventCode.STEP_STARTED, f"{step.kind} step {step.id!r}")
        self._issue_step_commands()

    def _issue_step_commands(self) -> None:
        """Send the current step's first commands (on begin, and on resume after a hold made it safe)."""
        step = self._step
        if step.kind != RELEASE:
            self._coil_command_id = self._send_coil(CoilAction.UNCOIL if step.kind == UNCOIL
                                                    else CoilAction.TENSION_CORDS)
            self._await("command_coil", StepAwaits.COIL_ACCEPTANCE)
            return
        self._note_set_released(step.set_id, step.index)
        members = self._sequence.actuator_sets[step.set_id]
        if not self._rounds.arm_targets(members):
            self._start_settling("nothing_to_arm")
            return
        problem = self._interlock.problem(self._now, self._run_started_at)
        if problem:
            self._await("interlock", StepAwaits.RESUME)
            self._hold(f"not arming {step.set_id}: {problem}", self._monitor_liveness_hold())
            return
        targets = self._rounds.arm_targets(members)
        self._rounds.begin_arming(targets)
        self._await("arm", StepAwaits.ARM_ACKS)
        for actuator in targets:
            self._send_release(actuator, ReleaseAction.ARM)

    def _fire_armed(self) -> None:
        """Every target answered its ARM: FIRE those armed and not reported out, unless the interlock says no."""
        targets = self._rounds.fire_targets(self._sequence.actuator_sets[self._step.set_id])
        if not targets:
            self._start_settling("nothing_to_fire")
            return
        problem = self._interlock.problem(self._now, self._run_started_at)
        if problem:
            self._hold(f"not firing {self._step.set_id}: {problem}", self._monitor_liveness_hold())
            return
        self._rounds.begin_firing()
        self._await("fire", StepAwaits.FIRE_ACKS)
        for actuator in targets:
            self._send_release(actuator, ReleaseAction.FIRE)

    def _send_release(self, actuator: str, action: ReleaseAction) -> None:
        """Journal, then hand out, one release command of the current step."""
        step = self._step
        command = self._rounds.command(step, actuator, action, self._next_command_id, self._stamp)
        self._record(f"{action.name}_SENT", step_index=step.index, set_id=step.set_id, actuator_id=actuator,
                     command_id=command.command_id)
        self._next_command_id += 1
        self._rounds.sent(command)
        self._commands_out.append(command)
        self._event(Severity.INFO, EventCode[f"{action.name}_SENT"], f"command {command.command_id}", actuator)

    def _send_coil(self, action: CoilAction) -> int:
        """Journal, then hand out, one coil command; returns its command id."""
        step = self._step
        command = coil_command(step, action, self._next_command_id, self._stamp)
        self._record("COIL_SENT", step_index=step.index, action=int(action), command_id=command.command_id)
        self._next_command_id += 1
        self._commands_out.append(command)
        self._event(Severity.INFO, EventCode.COIL_COMMAND_SENT, f"{action.name} command {command.command_id}")
        return command.command_id

    def _note_set_released(self, set_id: str, step_index: int) -> None:
        """Record a set as released once every one of its actuators has acknowledged its release."""
        if set_id not in self._released_sets and self._rounds.all_released(self._sequence.actuator_sets[set_id]):
            self._record("SET_RELEASED", step_index=step_index, set_id=set_id)
            self._released_sets.append(set_id)
            self._event(Severity.INFO, EventCode.SET_RELEASED, f"set {set_id} released")

    def _start_settling(self, trigger: str) -> None:
        """Await the step's end configuration; held, the settle window opens on resume."""
        self._await(trigger, StepAwaits.SETTLED)
        if self._state is SequencerState.RUNNING:
            self._check_settled()

    def _check_settled(self) -> None:
        """A release step is done when a fresh report made during it says the step has settled."""
        if self._interlock.settled(self._cursor, self._step_started_at, self._now, self._run_started_at):
            self._finish_step()

    def _finish_step(self) -> None:
        step = self._step
        self._record("STEP_DONE", step_index=step.index, step_id=step.id)
        self._event(Severity.INFO, EventCode.SETTLED, f"step {step.id!r} done")
        self._cursor += 1
        self._await("finish", StepAwaits.BEGIN)
        self._coil_command_id = None
        self._rounds.end_step()
        self._enter_step()

    def _complete(self) -> None:
        self._record("COMPLETE")
        self._transition("complete", SequencerState.COMPLETE)
        self._stopped_at = self._now
        self._event(Severity.INFO, EventCode.COMPLETE, f"released sets: {', '.join(self._released_sets)}")

    # ------------------------------------------------------ acknowledgements

    def _apply_ack(self, ack: ActuatorAck) -> None:
        command = self._rounds.acknowledged(ack)
        result = AckResult(ack.result)
        self._record("ACK", step_index=command.step_index, actuator_id=ack.actuator_id, command_id=ack.command_id,
                     action=int(command.action), result=int(result), reason=ack.reason)
        failed = result in (AckResult.REJECTED, AckResult.FAILED)
        self._event(Severity.ERROR if failed else Severity.INFO, EventCode.NACK if failed else EventCode.ACK,
                    f"{command.action.name} command {ack.command_id}: {result.name}"
                    + (f" ({ack.reason})" if ack.reason else ""), ack.actuator_id)
        if result in RELEASED_RESULTS:
            self._accept_release(ack.actuator_id, command, result)
        if not (self._state in ACTIVE and self._rounds.in_round(ack.actuator_id, ack.command_id)):
            if failed and command.action is ReleaseAction.DISARM:
                self._event(Severity.WARN, EventCode.NACK, "DISARM not done: the actuator stays armed until "
                            "its arm window expires", ack.actuator_id)
            return
        if failed:
            self._abort(f"{ack.actuator_id} answered {command.action.name} with {result.name}"
                        + (f": {ack.reason}" if ack.reason else ""))
            return
        self._rounds.answered(ack.actuator_id, armed=result is AckResult.ACCEPTED)
        if self._rounds.round_done:
            self._fire_armed() if self._awaits is StepAwaits.ARM_ACKS else self._start_settling("released")

    def _accept_release(self, actuator: str, command: ReleaseCommand, result: AckResult) -> None:
        """An actuator reports its hairpin out: count it released; say so when we never fired it."""
        if result is AckResult.ALREADY_RELEASED and self._rounds.unexpected_release(actuator):
            self._event(Severity.WARN, EventCode.UNEXPECTED_RELEASE,
                        f"answered {command.action.name} with ALREADY_RELEASED though it was never fired; "
                        f"counted as released", actuator)
        self._rounds.released.add(actuator)
        self._note_set_released(command.set_id, command.step_index)

    # ---------------------------------------------------------------- coil

    def _apply_coil_state(self, coil: CoilState) -> None:
        self._coil.accept(coil)
        if self._state not in ACTIVE:
            return
        if coil.state == CoilStatus.JAMMED:
            self._event(Severity.ERROR, EventCode.COIL_JAMMED, coil.fault or "coil mechanism jammed")
            self._abort(f"coil jammed: {coil.fault or 'no detail'}")
            return
        pending = self._coil_command_id
        if pending is None or self._step.kind == RELEASE:
            return
        if self._awaits is StepAwaits.COIL_ACCEPTANCE:
            if coil.last_rejected_command_id == pending:
                self._event(Severity.ERROR, EventCode.NACK, f"coil rejected command {pending}: {coil.fault}")
                self._abort(f"coil mechanism rejected command {pending}")
                return
            if coil.last_command_id != pending:
                return
            self._event(Severity.INFO, EventCode.ACK, f"coil accepted command {pending}")
            self._await("coil_accepted", StepAwaits.SETTLED)
        if coil.last_command_id == pending and coil.state == COIL_TARGET[self._step.kind]:
            self._finish_step()

    # -------------------------------------------------------------- monitor

    def _apply_report(self, report: DivergenceReport) -> None:
        self._interlock.accept(report, self._now)
        self._react_to_monitor()
        if (self._state is SequencerState.RUNNING and self._awaits is StepAwaits.SETTLED
                and self._step.kind == RELEASE):
            self._check_settled()

    def _react_to_monitor(self) -> None:
        """Apply the policy to the monitor's verdict; events only when the verdict changes."""
        changed = self._interlock.changed(self._now, self._run_started_at)
        if changed is not None:
            code = EventCode.MONITOR_STALE if changed is DivergenceLevel.STALE else EventCode.DIVERGENCE
            self._event(Severity.INFO if changed is DivergenceLevel.OK else Severity.WARN, code,
                        self._interlock.description(self._now))
        condition = self._interlock.condition(self._now, self._run_started_at)
        if condition is DivergenceLevel.STALE:
            self._live_since = None  # not heard without a break
        if condition is DivergenceLevel.OK or self._state not in ACTIVE:
            return
        reaction = self._policy.to_verdict(condition)
        description = self._interlock.description(self._now)
        if reaction is Reaction.ABORT:
            self._abort(description)
        elif reaction is Reaction.HOLD and self._state is not SequencerState.HOLD:
            self._hold(description, self._monitor_liveness_hold())
        elif reaction is Reaction.HOLD and self._liveness_hold is not None and condition is not DivergenceLevel.STALE:
            # A divergence while held for lost liveness: the hold is now the verdict's, which a person resumes.
            self._end_liveness_hold()
            self._reason = f"{description} (while held for lost liveness)"
            self._record("HOLD", step_index=min(self._cursor, len(self._sequence.steps) - 1), reason=self._reason)
            self._event(Severity.WARN, EventCode.HOLD, self._reason)

    def _monitor_liveness_hold(self) -> LivenessHold | None:
        """A hold for the monitor's verdict as it is now: for lost liveness when it is STALE (silent,
        or its measurements old), else (WARN, FATAL) a hold a person resumes."""
        stale = self._interlock.condition(self._now, self._run_started_at) is DivergenceLevel.STALE
        return LivenessHold(self._now) if stale else None

    # --------------------------------------------------------------- time

    def _check_deadlines(self) -> None:
        """Ack timeout (abort), settle timeout (policy) and a silent monitor (policy), as of now."""
        if self._state not in ACTIVE:
            return
        if self._deadline is not None and self._now > self._deadline:
            step = self._step
            if self._awaits is StepAwaits.SETTLED:
                self._event(Severity.ERROR, EventCode.SETTLE_TIMEOUT, f"not settled within {step.settle_timeout_s:g} s")
                reason = f"step {step.id!r} did not settle within {step.settle_timeout_s:g} s"
                self._abort(reason) if self._policy.settle_timeout is Reaction.ABORT else self._hold(reason)
            else:
                silent = self._rounds.waiting if self._step.kind == RELEASE else [COIL]
                waiting = ", ".join(silent) if self._step.kind == RELEASE else "coil mechanism"
                self._event(Severity.ERROR, EventCode.ACK_TIMEOUT, f"no acknowledgement within "
                            f"{step.ack_timeout_s:g} s from {waiting}")
                reason = f"{self._awaits.value}: no acknowledgement within {step.ack_timeout_s:g} s from {waiting}"
                if self._awaits is StepAwaits.FIRE_ACKS:
                    self._abort(reason)
                else:  # an ARM or a coil command, which the hold undoes (DISARM and the arm window, STOP)
                    self._hold(reason, LivenessHold(self._now, frozenset(silent)))
        if self._state in ACTIVE:
            self._react_to_monitor()

    # ------------------------------------------------- hold, resume, abort

    def _hold(self, reason: str, liveness: LivenessHold | None = None) -> None:
        """Pause: DISARM what is armed and not fired, STOP a moving coil; FIRE acks still count. With
        `liveness`, a hold for lost liveness (on_liveness ends it), else one a person resumes."""
        self._liveness_hold, self._live_since = liveness, None
        self._record("HOLD", step_index=min(self._cursor, len(self._sequence.steps) - 1), reason=reason)
        self._transition("hold", SequencerState.HOLD)
        self._reason = reason
        self._event(Severity.WARN, EventCode.HOLD, reason)
        self._make_safe()
        if self._awaits is StepAwaits.ARM_ACKS or self._coil_commanded():
            self._coil_command_id = None
            self._rounds.drop_round()
            self._await("hold", StepAwaits.RESUME)
        else:
            self._await("hold", self._awaits)

    def _make_safe(self) -> None:
        """DISARM every actuator sent an ARM and no FIRE; STOP the coil if it is (commanded to be) moving."""
        for actuator in self._rounds.unfired_armed():
            self._send_release(actuator, ReleaseAction.DISARM)
        self._rounds.forget_disarmed()
        if self._coil_commanded() or (self._coil.moving and self._cursor < len(self._sequence.steps)):
            self._send_coil(CoilAction.STOP)

    def _coil_commanded(self) -> bool:
        """The current step is a coil step whose command is out and not yet completed."""
        return (self._cursor < len(self._sequence.steps) and self._step.kind != RELEASE
                and self._awaits in (StepAwaits.COIL_ACCEPTANCE, StepAwaits.SETTLED))

    def _resume_refusal(self) -> str:
        """Why a HOLD may not be resumed now ("" when it may)."""
        if self._policy.to_verdict(self._interlock.condition(self._now, self._run_started_at)) is not Reaction.CONTINUE:
            return self._interlock.description(self._now)
        if self._awaits is StepAwaits.RESUME and self._step.kind == RELEASE:
            return self._interlock.problem(self._now, self._run_started_at)
        return ""

    # ----------------------------------------------------------- liveness

    def _apply_liveness(self, heard: Heard) -> None:
        if self._state not in ACTIVE:
            self._lost_reported = frozenset()
            return
        lost = frozenset(heard.silent)
        newly_lost = lost and not lost <= self._lost_reported
        self._lost_reported = lost
        if newly_lost:
            reason = f"actuator status lost: {describe_silent(heard.silent)} (timeout {heard.timeout_s:g} s)"
            self._event(Severity.ERROR, EventCode.ACK_TIMEOUT, reason)
            if self._policy.actuator_lost is Reaction.ABORT:
                self._abort(reason)
                return
            if self._state is not SequencerState.HOLD:
                self._hold(reason, LivenessHold(self._now))
        if self._state is SequencerState.HOLD and self._liveness_hold is not None:
            self._watch_liveness_hold(heard)

    def _watch_liveness_hold(self, heard: Heard) -> None:
        """Resume a hold for lost liveness once everything has been heard for resume_after_s; abort
        the step once it has been held so for longer than hold_timeout_s."""
        hold = self._liveness_hold
        problem = self._liveness_problem(heard, hold)
        held_s = self._held_in_step_s + self._now - hold.since
        timeout_s = self._liveness.hold_timeout_s
        if 0 < timeout_s < held_s:
            self._abort(f"held {held_s:.1f} s in step {self._step_label()} for lost liveness, longer than "
                        f"liveness_hold_timeout_s = {timeout_s:g} s: {problem or self._reason}")
            return
        if problem:
            self._live_since = None
            return
        self._live_since = self._now if self._live_since is None else self._live_since
        if 0 < self._liveness.resume_after_s <= self._now - self._live_since:
            self._resume(automatic=True)

    def _liveness_problem(self, heard: Heard, hold: LivenessHold) -> str:
        """What is still not heard ("" when everything is): a silent source, an unanswered one not
        heard since the hold, a monitor verdict a resume is refused on."""
        if heard.silent:
            return f"actuator status lost: {describe_silent(heard.silent)}"
        unheard = sorted(source for source in hold.awaiting if heard.last_heard.get(source, -math.inf) <= hold.since)
        if unheard:
            return f"nothing heard since the hold from {', '.join(unheard)}"
        return self._resume_refusal()

    def _end_liveness_hold(self) -> None:
        if self._liveness_hold is not None:
            self._held_in_step_s += self._now - self._liveness_hold.since
        self._liveness_hold, self._live_since = None, None

    def _step_label(self) -> str:
        step = self._sequence.steps[min(self._cursor, len(self._sequence.steps) - 1)]
        return f"{step.index} {step.id!r}"

    # ------------------------------------------------- hold, resume, abort (cont.)

    def _resume(self, automatic: bool = False) -> None:
        """Go on from HOLD (`automatic`: by itself, the liveness policy's) or from SAFE_HOLD."""
        step_index = min(self._cursor, len(self._sequence.steps) - 1)
        self._record("RESUME", step_index=step_index)
        if self._state is SequencerState.SAFE_HOLD:
            fires = ", ".join(self._rounds.unconfirmed)
            self._rounds.unconfirmed.clear()
            self._transition("resume", SequencerState.READY)
            self._reason = ""
            self._event(Severity.WARN, EventCode.RESUMED, f"operator decided on the unacknowledged fires of "
                        f"{fires}: start ARMs and FIREs again the actuators not known released")
            return
        awaiting = self._awaits is StepAwaits.CONFIRMATION
        self._end_liveness_hold()
        self._transition("liveness_back" if automatic else "resume",
                         SequencerState.AWAITING_CONFIRM if awaiting else SequencerState.RUNNING)
        self._reason = ""
        self._event(Severity.INFO, EventCode.RESUMED,
                    (f"resumed by itself: everything heard again for {self._liveness.resume_after_s:g} s "
                     if automatic else "resumed ") + f"({self._awaits.value})")
        if self._awaits is StepAwaits.RESUME:
            self._issue_step_commands()
        elif self._awaits is StepAwaits.SETTLED:
            self._start_settling("resume")

    def _abort(self, reason: str) -> None:
        """Safe state, final: DISARM armed-not-fired actuators, STOP a moving coil, fire nothing more."""
        self._make_safe()
        self._end_liveness_hold()
        self._transition("abort", SequencerState.ABORTED)
        self._reason, self._stopped_at = reason, self._now
        self._await("abort", StepAwaits.BEGIN)
        self._coil_command_id = None
        self._rounds.drop_round()
        self._record("ABORT", step_index=min(self._cursor, len(self._sequence.steps) - 1), reason=reason)
        self._event(Severity.ERROR, EventCode.ABORTED, reason)
