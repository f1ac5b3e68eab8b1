"""Sequencer node: runs the validated deployment sequence through SequencerCore over ROS."""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from deploy_ros_msgs.action import RunDeployment
from deploy_ros_msgs.msg import (
    ActuatorAck, ActuatorStatus, CoilCommand, CoilState, DivergenceReport, ReleaseCommand, SequenceEvent,
    SequenceState)
from deploy_ros_msgs.srv import ConfirmStep, OperatorCommand, ValidateSequence
from rclpy.action import ActionServer, CancelResponse, GoalResponse

from deploy_ros.model import topics
from deploy_ros.model import messages as core_types
from deploy_ros.model.messages import EventCode, SequencerState, Severity
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.common import (
    InputRejections, ManagedNode, NodeClock, Parameter, declare, declare_key_dir, finite_positive, load_keystore,
    string_list, value)
from deploy_ros.nodes.node_main import run_node
from deploy_ros.nodes.qos import create_topic_publisher
from deploy_ros.nodes.signing import SignedPublisher, SignedSubscription, actuator_principal
from deploy_ros.nodes.structure_params import declare_limits, declare_module, read_limits, read_module
from deploy_ros.security.auth import sign_command
from deploy_ros.security.keys import COIL_MECHANISM, MONITOR, OPERATOR, SEQUENCER
from deploy_ros.security.operator import OperatorGate
from deploy_ros.sequencing import LivenessPolicy, ReactionPolicy
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE
from deploy_ros.sequencing.supervisor import RunOutcome, SequencerSupervisor, SupervisorConfig

REACTION_PARAMETERS = (("warn", "hold", " or continue"), ("fatal", "abort", ""), ("stale", "hold", " or continue"),
                       ("settle_timeout", "abort", ""), ("actuator_lost", "hold", ""))
"""The reaction_<name> parameters of the ReactionPolicy: name, default, what else it may be."""


def state_key(message: SequenceState) -> tuple:
    """What makes a SequenceState new enough to publish at once (not its clocks)."""
    return (message.state, message.stage, message.step_index, tuple(message.released_sets), message.reason,
            message.step_mode, message.sequence_checksum)


@dataclass
class _Run:
    """The goal being run: its handle and request; until it starts, when it must have."""

    goal_handle: object
    goal: object
    start_by: float | None = None  # steady; None once started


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
            feedback on every step/stage change and at state_rate_hz; cancel = abort. A goal is
            ACCEPTED while it runs and EXECUTING only as its result is handed over (_on_goal).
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
            while open: one held by another sequencer is a refused configure.
        key_dir (string, ""): keystore: commands and states signed as the sequencer; acks,
            statuses, coil states and verdicts acted on only when signed by their sender (each
            actuator id, coil_mechanism, monitor), new and fresh; goals, resume, confirm_step and
            loading a sequence only when signed by the operator; "" = authentication off.
        reaction_warn (string, "hold"), reaction_fatal ("abort"), reaction_stale ("hold"),
            reaction_settle_timeout ("abort"), reaction_actuator_lost ("hold"): hold or abort (warn
            and stale also "continue").
        monitor_timeout_s (double, 1.0): a monitor silent, or measurements older, than this is
            STALE; monitor reports and coil states stamped longer ago are refused.
        future_tolerance_s (double, 0.5): how far ahead of this clock an input's stamp may be.
        actuator_timeout_s (double, 2.0): an actuator of a set not yet released whose newest
            status is older than this is lost, and so is the coil mechanism during a coil step;
            0 = not watched.
        liveness_resume_after_s (double, 1.0): a hold for lost liveness (the monitor STALE or
            silent, an actuator or the coil lost, an ARM or coil command unanswered) resumes by
            itself once everything has been heard again for this long; 0 = an operator resumes.
        liveness_hold_timeout_s (double, 15.0): a step held for lost liveness longer than this in
            all is aborted, with the reason; 0 = it waits (docs/sequencer.md, "Liveness").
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
        declare(self, "liveness_resume_after_s", 1.0, "a hold for lost liveness resumes once everything is heard "
                "this long, s; 0 = an operator resumes")
        declare(self, "liveness_hold_timeout_s", 15.0, "a step held for lost liveness longer than this aborts, s; "
                "0 = wait")
        declare(self, "start_timeout_s", 5.0, "a goal waits this long for actuators, coil and monitor to report, s")
        declare(self, "tick_rate_hz", 20.0, "core tick rate, Hz")
        declare(self, "state_rate_hz", 2.0, "state rate, Hz")
        self._supervisor: SequencerSupervisor | None = None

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
        for name, _, extra in REACTION_PARAMETERS:
            allowed = "hold or abort" + extra
            if reactions[name] not in allowed.split(" or "):
                raise ValueError(f"parameter reaction_{name} = {reactions[name]!r} must be {allowed}")
        self._policy = ReactionPolicy(**reactions)
        self._monitor_timeout_s = finite_positive("monitor_timeout_s", value(self, "monitor_timeout_s"))
        self._future_tolerance_s = finite_positive("future_tolerance_s", value(self, "future_tolerance_s"),
                                                   allow_zero=True)
        self._actuator_timeout_s = finite_positive("actuator_timeout_s", value(self, "actuator_timeout_s"),
                                                   allow_zero=True)
        self._liveness = LivenessPolicy(
            finite_positive("liveness_resume_after_s", value(self, "liveness_resume_after_s"), allow_zero=True),
            finite_positive("liveness_hold_timeout_s", value(self, "liveness_hold_timeout_s"), allow_zero=True))
        self._start_timeout_s = finite_positive("start_timeout_s", value(self, "start_timeout_s"), allow_zero=True)
        self._operator_gate = OperatorGate(self._operator_key(), self._future_tolerance_s)
        tick_rate = finite_positive("tick_rate_hz", value(self, "tick_rate_hz"))
        state_rate = finite_positive("state_rate_hz", value(self, "state_rate_hz"))

        self._supervisor = SequencerSupervisor(self._supervisor_config())
        self._run: _Run | None = None
        self._results: dict[bytes, RunDeployment.Result] = {}  # of goals about to execute, by goal id
        self._last_key = None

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
                                    handle_accepted_callback=self._on_goal,
                                    cancel_callback=lambda goal_handle: CancelResponse.ACCEPT)
        # A journal in use at configure is another sequencer's: configure fails (ValueError), never serve.
        errors = self._load(self._sequence_file, f"{self.get_name()}/sequence_file parameter")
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

    def _supervisor_config(self) -> SupervisorConfig:
        return SupervisorConfig(
            module=self._module, limits=self._limits, journal_dir=self._journal_dir,
            known_actuators=None if self._known is None else tuple(self._known), policy=self._policy,
            monitor_timeout_s=self._monitor_timeout_s, future_tolerance_s=self._future_tolerance_s,
            actuator_timeout_s=self._actuator_timeout_s, liveness=self._liveness)

    def _load(self, path: str, interface: str) -> list[str]:
        """Load the sequence file of the sequence_file parameter; every reason it is refused (as a
        rejection of the input on `interface`)."""
        outputs = self._supervisor.load_file(path, self._time.now(), at_start=True)
        self._emit(outputs, interface=interface)
        self._publish_state(force=True)
        if not outputs.accepted:
            return [outputs.message]
        self._log_loaded(f"from {path}")
        return []

    def _log_loaded(self, source: str) -> None:
        sequence = self._supervisor.sequence
        self.get_logger().info(f"sequence {sequence.id!r} ({sequence.checksum}) loaded {source}: "
                               f"{len(sequence.steps)} steps; journal {self._supervisor.journal.path}")

    # ------------------------------------------------------------ outputs

    def _emit(self, outputs, events=None, interface: str = "") -> None:
        """Send an Outputs' commands (signed) and publish its events, then the state if it changed
        (it changes only with an event or a command: an input that produced neither is not looked
        at again); an INPUT_REJECTED event is also reported as a rejection of the input on `interface`."""
        if outputs is not None and not outputs.commands and not outputs.events:
            return
        if outputs is not None:
            for command in outputs.commands:
                tag = sign_command(self._key, command) if self._key is not None else b""
                if isinstance(command, core_types.ReleaseCommand):
                    self._release_pub.publish(sequencing_msgs.release_command_msg(command, tag))
                else:
                    self._coil_pub.publish(sequencing_msgs.coil_command_msg(command, tag))
            events = outputs.events
        for event in events or ():
            self._event_pub.publish(sequencing_msgs.event_msg(event))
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

    def _publish_event(self, severity: Severity, code: EventCode, detail: str, interface: str = "") -> None:
        """An event of the node itself (not of the core); `interface`: see _emit."""
        self._emit(None, (self._supervisor.event(severity, code, detail, self._time.now()),), interface)

    def _state_msg(self) -> SequenceState:
        now = self._time.now()
        snapshot = self._supervisor.snapshot(now)
        if snapshot is None:
            message = SequenceState(state=SequenceState.IDLE, reason=self._supervisor.refusal)
            message.header.stamp = sequencing_msgs.to_time(now.stamp)
            return message
        return sequencing_msgs.sequence_state_msg(snapshot)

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
        snapshot = self._supervisor.snapshot(self._time.now())
        if self._run is None or snapshot is None:
            return
        feedback = RunDeployment.Feedback(
            step_index=snapshot.step_index, step_count=snapshot.step_count, step_id=snapshot.step_id or "",
            state=int(snapshot.state), stage=int(snapshot.stage), step_elapsed_s=float(snapshot.step_elapsed_s),
            elapsed_s=float(snapshot.elapsed_s))
        self._run.goal_handle.publish_feedback(feedback)

    # ------------------------------------------------------------ inputs

    def _on_ack(self, message: ActuatorAck) -> None:
        self._emit(self._supervisor.on_ack(sequencing_msgs.ack(message), self._time.now()),
                   interface=topics.ACTUATOR_ACK.name)

    def _on_status(self, message: ActuatorStatus) -> None:
        outputs = self._supervisor.on_status(sequencing_msgs.actuator_status(message), self._time.now())
        if not outputs.accepted:  # an accepted status changes nothing to publish
            self._emit(outputs, interface=topics.ACTUATOR_STATUS.name)

    def _on_coil(self, message: CoilState) -> None:
        self._emit(self._supervisor.on_coil_state(sequencing_msgs.coil_state(message), self._time.now()),
                   interface=topics.COIL_STATE.name)

    def _on_divergence(self, message: DivergenceReport) -> None:
        self._emit(self._supervisor.on_monitor(sequencing_msgs.divergence_report(message), self._time.now()),
                   interface=topics.DIVERGENCE.name)

    def _tick(self) -> None:
        if self._run is not None and self._run.start_by is not None:
            self._try_start()
        now = self._time.now()
        if self._run is not None and self._run.goal_handle.is_cancel_requested:
            self._emit(self._supervisor.cancel_run(now))
        self._emit(self._supervisor.tick(now))
        lost = self._supervisor.check_liveness(now)
        if lost.events:
            self._emit(lost)

    # ------------------------------------------------------------ services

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
        validate, auth_tag = sequencing_msgs.validate_sequence_request(request)
        interface = topics.VALIDATE.name
        response.loaded = False
        refusal = self._operator_refusal(validate, auth_tag, "load a sequence") if validate.load else None
        if refusal is not None:
            response.valid, response.errors = False, [refusal]
            self._publish_event(Severity.WARN, EventCode.INPUT_REJECTED, refusal, interface=interface)
            return response
        sequence, errors = self._supervisor.check(validate.sequence_yaml)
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
        core = self._supervisor.core
        outputs = self._supervisor.load(sequence, self._time.now())
        self._emit(outputs, interface=interface)
        if self._supervisor.core is not core:  # a new core, or none (why not: in its events)
            self._publish_state(force=True)
        if not outputs.accepted:
            response.errors = [outputs.message]
            return response
        if self._supervisor.core is not core:
            self._log_loaded(f"through {interface}")
        self._operator_gate.admit(validate)
        response.loaded = True
        return response

    def _refused(self, response, message: str, interface: str):
        """An operator request refused before it changed anything: the response and a rejection."""
        response.accepted, response.message = False, message
        response.state = int(self._supervisor.state(self._time.now()))
        self._publish_event(Severity.WARN, EventCode.INPUT_REJECTED, message, interface=interface)
        return response

    def _answer(self, response, outputs, name: str, interface: str):
        """Publish what an operator action did and answer it; refused for want of a sequence, it is
        a rejection of the request only (no sequencer event)."""
        self._emit(outputs, interface=interface)
        if not outputs.accepted and not outputs.events:
            self._rejections.reject(interface, outputs.message)
        response.accepted = outputs.accepted
        response.message = outputs.message if not outputs.accepted else f"{name} done"
        response.state = int(self._supervisor.state(self._time.now()))
        return response

    def _on_stop(self, request, response, name: str, interface: str, stop):
        """Hold or abort: anyone's; who asked is reported, and the operator's counter recorded."""
        stop_request, auth_tag = sequencing_msgs.operator_command_request(request, name)
        authenticated, caller = self._caller(stop_request, auth_tag)
        response = self._answer(response, stop(stop_request.reason, caller, self._time.now()), name, interface)
        if response.accepted and authenticated:
            self._operator_gate.admit(stop_request)
        return response

    def _on_hold(self, request, response):
        return self._on_stop(request, response, "hold", topics.HOLD.name, self._supervisor.hold)

    def _on_abort(self, request, response):
        return self._on_stop(request, response, "abort", topics.ABORT.name, self._supervisor.abort)

    def _on_go_ahead(self, response, request, auth_tag, name: str, interface: str, action):
        """Resume or confirm: the operator's only; their counter recorded once it is done."""
        refusal = self._operator_refusal(request, auth_tag, name)
        if refusal is not None:
            return self._refused(response, refusal, interface)
        response = self._answer(response, action(self._time.now()), name, interface)
        if response.accepted:
            self._operator_gate.admit(request)
        return response

    def _on_resume(self, request, response):
        resume, auth_tag = sequencing_msgs.operator_command_request(request, "resume")
        return self._on_go_ahead(response, resume, auth_tag, "resume", topics.RESUME.name, self._supervisor.resume)

    def _on_confirm(self, request, response):
        confirm, auth_tag = sequencing_msgs.confirm_step_request(request)
        return self._on_go_ahead(response, confirm, auth_tag, "confirm", topics.CONFIRM_STEP.name,
                                 lambda now: self._supervisor.confirm_step(confirm.step_index, now))

    # ------------------------------------------------------------ the action

    def _on_goal(self, goal_handle) -> None:
        """A goal accepted: prepared at once, started from the ticks once every node is heard (up to
        start_timeout_s), executed only once it has its result. rclpy's events executor iterates
        a waiting coroutine flat out (a whole core): so no coroutine waits through a run, and the
        goal stays ACCEPTED until its result is known."""
        refusal = self._supervisor.open_run()
        if refusal is not None:
            self._refuse_goal(goal_handle, refusal)
            return
        goal, auth_tag = sequencing_msgs.run_deployment_goal(goal_handle.request)
        self._run = _Run(goal_handle, goal)
        reason = self._prepare_run(goal, auth_tag)
        if reason is not None:
            self._end_run(reason)
            return
        self._run.start_by = self._time.steady() + self._start_timeout_s
        self._try_start()

    def _try_start(self) -> None:
        """Start the waiting run once nothing is missing for it (preflight), or refuse it when its
        start_timeout_s has passed or its cancel came first."""
        run = self._run
        problems = self._preflight_problems()
        if run.goal_handle.is_cancel_requested:
            reason = "cancelled before the deployment started"
        elif not problems:
            reason = self._start_run(run.goal)
        elif self._time.steady() < run.start_by:
            return
        else:
            reason = f"not started after waiting {self._start_timeout_s:g} s: " + "; ".join(problems)
        if reason is None:
            run.start_by = None
        else:
            self._end_run(reason)

    def _end_run(self, reason: str) -> None:
        """The run's goal refused before it started, for `reason`."""
        goal_handle = self._run.goal_handle
        self._close_run()
        self._refuse_goal(goal_handle, reason)

    def _close_run(self) -> None:
        self._run = None
        self._supervisor.close_run()

    def _refuse_goal(self, goal_handle, reason: str) -> None:
        self._publish_event(Severity.WARN, EventCode.INPUT_REJECTED, f"run_deployment refused: {reason}",
                            interface=topics.RUN_DEPLOYMENT.name)
        self._answer_goal(goal_handle, result_msg(self._supervisor.outcome(self._time.now(), reason)))

    def _answer_goal(self, goal_handle, result: RunDeployment.Result) -> None:
        """Execute the goal (_execute), only to hand over its result."""
        self._results[bytes(goal_handle.goal_id.uuid)] = result
        goal_handle.execute()

    def _execute(self, goal_handle) -> RunDeployment.Result:
        """The action's execute callback: the goal's result, known before it executes; canceled,
        succeeded or aborted."""
        result = self._results.pop(bytes(goal_handle.goal_id.uuid))
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    def _prepare_run(self, goal, auth_tag) -> str | None:
        """Check the goal is the operator's, and get a core that can start it; None, or why not."""
        refusal = self._operator_refusal(goal, auth_tag, "start a deployment")
        if refusal is not None:
            return refusal
        core = self._supervisor.core
        outputs = self._supervisor.prepare_run(goal.sequence_checksum, self._time.now())
        self._emit(outputs, interface=topics.RUN_DEPLOYMENT.name)
        if self._supervisor.core is not core:  # a new core after an abort, or none (why not: in its events)
            self._publish_state(force=True)
        return None if outputs.accepted else outputs.message

    def _preflight_problems(self) -> list[str]:
        # Hearing a node does not mean it hears us yet (DDS matches each endpoint on its own); a
        # command published before its reader matched would be lost (volatile).
        unmatched = [topic.name for publisher, topic in ((self._coil_pub, topics.COIL_COMMAND),
                                                         (self._release_pub, topics.RELEASE_COMMAND))
                     if publisher.get_subscription_count() == 0]
        return self._supervisor.preflight_problems(self._time.now(), unmatched)

    def _start_run(self, goal) -> str | None:
        outputs = self._supervisor.start_run(bool(goal.step_mode), self._time.now())
        if not outputs.accepted:
            self._emit(outputs)  # reported as a rejection by _refuse_goal
            return outputs.message
        self._operator_gate.admit(goal)
        sequence = self._supervisor.sequence
        self.get_logger().info(f"run_deployment: {sequence.id} started{' in step mode' if goal.step_mode else ''}")
        self._emit(outputs)
        return None

    def _check_run_end(self) -> None:
        run = self._run
        if run is None or run.start_by is not None:
            return
        outcome = self._supervisor.run_end(self._time.now())
        if outcome is None:
            return
        result = result_msg(outcome)
        self.get_logger().info(f"run_deployment ended: success={result.success} "
                               f"released={list(result.released_sets)} {result.reason}")
        self._close_run()
        self._answer_goal(run.goal_handle, result)
        self._publish_state(force=True)

    def release(self) -> None:
        if self._supervisor is not None:
            self._supervisor.close()
            self._supervisor = None


def result_msg(outcome: RunOutcome) -> RunDeployment.Result:
    return RunDeployment.Result(success=outcome.success, final_state=int(outcome.final_state),
                                steps_completed=outcome.steps_completed, released_sets=list(outcome.released_sets),
                                reason=outcome.reason)


def main(args=None):
    run_node(SequencerNode, args)


if __name__ == "__main__":
    main()
