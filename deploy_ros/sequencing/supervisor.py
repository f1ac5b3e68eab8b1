"""What the sequencer decides around its SequencerCore: which core runs, and when to stop it.

Pure like the core (time injected, validate-then-apply, Outputs returned): it opens a core for
a valid sequence the planner admits, over that sequence's journal, and a new one over the same
journal after an abort; it tells the core what it hears of the actuators of unreleased sets and
of the coil mechanism during a coil step (the core's liveness policy holds, resumes or aborts),
and refuses an operator's resume while one is silent; it lets a start
go only once every node has been heard (preflight); it tells when a run has ended. The
sequencer node turns ROS messages, services, actions and timers into these calls and publishes
what they return.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from deploy_ros.kinematics.module import Module
from deploy_ros.model.messages import (
    ActuatorAck, ActuatorStatus, CoilState, DivergenceReport, EventCode, SequenceEvent, SequencerSnapshot,
    SequencerState, Severity)
from deploy_ros.model.timebase import Now, readings
from deploy_ros.planning.admissibility import release_order_problems
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.sequencing.journal import Journal, JournalError, JournalInUse, journal_name
from deploy_ros.sequencing.liveness import COIL, LivenessWatch, describe_silent
from deploy_ros.sequencing.machine import ACTIVE, Outputs, SequencerCore
from deploy_ros.sequencing.policy import LivenessPolicy, ReactionPolicy
from deploy_ros.sequencing.sequence import RELEASE, Sequence, SequenceError, load_sequence, parse_sequence, validated

TERMINAL = (SequencerState.COMPLETE, SequencerState.ABORTED)


def attributed(outputs: Outputs, caller: str) -> Outputs:
    """The outputs of a hold or abort with who asked for it in their HOLD and ABORTED events."""
    return replace(outputs, events=tuple(
        replace(event, detail=f"{event.detail} (requested by {caller})")
        if event.code in (EventCode.HOLD, EventCode.ABORTED) else event for event in outputs.events))


def joined(first: Outputs, second: Outputs) -> Outputs:
    """Two Outputs as one, in order; accepted and message are the second's."""
    return Outputs(first.commands + second.commands, first.events + second.events, second.accepted, second.message)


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


@dataclass(frozen=True)
class RunOutcome:
    """How a deployment goal ended (its RunDeployment result)."""

    success: bool
    final_state: SequencerState
    steps_completed: int
    released_sets: tuple[str, ...]
    reason: str


class SequencerSupervisor:
    """The loaded sequence, its journal and core; the actuators' liveness; the one deployment goal."""

    def __init__(self, config: SupervisorConfig):
        self.config = config
        self.sequence: Sequence | None = None
        self.journal: Journal | None = None
        self.core: SequencerCore | None = None
        self.refusal = "no sequence loaded"  # why there is no core
        self._watch = LivenessWatch(config.actuator_timeout_s, config.future_tolerance_s)
        self._coil_heard_at: float | None = None  # steady
        self._monitor_heard_at: float | None = None  # steady
        self._run_open = False
        self._run_ended = False

    # ------------------------------------------------------------ the sequence

    def admissible(self, read) -> tuple[Sequence | None, list[str]]:
        """The sequence read() gives if it is valid for this system and the planner admits its
        release order for the configured structure; else None and every reason it is refused."""
        try:
            sequence = validated(read(), self.config.known_actuators)
        except SequenceError as error:
            return None, list(error.reasons)
        problems = release_order_problems(sequence.release_groups, self.config.module, self.config.limits)
        return (None, problems) if problems else (sequence, [])

    def load_file(self, path: str, now: Now | float, at_start: bool = False) -> Outputs:
        """Load, check and open the journal of a sequence file; refused with every reason. At
        start, a journal another sequencer holds is a bad configuration (ValueError)."""
        sequence, errors = self.admissible(lambda: load_sequence(path))
        if errors:
            return self._refused_load(f"sequence {path} refused: " + "; ".join(errors), now, "; ".join(errors))
        return self.open(sequence, now, at_start)

    def check(self, sequence_yaml: str) -> tuple[Sequence | None, list[str]]:
        """The sequence sent as contents, or the loaded one when none is sent, if admissible; else
        every reason not."""
        if sequence_yaml:
            return self.admissible(lambda: parse_sequence(sequence_yaml, "sequence_yaml"))
        if self.core is None:
            return None, [f"no sequence loaded: {self.refusal}"]
        return self.admissible(lambda: self.sequence)

    def load(self, sequence: Sequence, now: Now | float) -> Outputs:
        """Make an admissible sequence the loaded one (a new core unless it already is); refused
        while a deployment runs."""
        if self.busy(now):
            reason = "valid, not loaded: a deployment is running"
            return self._rejected(f"sequence {sequence.id!r} {reason}", now, reason)
        if self.core is not None and self.sequence.checksum == sequence.checksum:
            return Outputs()
        return self.open(sequence, now)

    def open(self, sequence: Sequence, now: Now | float, at_start: bool = False) -> Outputs:
        """A new core over the sequence's journal (resuming what the journal shows done); its
        startup events, or refused with the reason."""
        _, stamp = readings(now)
        if self.journal is not None:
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
            return self._refused_load(f"sequence {sequence.id!r}: {error}", now, str(error))
        self.sequence, self.journal, self.core = sequence, journal, core
        self.refusal = ""
        return Outputs(events=core.startup_events)

    def close(self) -> None:
        """Release the journal (its lock)."""
        if self.journal is not None:
            self.journal.close()

    def _refused_load(self, reason: str, now: Now | float, message: str) -> Outputs:
        """A sequence not loaded: with no core, the reason there is none."""
        if self.core is None:
            self.refusal = reason
        return Outputs(events=(self.event(Severity.ERROR, EventCode.INPUT_REJECTED, reason, now),),
                       accepted=False, message=message)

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

    # ------------------------------------------------------------ inputs

    def on_ack(self, ack: ActuatorAck, now: Now | float) -> Outputs:
        return Outputs() if self.core is None else self.core.on_ack(ack, now)

    def on_status(self, status: ActuatorStatus, now: Now | float) -> Outputs:
        """An actuator's status: heard, unless refused (status_problem, or RELEASED never fired)."""
        reason = self._watch.check_status(status, self.sequence.actuator_sets if self.sequence else None, now,
                                          fired=lambda actuator: self.core is not None and self.core.fired(actuator))
        if reason is not None:
            return Outputs(events=(self.event(Severity.WARN, EventCode.INPUT_REJECTED, reason, now,
                                              status.actuator_id),), accepted=False, message=reason)
        self._watch.seen(status.actuator_id, status.stamp_s, now)
        return Outputs()

    def on_coil_state(self, coil: CoilState, now: Now | float) -> Outputs:
        """The coil mechanism's state, to the core; heard when the core takes it."""
        if self.core is None:
            return Outputs()
        outputs = self.core.on_coil_state(coil, now)
        if outputs.accepted:
            self._coil_heard_at = readings(now)[0]
            self._watch.seen(COIL, coil.stamp_s, now)
        return outputs

    def on_monitor(self, report: DivergenceReport, now: Now | float) -> Outputs:
        """The monitor's report, to the core; heard when the core takes it."""
        if self.core is None:
            return Outputs()
        outputs = self.core.on_monitor(report, now)
        if outputs.accepted:
            self._monitor_heard_at = readings(now)[0]
        return outputs

    def tick(self, now: Now | float) -> Outputs:
        """Let time pass for the core (its timeouts)."""
        return Outputs() if self.core is None else self.core.tick(now)

    def check_liveness(self, now: Now | float) -> Outputs:
        """Tell the core what it hears now of the actuators of unreleased sets and, in a coil step,
        of the coil mechanism (SequencerCore.on_liveness: hold, resume or abort)."""
        if self.core is None:
            return Outputs()
        return self.core.on_liveness(self._watch.heard(self._watched(now), now), now)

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

    def hold(self, reason: str, caller: str, now: Now | float) -> Outputs:
        """Hold (anyone's); `caller` is named in the HOLD event."""
        return self._unloaded("hold") if self.core is None else attributed(self.core.hold(reason, now), caller)

    def abort(self, reason: str, caller: str, now: Now | float) -> Outputs:
        """Abort (anyone's); `caller` is named in the ABORTED event."""
        return self._unloaded("abort") if self.core is None else attributed(self.core.abort(reason, now), caller)

    def resume(self, now: Now | float) -> Outputs:
        """Resume, refused from HOLD while an actuator or mechanism that must stay heard is silent."""
        if self.core is None:
            return self._unloaded("resume")
        silent = self._watch.silent(self._watched(now), now)
        if silent and self.core.snapshot(now).state is SequencerState.HOLD:
            return self._rejected(f"cannot resume: actuator status lost: {describe_silent(silent)}", now)
        return self.core.resume(now)

    def confirm_step(self, step_index: int, now: Now | float) -> Outputs:
        return self._unloaded("confirm") if self.core is None else self.core.confirm_step(step_index, now)

    # ------------------------------------------------------------ the deployment goal

    def busy(self, now: Now | float) -> bool:
        """Whether a deployment runs (a goal, or a core in an active state)."""
        return self._run_open or self.state(now) in ACTIVE

    def open_run(self) -> str | None:
        """Take a deployment goal; why not (one at a time), or None."""
        if self._run_open:
            return "a deployment is already running (one goal at a time)"
        self._run_open, self._run_ended = True, False
        return None

    def close_run(self) -> None:
        """The goal is answered: another may come."""
        self._run_open = False

    def prepare_run(self, sequence_checksum: str, now: Now | float) -> Outputs:
        """Get a core that can start the goal's sequence (`sequence_checksum`, "" = the loaded one):
        after an abort, a new one over the same journal; refused with the reason."""
        if self.core is None:
            return Outputs(accepted=False, message=self.refusal)
        if sequence_checksum and sequence_checksum != self.sequence.checksum:
            return Outputs(accepted=False, message=f"the goal names sequence {sequence_checksum}, but the loaded "
                                                   f"one is {self.sequence.id!r} ({self.sequence.checksum})")
        outputs = Outputs()
        snapshot = self.core.snapshot(now)
        if snapshot.state is SequencerState.ABORTED:
            # A core is final after an abort; a new one over the same journal goes on from it.
            outputs = self.open(self.sequence, now)
            if not outputs.accepted:
                return outputs
            snapshot = self.core.snapshot(now)
        if snapshot.state is SequencerState.COMPLETE:
            reason = f"sequence {snapshot.sequence_id!r} is already complete (journal {self.journal.path})"
        elif snapshot.state is not SequencerState.READY:
            reason = f"cannot start in state {snapshot.state.name}" + (f": {snapshot.reason}" if snapshot.reason else "")
        else:
            return outputs
        return replace(outputs, accepted=False, message=reason)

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

    def start_run(self, step_mode: bool, now: Now | float) -> Outputs:
        """Start the prepared core; refused with the core's reason and state."""
        outputs = self.core.start(now, step_mode=step_mode)
        if outputs.accepted:
            return outputs
        reason = self.core.snapshot(now).reason
        return replace(outputs, message=outputs.message + (f" ({reason})" if reason else ""))

    def cancel_run(self, now: Now | float) -> Outputs:
        """The goal's cancel: abort a run not ended (a cancel is anyone's)."""
        if not self._run_open or self._run_ended or self.core is None or self.state(now) in TERMINAL:
            return Outputs()
        return attributed(self.core.abort("run_deployment goal cancelled", now),
                          "a cancel of the goal (anyone's, not authenticated)")

    def run_end(self, now: Now | float) -> RunOutcome | None:
        """The goal's outcome, once, when its core has reached COMPLETE or ABORTED."""
        if not self._run_open or self._run_ended or self.state(now) not in TERMINAL:
            return None
        self._run_ended = True
        return self.outcome(now)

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
