"""Sequencer node: runs the validated deployment sequence through SequencerCore over ROS."""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

from deploy_ros_msgs.action import RunDeployment
from deploy_ros_msgs.msg import (
    ActuatorAck, ActuatorStatus, CoilCommand, CoilState, DivergenceReport, ReleaseCommand, SequenceEvent,
    SequenceState)
from deploy_ros_msgs.srv import ConfirmStep, OperatorCommand, ValidateSequence
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future

from deploy_ros.model import topics
from deploy_ros.model import messages as core_types
from deploy_ros.model.messages import EventCode, SequencerState, Severity
from deploy_ros.model.timebase import Now
from deploy_ros.nodes import translate
from deploy_ros.nodes.common import (
    InputRejections, ManagedNode, NodeClock, Parameter, declare, declare_key_dir, finite_positive, load_keystore,
    string_list, value)
from deploy_ros.nodes.qos import create_topic_publisher
from deploy_ros.nodes.runner import run_node
from deploy_ros.nodes.signing import SignedPublisher, SignedSubscription, actuator_principal
from deploy_ros.nodes.structure_params import declare_limits, declare_module, read_limits, read_module
from deploy_ros.planning.admissibility import release_order_problems
from deploy_ros.security.auth import sign_command
from deploy_ros.security.keys import COIL_MECHANISM, MONITOR, OPERATOR, SEQUENCER
from deploy_ros.security.operator import OperatorGate
from deploy_ros.sequencing import (
    Journal, JournalError, JournalInUse, Outputs, ReactionPolicy, Sequence, SequenceError, SequencerCore,
    load_sequence, parse_sequence, validated)
from deploy_ros.sequencing.liveness import COIL, LivenessWatch, describe_silent
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, RELEASE

ACTIVE = (SequencerState.RUNNING, SequencerState.AWAITING_CONFIRM, SequencerState.HOLD)
TERMINAL = (SequencerState.COMPLETE, SequencerState.ABORTED)
REACTIONS = ("hold", "abort")
REACTION_PARAMETERS = (("warn", "hold", " or continue"), ("fatal", "abort", ""), ("stale", "hold", " or continue"),
                       ("settle_timeout", "abort", ""))
"""The reaction_<name> parameters of the ReactionPolicy: name, default, what else it may be."""


def attributed(outputs: Outputs, caller: str) -> Outputs:
    """The outputs of a hold or abort with who asked for it in their HOLD and ABORTED events."""
    return replace(outputs, events=tuple(
        replace(event, detail=f"{event.detail} (requested by {caller})")
        if event.code in (EventCode.HOLD, EventCode.ABORTED) else event for event in outputs.events))


def state_key(message: SequenceState) -> tuple:
    """What makes a SequenceState new enough to publish at once (not its clocks)."""
    return (message.state, message.stage, message.step_index, tuple(message.released_sets), message.reason,
            message.step_mode, message.sequence_checksum)


@dataclass
class _Run:
    goal_handle: object
    future: Future
    result: RunDeployment.Result | None = None


class SequencerNode(ManagedNode):
    """Runs a deployment sequence: validates it, then per step commands the coil mechanism or
    ARMs and FIREs every hairpin actuator of the set, waits for acknowledgements and for the
    monitor's step_settled, and goes to a safe state on any failure (SequencerCore).

    Subscribes:
        /deploy/actuator_ack (deploy_ros_msgs/ActuatorAck): acknowledgements of its commands.
        /deploy/actuator_status (deploy_ros_msgs/ActuatorStatus): actuator liveness.
        /deploy/coil_state (deploy_ros_msgs/CoilState): coil step progress.
        /deploy/divergence (deploy_ros_msgs/DivergenceReport): the monitor's verdict and heartbeat.
    Publishes:
        /deploy/release_command (deploy_ros_msgs/ReleaseCommand): ARM, FIRE, DISARM (signed
            when key_dir is set).
        /deploy/coil_command (deploy_ros_msgs/CoilCommand): UNCOIL, TENSION_CORDS, STOP (signed).
        /deploy/sequence_state (deploy_ros_msgs/SequenceState): latched, on change and state_rate_hz.
        /deploy/sequence_events (deploy_ros_msgs/SequenceEvent): every event of the core.
        /deploy/input_rejections (deploy_ros_msgs/InputRejection): every refused message,
            request or goal; what the core refuses also as a SequenceEvent INPUT_REJECTED (not
            messages refused for their signature, counter or age: forgeries do not become events).
    Services:
        /sequencer/validate (deploy_ros_msgs/ValidateSequence): check a sequence sent as contents
            (no path is read); with load, a valid one is loaded (unless a deployment is running).
        /sequencer/hold, /sequencer/resume, /sequencer/abort (deploy_ros_msgs/OperatorCommand).
        /sequencer/confirm_step (deploy_ros_msgs/ConfirmStep): step mode.
    Actions:
        /sequencer/run_deployment (deploy_ros_msgs/RunDeployment): run the loaded sequence;
            feedback on every step/stage change and at state_rate_hz; cancel = abort.
    Operator authority (key_dir set): a goal, resume, confirm_step and a load need the operator's
    signature (deploy_ros.security.operator); hold, abort and cancel are anyone's, and their
    HOLD/ABORTED events say whether the operator was authenticated.
    Parameters:
        sequence_file (string, config/sequence_default.yaml): loaded and validated at start.
        structure.<name>, planning.<name> (config/prototype_1p7m.yaml; of planning, its design
            limits): a sequence whose release order the planner finds inadmissible for this
            structure and these limits is refused.
        known_actuators (string[], unset): actuator inventory; a sequence naming another id is
            refused. Unset = not checked.
        journal_dir (string, "" = a new temporary directory): durable journal
            <sequence id>-<checksum prefix>.jsonl, reopened (resumed) for the same sequence; locked
            while open: one held by another sequencer at start is a bad configuration (exit 2).
        key_dir (string, ""): keystore: commands and states signed as the sequencer; acks,
            statuses, coil states and verdicts acted on only when signed by their sender (each
            actuator id, coil_mechanism, monitor), new and fresh; goals, resume, confirm_step and
            loading a sequence only when signed by the operator; "" = authentication off.
        reaction_warn (string, "hold"), reaction_fatal ("abort"), reaction_stale ("hold"),
            reaction_settle_timeout ("abort"): hold or abort (warn and stale also "continue").
        monitor_timeout_s (double, 1.0): a monitor silent, or measurements older, than this is
            STALE; monitor reports and coil states stamped longer ago are refused.
        future_tolerance_s (double, 0.5): how far ahead of this clock an input's stamp may be.
        actuator_timeout_s (double, 2.0): an actuator of a set not yet released whose newest
            status is older than this is lost, and so is the coil mechanism during a coil step;
            0 = not watched.
        reaction_actuator_lost (string, "abort"): hold or abort.
        start_timeout_s (double, 5.0): a goal waits this long for every actuator of an unreleased
            set, the coil mechanism and the monitor to be heard, and for a monitor verdict an ARM
            may go out on (not STALE or FATAL) about the step it begins at, else it is refused
            with the reason.
        tick_rate_hz (double, 20.0): core.tick rate (timeouts); state_rate_hz (double, 2.0).
    Time (NodeClock, deploy_ros.model.timebase): every timeout (ack, settle, monitor silence, actuator
    silence, start_timeout_s) and both timers run on the steady clock; stamps in and out on the
    ROS clock. A step of this node's system clock changes no timeout: it makes every input look
    future or stale, so they are refused, the monitor goes STALE and the actuators silent, and
    the sequencer holds or aborts within those timeouts; nothing is fired on such a view.
    """

    def __init__(self):
        super().__init__("sequencer")
        self._time = NodeClock(self)
        declare(self, "sequence_file", str(DEFAULT_SEQUENCE), "deployment sequence loaded at start")
        declare(self, "known_actuators", Parameter.Type.STRING_ARRAY, "actuator inventory (unset = not checked)")
        declare(self, "journal_dir", "", "journal directory; empty = new temporary directory", read_only=True)
        declare_key_dir(self)
        declare_module(self)
        declare_limits(self)
        for name, default, extra in REACTION_PARAMETERS:
            declare(self, f"reaction_{name}", default, f"hold or abort{extra}")
        declare(self, "monitor_timeout_s", 1.0, "monitor silent or measurements older than this = STALE, s")
        declare(self, "future_tolerance_s", 0.5, "input stamp ahead of this clock allowed, s")
        declare(self, "actuator_timeout_s", 2.0, "actuator status older than this = lost, s; 0 = off")
        declare(self, "reaction_actuator_lost", "abort", "hold or abort")
        declare(self, "start_timeout_s", 5.0, "a goal waits this long for actuators, coil and monitor to report, s")
        declare(self, "tick_rate_hz", 20.0, "core tick rate, Hz")
        declare(self, "state_rate_hz", 2.0, "state rate, Hz")
        self._journal: Journal | None = None

    def configure(self) -> None:
        self._sequence_file = value(self, "sequence_file")
        known = value(self, "known_actuators")
        self._known = None if known is None else string_list(known)
        journal_dir = value(self, "journal_dir")
        self._journal_dir = Path(journal_dir) if journal_dir else Path(tempfile.mkdtemp(prefix="deploy_ros_journal_"))
        self._keystore = load_keystore(self, (SEQUENCER,))
        self._key = self._keystore and self._keystore.private_key(SEQUENCER)
        self._module, self._limits = read_module(self), read_limits(self)
        reactions = {name: value(self, f"reaction_{name}") for name, _, _ in REACTION_PARAMETERS}
        try:
            self._policy = ReactionPolicy(**reactions)
        except ValueError as error:
            raise ValueError(f"reaction parameters {reactions}: {error}") from None
        self._monitor_timeout_s = finite_positive("monitor_timeout_s", value(self, "monitor_timeout_s"))
        self._future_tolerance_s = finite_positive("future_tolerance_s", value(self, "future_tolerance_s"),
                                                   allow_zero=True)
        self._watch = LivenessWatch(finite_positive("actuator_timeout_s", value(self, "actuator_timeout_s"),
                                                    allow_zero=True), self._future_tolerance_s)
        self._actuator_reaction = value(self, "reaction_actuator_lost")
        if self._actuator_reaction not in REACTIONS:
            raise ValueError(f"parameter reaction_actuator_lost = {self._actuator_reaction!r} must be hold or abort")
        self._start_timeout_s = finite_positive("start_timeout_s", value(self, "start_timeout_s"), allow_zero=True)
        self._operator_gate = OperatorGate(self._operator_key(), self._future_tolerance_s)
        tick_rate = finite_positive("tick_rate_hz", value(self, "tick_rate_hz"))
        state_rate = finite_positive("state_rate_hz", value(self, "state_rate_hz"))

        self._sequence: Sequence | None = None
        self._journal = None
        self._core: SequencerCore | None = None
        self._refusal = "no sequence loaded"
        self._run: _Run | None = None
        self._last_key = None
        self._lost_reported: frozenset = frozenset()
        self._waiters: list[Future] = []
        self._coil_heard_at: float | None = None
        self._monitor_heard_at: float | None = None

        self._rejections = InputRejections(self)
        self._release_pub = create_topic_publisher(self, ReleaseCommand, topics.RELEASE_COMMAND)
        self._coil_pub = create_topic_publisher(self, CoilCommand, topics.COIL_COMMAND)
        self._state_pub = SignedPublisher(self, SequenceState, topics.SEQUENCE_STATE, self._keystore, SEQUENCER)
        self._event_pub = create_topic_publisher(self, SequenceEvent, topics.SEQUENCE_EVENTS)
        for message_type, topic, callback, sender in (
                (ActuatorAck, topics.ACTUATOR_ACK, self._on_ack, actuator_principal),
                (ActuatorStatus, topics.ACTUATOR_STATUS, self._on_status, actuator_principal),
                (CoilState, topics.COIL_STATE, self._on_coil, COIL_MECHANISM),
                (DivergenceReport, topics.DIVERGENCE, self._on_divergence, MONITOR)):
            SignedSubscription(self, message_type, topic, callback, self._keystore, sender, self._time.stamp,
                               self._rejections, self._future_tolerance_s)
        self.create_service(ValidateSequence, topics.VALIDATE.name, self._on_validate)
        self.create_service(OperatorCommand, topics.HOLD.name, self._on_hold)
        self.create_service(OperatorCommand, topics.RESUME.name, self._on_resume)
        self.create_service(OperatorCommand, topics.ABORT.name, self._on_abort)
        self.create_service(ConfirmStep, topics.CONFIRM_STEP.name, self._on_confirm)
        self._action = ActionServer(self, RunDeployment, topics.RUN_DEPLOYMENT.name, self._execute,
                                    goal_callback=lambda goal: GoalResponse.ACCEPT,
                                    cancel_callback=lambda goal_handle: CancelResponse.ACCEPT)
        self._starting = True  # a journal in use at configure is another sequencer's: FAILURE, never serve
        errors = self._load(self._sequence_file, f"{self.get_name()}/sequence_file parameter")
        self._starting = False
        if errors:
            self.get_logger().error(f"sequence {self._sequence_file} refused: " + "; ".join(errors))
        self._time.create_timer(1.0 / tick_rate, self._tick)
        self._time.create_timer(1.0 / state_rate, self._publish_periodic)

    def activate(self) -> None:
        self._publish_state(force=True)

    # ------------------------------------------------------------ loading

    def _operator_key(self):
        """The operator's public key of the keystore (None without one): what signs go-ahead requests."""
        if self._keystore is None:
            return None
        key = self._keystore.public_key(OPERATOR)
        if key is None:
            raise ValueError(f"parameter key_dir: keystore {self._keystore.directory} has no {OPERATOR} key")
        return key

    def _load(self, path: str, interface: str) -> list[str]:
        """Load, check and open the journal of a sequence file; every reason it is refused (as
        a rejection of the input on `interface`)."""
        sequence, errors = self._admissible(lambda: load_sequence(path))
        if errors:
            self._refuse(f"sequence {path} refused: " + "; ".join(errors), interface)
            return errors
        errors = self._open_core(sequence, interface)
        if not errors:
            self.get_logger().info(f"sequence {sequence.id!r} ({sequence.checksum}) loaded from {path}: "
                                   f"{len(sequence.steps)} steps; journal {self._journal.path}")
        return errors

    def _admissible(self, read) -> tuple[Sequence | None, list[str]]:
        """The sequence read() gives if it is valid for this system and the planner admits its
        release order for the configured structure; else None and every reason it is refused."""
        try:
            sequence = validated(read(), self._known)
        except SequenceError as error:
            return None, list(error.reasons)
        problems = release_order_problems(sequence.release_groups, self._module, self._limits)
        return (None, problems) if problems else (sequence, [])

    def _open_core(self, sequence: Sequence, interface: str) -> list[str]:
        """A new core over the sequence's journal (resuming what the journal shows done)."""
        now = self._time.now()
        path = self._journal_dir / f"{sequence.id}-{sequence.checksum.removeprefix('sha256:')[:12]}.jsonl"
        if self._journal is not None:
            self._journal.close()
            self._journal = self._core = None
        journal = None
        try:
            self._journal_dir.mkdir(parents=True, exist_ok=True)
            journal = Journal.open(path, sequence, now.stamp)
            core = SequencerCore(sequence, journal, now, policy=self._policy,
                                 monitor_timeout_s=self._monitor_timeout_s,
                                 future_tolerance_s=self._future_tolerance_s)
        except (JournalError, SequenceError, OSError, ValueError) as error:
            if journal is not None:
                journal.close()  # releases its lock
            if self._starting and isinstance(error, JournalInUse):
                raise ValueError(str(error)) from None
            self._refuse(f"sequence {sequence.id!r}: {error}", interface)
            return [str(error)]
        self._sequence, self._journal, self._core = sequence, journal, core
        self._refusal = ""
        self._emit(None, core.startup_events)
        self._publish_state(force=True)
        return []

    def _refuse(self, reason: str, interface: str) -> None:
        if self._core is None:
            self._refusal = reason
        self._publish_event(Severity.ERROR, EventCode.INPUT_REJECTED, reason, interface=interface)
        self._publish_state(force=True)

    # ------------------------------------------------------------ outputs

    def _emit(self, outputs, events=None, interface: str = "") -> None:
        """Send an Outputs' commands (signed) and publish its events, then the state if it changed;
        an INPUT_REJECTED event is also reported as a rejection of the input on `interface`."""
        if outputs is not None:
            for command in outputs.commands:
                tag = sign_command(self._key, command) if self._key is not None else b""
                if isinstance(command, core_types.ReleaseCommand):
                    self._release_pub.publish(translate.release_command_msg(command, tag))
                else:
                    self._coil_pub.publish(translate.coil_command_msg(command, tag))
            events = outputs.events
        for event in events or ():
            self._event_pub.publish(translate.event_msg(event))
            if event.code is EventCode.INPUT_REJECTED and interface:
                self._rejections.reject(interface, event.detail)  # logs too, throttled
            elif event.code not in (EventCode.ACK, EventCode.ARM_SENT, EventCode.FIRE_SENT):
                self._log_event(event)
        self._publish_state()
        self._check_run_end()

    def _log_event(self, event) -> None:
        # One call site per severity: rclpy refuses a call site whose severity changes.
        text = (f"{event.code} [step {event.step_index} {event.step_id}] "
                f"{event.actuator_id + ': ' if event.actuator_id else ''}{event.detail}")
        if event.severity == Severity.ERROR:
            self.get_logger().error(text)
        elif event.severity == Severity.WARN:
            self.get_logger().warn(text)
        else:
            self.get_logger().info(text)

    def _publish_event(self, severity: Severity, code: EventCode, detail: str, actuator_id: str = "",
                       interface: str = "") -> None:
        """An event of the node itself (not of the core); `interface`: see _emit."""
        snapshot = self._core.snapshot(self._time.now()) if self._core is not None else None
        event = core_types.SequenceEvent(
            self._time.stamp(), severity, code, snapshot.step_index if snapshot else 0,
            snapshot.step_id if snapshot else "", actuator_id, detail)
        self._emit(None, (event,), interface)

    def _state_msg(self) -> SequenceState:
        now = self._time.now()
        if self._core is None:
            message = SequenceState(state=SequenceState.IDLE, reason=self._refusal)
            message.header.stamp = translate.to_time(now.stamp)
            return message
        return translate.sequence_state_msg(self._core.snapshot(now))

    def _publish_state(self, force: bool = False) -> None:
        message = self._state_msg()
        key = state_key(message)
        if force or key != self._last_key:
            if key != self._last_key:
                self.get_logger().info(
                    f"state {SequencerState(message.state).name} stage {message.stage} step {message.step_index} "
                    f"{message.step_id}{' reason: ' + message.reason if message.reason else ''}")
            self._last_key = key
            self._state_pub.publish(message)
            self._publish_feedback()

    def _publish_periodic(self) -> None:
        self._publish_state(force=True)

    def _publish_feedback(self) -> None:
        if self._run is None or self._core is None or self._run.result is not None:
            return
        snapshot = self._core.snapshot(self._time.now())
        feedback = RunDeployment.Feedback(
            step_index=snapshot.step_index, step_count=snapshot.step_count, step_id=snapshot.step_id or "",
            state=int(snapshot.state), stage=int(snapshot.stage), step_elapsed_s=float(snapshot.step_elapsed_s),
            elapsed_s=float(snapshot.elapsed_s))
        self._run.goal_handle.publish_feedback(feedback)

    # ------------------------------------------------------------ inputs

    def _on_ack(self, message: ActuatorAck) -> None:
        if self._core is not None:
            self._emit(self._core.on_ack(translate.ack(message), self._time.now()), interface=topics.ACTUATOR_ACK.name)

    def _on_status(self, message: ActuatorStatus) -> None:
        status, now = translate.actuator_status(message), self._time.now()
        reason = self._watch.check_status(status, self._sequence.actuator_sets if self._sequence else None, now,
                                          fired=lambda actuator: self._core is not None and self._core.fired(actuator))
        if reason is not None:
            self._publish_event(Severity.WARN, EventCode.INPUT_REJECTED, reason, status.actuator_id,
                                topics.ACTUATOR_STATUS.name)
            return
        self._watch.seen(status.actuator_id, status.stamp_s, now)

    def _on_coil(self, message: CoilState) -> None:
        if self._core is not None:
            coil, now = translate.coil_state(message), self._time.now()
            outputs = self._core.on_coil_state(coil, now)
            if outputs.accepted:
                self._coil_heard_at = now.steady
                self._watch.seen(COIL, coil.stamp_s, now)
            self._emit(outputs, interface=topics.COIL_STATE.name)

    def _on_divergence(self, message: DivergenceReport) -> None:
        if self._core is not None:
            outputs = self._core.on_monitor(translate.divergence_report(message), self._time.now())
            if outputs.accepted:
                self._monitor_heard_at = self._time.steady()
            self._emit(outputs, interface=topics.DIVERGENCE.name)

    def _tick(self) -> None:
        waiters, self._waiters = self._waiters, []
        for waiter in waiters:
            waiter.set_result(None)
        if self._core is None:
            return
        now = self._time.now()
        run = self._run
        state = self._core.snapshot(now).state
        if run is not None and run.result is None and run.goal_handle.is_cancel_requested and state not in TERMINAL:
            self._emit(attributed(self._core.abort("run_deployment goal cancelled", now),
                                  "a cancel of the goal (anyone's, not authenticated)"))
        self._emit(self._core.tick(now))
        self._check_actuators(now)

    def _unreleased_actuators(self) -> list[str]:
        released = set(self._core.snapshot(self._time.now()).released_sets)
        return [a for set_id, members in self._sequence.actuator_sets.items() if set_id not in released
                for a in members]

    def _watched(self, now: Now) -> list[str]:
        """What must stay heard now: actuators of unreleased sets, and the coil during a coil step."""
        snapshot = self._core.snapshot(now)
        coil_step = snapshot.steps_completed < snapshot.step_count and snapshot.step_kind != RELEASE
        return self._unreleased_actuators() + ([COIL] if coil_step else [])

    def _check_actuators(self, now: Now) -> None:
        """React once per change to actuators of unreleased sets, or the coil in a coil step, going
        silent while active."""
        state = self._core.snapshot(now).state
        if state not in ACTIVE:
            self._lost_reported = frozenset()
            return
        silent = self._watch.silent(self._watched(now), now)
        lost = frozenset(silent)
        if not lost or lost <= self._lost_reported:
            self._lost_reported = lost & self._lost_reported
            return
        self._lost_reported = lost
        reason = f"actuator status lost: {describe_silent(silent)} (timeout {self._watch.timeout_s:g} s)"
        self._publish_event(Severity.ERROR, EventCode.ACK_TIMEOUT, reason)
        if self._actuator_reaction == "abort":
            self._emit(self._core.abort(reason, now))
        elif state is not SequencerState.HOLD:
            self._emit(self._core.hold(reason, now))

    # ------------------------------------------------------------ services

    def _busy(self) -> bool:
        """Whether a deployment runs (a goal, or a core in an active state)."""
        return self._run is not None or (self._core is not None
                                         and self._core.snapshot(self._time.now()).state in ACTIVE)

    def _operator_refusal(self, request, auth_tag, what: str) -> str | None:
        """Why `request` may not `what` (see OperatorGate); None when it is the operator's."""
        reason = self._operator_gate.check(request, auth_tag, self._time.stamp())
        return None if reason is None else f"cannot {what}: {reason}"

    def _caller(self, request, auth_tag) -> tuple[bool, str]:
        """Whether the operator sent a hold or abort, and who did, for its events (anyone may)."""
        if not self._operator_gate.enabled:
            return False, "a caller (operator authentication off)"
        reason = self._operator_gate.check(request, auth_tag, self._time.stamp())
        return reason is None, "the operator, authenticated" if reason is None else f"a caller not authenticated ({reason})"

    def _on_validate(self, request, response):
        validate, auth_tag = translate.validate_sequence_request(request)
        interface = topics.VALIDATE.name
        response.loaded = False
        refusal = self._operator_refusal(validate, auth_tag, "load a sequence") if validate.load else None
        if refusal is not None:
            response.valid, response.errors = False, [refusal]
            self._publish_event(Severity.WARN, EventCode.INPUT_REJECTED, refusal, interface=interface)
            return response
        if validate.sequence_yaml:
            sequence, errors = self._admissible(lambda: parse_sequence(validate.sequence_yaml, "sequence_yaml"))
        elif self._core is None:
            sequence, errors = None, [f"no sequence loaded: {self._refusal}"]
        else:
            sequence, errors = self._admissible(lambda: self._sequence)
        if errors:
            response.valid, response.errors = False, errors
            self._publish_event(Severity.WARN, EventCode.INPUT_REJECTED, "sequence refused: " + "; ".join(errors),
                                interface=interface)
            return response
        response.valid, response.errors = True, []
        response.sequence_id, response.checksum = sequence.id, sequence.checksum
        response.step_count = len(sequence.steps)
        if not validate.load:
            return response
        if self._busy():
            response.errors = ["valid, not loaded: a deployment is running"]
            self._publish_event(Severity.WARN, EventCode.INPUT_REJECTED, f"sequence {sequence.id!r} "
                                f"{response.errors[0]}", interface=interface)
            return response
        if self._core is None or self._sequence.checksum != sequence.checksum:
            response.errors = self._open_core(sequence, interface)
            if response.errors:
                return response
            self.get_logger().info(f"sequence {sequence.id!r} ({sequence.checksum}) loaded through {interface}: "
                                   f"{len(sequence.steps)} steps; journal {self._journal.path}")
        self._operator_gate.admit(validate)
        response.loaded = True
        return response

    def _refused(self, response, message: str, interface: str):
        """An operator request refused before it changed anything: the response and a rejection."""
        response.accepted, response.message = False, message
        response.state = int(self._core.snapshot(self._time.now()).state) if self._core is not None else SequenceState.IDLE
        self._publish_event(Severity.WARN, EventCode.INPUT_REJECTED, message, interface=interface)
        return response

    def _operator(self, response, action, name: str, interface: str, caller: str = ""):
        """Apply an operator action to the core; `caller` (hold and abort) is named in their events."""
        if self._core is None:
            response.accepted, response.message = False, f"cannot {name}: {self._refusal}"
            response.state = SequenceState.IDLE
            self._rejections.reject(interface, response.message)
            return response
        outputs = action(self._time.now())
        self._emit(attributed(outputs, caller) if caller else outputs, interface=interface)
        response.accepted = outputs.accepted
        response.message = outputs.message if not outputs.accepted else f"{name} done"
        response.state = int(self._core.snapshot(self._time.now()).state)
        return response

    def _on_stop(self, request, response, name: str, interface: str, stop):
        """Hold or abort: anyone's; who asked is reported, and the operator's counter recorded."""
        stop_request, auth_tag = translate.operator_command_request(request, name)
        authenticated, caller = self._caller(stop_request, auth_tag)
        response = self._operator(response, lambda now: stop(stop_request.reason, now), name, interface, caller)
        if response.accepted and authenticated:
            self._operator_gate.admit(stop_request)
        return response

    def _on_hold(self, request, response):
        return self._on_stop(request, response, "hold", topics.HOLD.name,
                             lambda reason, now: self._core.hold(reason, now))

    def _on_abort(self, request, response):
        return self._on_stop(request, response, "abort", topics.ABORT.name,
                             lambda reason, now: self._core.abort(reason, now))

    def _on_resume(self, request, response):
        resume, auth_tag = translate.operator_command_request(request, "resume")
        refusal = self._operator_refusal(resume, auth_tag, "resume")
        if refusal is not None:
            return self._refused(response, refusal, topics.RESUME.name)
        if self._core is not None:
            silent = self._watch.silent(self._watched(self._time.now()), self._time.now())
            if silent and self._core.snapshot(self._time.now()).state is SequencerState.HOLD:
                return self._refused(response, f"cannot resume: actuator status lost: {describe_silent(silent)}",
                                     topics.RESUME.name)
        response = self._operator(response, self._core.resume if self._core is not None else None, "resume",
                                  topics.RESUME.name)
        if response.accepted:
            self._operator_gate.admit(resume)
        return response

    def _on_confirm(self, request, response):
        confirm, auth_tag = translate.confirm_step_request(request)
        refusal = self._operator_refusal(confirm, auth_tag, "confirm")
        if refusal is not None:
            return self._refused(response, refusal, topics.CONFIRM_STEP.name)
        response = self._operator(response, lambda now: self._core.confirm_step(confirm.step_index, now), "confirm",
                                  topics.CONFIRM_STEP.name)
        if response.accepted:
            self._operator_gate.admit(confirm)
        return response

    # ------------------------------------------------------------ the action

    async def _execute(self, goal_handle):
        if self._run is not None:
            return self._refuse_goal(goal_handle, "a deployment is already running (one goal at a time)")
        run = self._run = _Run(goal_handle, Future())
        goal, auth_tag = translate.run_deployment_goal(goal_handle.request)
        reason = self._prepare_run(goal, auth_tag)
        if reason is None:
            # Every node may not have been heard yet (DDS discovery): wait up to start_timeout_s.
            deadline = self._time.steady() + self._start_timeout_s
            while self._preflight_problems() and self._time.steady() < deadline and not goal_handle.is_cancel_requested:
                await self._next_tick()
            problems = self._preflight_problems()
            if goal_handle.is_cancel_requested:
                reason = "cancelled before the deployment started"
            elif problems:
                reason = f"not started after waiting {self._start_timeout_s:g} s: " + "; ".join(problems)
            else:
                reason = self._start_run(goal)
        if reason is not None:
            self._run = None
            return self._refuse_goal(goal_handle, reason)
        result = await run.future
        self._run = None
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        self._publish_state(force=True)
        return result

    def _refuse_goal(self, goal_handle, reason: str) -> RunDeployment.Result:
        self._publish_event(Severity.WARN, EventCode.INPUT_REJECTED, f"run_deployment refused: {reason}",
                            interface=topics.RUN_DEPLOYMENT.name)
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return self._result(reason)

    async def _next_tick(self) -> None:
        """Wait for the next core tick (an awaitable pause for the action's coroutine)."""
        future = Future()
        self._waiters.append(future)
        await future

    def _result(self, reason: str = "") -> RunDeployment.Result:
        result = RunDeployment.Result(reason=reason)
        if self._core is not None:
            snapshot = self._core.snapshot(self._time.now())
            result.final_state = int(snapshot.state)
            result.steps_completed = int(snapshot.steps_completed)
            result.released_sets = list(snapshot.released_sets)
            result.success = snapshot.state is SequencerState.COMPLETE and not reason
            if not reason and not result.success:
                result.reason = snapshot.reason or f"ended in state {snapshot.state.name}"
        return result

    def _prepare_run(self, goal, auth_tag) -> str | None:
        """Check the goal is the operator's and names the loaded sequence, and get a core that can
        start; None, or why not."""
        refusal = self._operator_refusal(goal, auth_tag, "start a deployment")
        if refusal is not None:
            return refusal
        if self._core is None:
            return self._refusal
        if goal.sequence_checksum and goal.sequence_checksum != self._sequence.checksum:
            return (f"the goal names sequence {goal.sequence_checksum}, but the loaded one is "
                    f"{self._sequence.id!r} ({self._sequence.checksum})")
        snapshot = self._core.snapshot(self._time.now())
        if snapshot.state is SequencerState.ABORTED:
            # A core is final after an abort; a new one over the same journal goes on from it.
            errors = self._open_core(self._sequence, topics.RUN_DEPLOYMENT.name)
            if errors:
                return "; ".join(errors)
            snapshot = self._core.snapshot(self._time.now())
        if snapshot.state is SequencerState.COMPLETE:
            return f"sequence {snapshot.sequence_id!r} is already complete (journal {self._journal.path})"
        if snapshot.state is not SequencerState.READY:
            return f"cannot start in state {snapshot.state.name}" + (f": {snapshot.reason}" if snapshot.reason else "")
        return None

    def _preflight_problems(self) -> list[str]:
        """What must be heard before a deployment starts: every actuator of an unreleased set, the
        coil mechanism, and a monitor report a start would not be held on at once (start_problem)."""
        now = self._time.now()
        problems = []
        silent = self._watch.silent(self._unreleased_actuators(), now) if self._core is not None else {}
        if silent:
            problems.append(f"actuators not reporting status: {describe_silent(silent)}")
        if self._coil_heard_at is None or now.steady - self._coil_heard_at > self._monitor_timeout_s:
            problems.append("no coil mechanism state")
        # Hearing a node does not mean it hears us yet (DDS matches each endpoint on its own); a
        # command published before its reader matched would be lost (volatile).
        for publisher, topic in ((self._coil_pub, topics.COIL_COMMAND), (self._release_pub,
                                                                            topics.RELEASE_COMMAND)):
            if publisher.get_subscription_count() == 0:
                problems.append(f"nothing subscribed to {topic.name} yet")
        if self._monitor_heard_at is None or now.steady - self._monitor_heard_at > self._monitor_timeout_s:
            problems.append("no monitor report")
        elif self._core is not None and (held := self._core.start_problem(now)):
            problems.append(held)
        return problems

    def _start_run(self, goal) -> str | None:
        outputs = self._core.start(self._time.now(), step_mode=bool(goal.step_mode))
        if not outputs.accepted:
            self._emit(outputs)  # reported as a rejection by _refuse_goal
            state = self._core.snapshot(self._time.now())
            return outputs.message + (f" ({state.reason})" if state.reason else "")
        self._operator_gate.admit(goal)
        self.get_logger().info(f"run_deployment: {self._sequence.id} started{' in step mode' if goal.step_mode else ''}")
        self._emit(outputs)
        return None

    def _check_run_end(self) -> None:
        run = self._run
        if run is None or run.result is not None or self._core is None:
            return
        if self._core.snapshot(self._time.now()).state in TERMINAL:
            run.result = self._result()
            self.get_logger().info(f"run_deployment ended: success={run.result.success} "
                                   f"released={list(run.result.released_sets)} {run.result.reason}")
            run.future.set_result(run.result)

    def release(self) -> None:
        if self._journal is not None:
            self._journal.close()
            self._journal = None


def main(args=None):
    run_node(SequencerNode, args)


if __name__ == "__main__":
    main()
