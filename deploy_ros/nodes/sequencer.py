"""Sequencer node: runs the validated deployment sequence through SequencerSupervisor over ROS."""
from __future__ import annotations

import tempfile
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
from deploy_ros.sequencing import LivenessPolicy, ReactionPolicy
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE
from deploy_ros.sequencing.supervisor import Reply, RunOutcome, SequencerSupervisor, SupervisorConfig

QUIET = (EventCode.ACK, EventCode.ARM_SENT, EventCode.FIRE_SENT)  # published, not logged: one per actuator

REACTION_PARAMETERS = (("warn", "hold", " or continue"), ("fatal", "abort", ""), ("stale", "hold", " or continue"),
                       ("settle_timeout", "abort", ""), ("actuator_lost", "hold", ""))
"""The reaction_<name> parameters of the ReactionPolicy: name, default, what else it may be."""
DURATION_PARAMETERS = (
    ("monitor_timeout_s", 1.0, "monitor silent or measurements older than this = STALE; older inputs refused, s"),
    ("future_tolerance_s", 0.5, "how far ahead of this clock an input's stamp may be, s"),
    ("actuator_timeout_s", 2.0, "an actuator of an unreleased set (or the coil in a coil step) silent this long "
                                "is lost, s; 0 = not watched"),
    ("liveness_resume_after_s", 1.0, "a hold for lost liveness resumes once all is heard this long, s; 0 = off"),
    ("liveness_hold_timeout_s", 15.0, "a step held for lost liveness longer than this in all aborts, s; 0 = wait"),
    ("start_timeout_s", 5.0, "a goal waits this long for every node and a verdict to start on, else refused, s"))
"""The durations of SupervisorConfig: name, default, description (all >= 0, monitor_timeout_s > 0)."""


class SequencerNode(ManagedNode):
    """Runs a deployment sequence: per step it commands the coil mechanism or ARMs and FIREs the
    hairpin actuators of a set, waits for their acknowledgements and the monitor's step_settled,
    and goes to a safe state on any failure. What to do with each input, request and goal is
    SequencerSupervisor's (which core runs, operator authority, when a goal starts; docs/sequencer.md).

    Subscribes (with key_dir, acted on only when signed by their sender, new and fresh):
        /deploy/actuator_ack (deploy_ros_msgs/ActuatorAck), /deploy/actuator_status
        (deploy_ros_msgs/ActuatorStatus), /deploy/coil_state (deploy_ros_msgs/CoilState): answers,
        liveness; /deploy/divergence (deploy_ros_msgs/DivergenceReport): verdict and heartbeat.
    Publishes: /deploy/release_command (deploy_ros_msgs/ReleaseCommand: ARM, FIRE, DISARM),
        /deploy/coil_command (deploy_ros_msgs/CoilCommand: UNCOIL, TENSION_CORDS, STOP), signed;
        /deploy/sequence_state (deploy_ros_msgs/SequenceState): latched, on change, at state_rate_hz;
        /deploy/sequence_events (deploy_ros_msgs/SequenceEvent): every event;
        /deploy/input_rejections (deploy_ros_msgs/InputRejection): every refused input or request.
    Services (a load, resume and confirm_step are the operator's, hold and abort anyone's):
        /sequencer/validate (deploy_ros_msgs/ValidateSequence): check a sequence sent as contents;
            with load, a valid one is loaded (unless a deployment is running).
        /sequencer/hold, /sequencer/resume, /sequencer/abort (deploy_ros_msgs/OperatorCommand);
        /sequencer/confirm_step (deploy_ros_msgs/ConfirmStep): step mode.
    Action: /sequencer/run_deployment (deploy_ros_msgs/RunDeployment), the operator's: run the
        loaded sequence; feedback on change and at state_rate_hz; cancel (anyone's) = abort.
    Parameters:
        sequence_file (string, config/sequence_default.yaml): loaded and validated at start.
        structure.<name>, planning.<name> (config/prototype_1p7m.yaml): a sequence whose release
            order the planner finds inadmissible for this structure and its limits is refused.
        known_actuators (string[], unset = not checked): a sequence naming another id is refused.
        journal_dir (string, "" = a new temporary one): journal <sequence id>-<checksum>.jsonl,
            resumed for the same sequence; one another sequencer holds fails configure.
        key_dir (string, "" = authentication off): keystore (docs/security.md).
        reaction_warn, reaction_stale (string, "hold"; or "continue"), reaction_fatal,
            reaction_settle_timeout (string, "abort"), reaction_actuator_lost ("hold"): hold or abort.
        monitor_timeout_s, future_tolerance_s, actuator_timeout_s, liveness_resume_after_s,
            liveness_hold_timeout_s, start_timeout_s (double): DURATION_PARAMETERS.
        tick_rate_hz (double, 20.0): core.tick rate (timeouts); state_rate_hz (double, 2.0).
    Time (NodeClock, deploy_ros.model.timebase): timeouts and timers on the steady clock, stamps on
    the ROS clock: a step of it makes inputs look future or stale (refused), and nothing fires.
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
        for name, default, description in DURATION_PARAMETERS:
            declare(self, name, default, description)
        declare(self, "tick_rate_hz", 20.0, "core tick rate, Hz")
        declare(self, "state_rate_hz", 2.0, "state rate, Hz")
        self._supervisor: SequencerSupervisor | None = None

    def configure(self) -> None:
        self._keystore = load_keystore(self, (SEQUENCER,))
        self._key = self._keystore and self._keystore.private_key(SEQUENCER)
        self._supervisor = supervisor = SequencerSupervisor(self._supervisor_config())
        self._goal_handle = None  # of the goal taken, until it is answered
        self._results: dict[bytes, RunDeployment.Result] = {}  # of goals about to execute, by goal id
        self._last_key = None
        self._rejections = InputRejections(self)
        self._release_pub = create_topic_publisher(self, ReleaseCommand, topics.RELEASE_COMMAND)
        self._coil_pub = create_topic_publisher(self, CoilCommand, topics.COIL_COMMAND)
        self._state_pub = SignedPublisher(self, SequenceState, topics.SEQUENCE_STATE, self._keystore, SEQUENCER)
        self._event_pub = create_topic_publisher(self, SequenceEvent, topics.SEQUENCE_EVENTS)
        for message_type, topic, call, translation, sender in (
                (ActuatorAck, topics.ACTUATOR_ACK, supervisor.on_ack, sequencing_msgs.ack, actuator_principal),
                (ActuatorStatus, topics.ACTUATOR_STATUS, supervisor.on_status, sequencing_msgs.actuator_status,
                 actuator_principal),
                (CoilState, topics.COIL_STATE, supervisor.on_coil_state, sequencing_msgs.coil_state, COIL_MECHANISM),
                (DivergenceReport, topics.DIVERGENCE, supervisor.on_monitor, sequencing_msgs.divergence_report, MONITOR)):
            SignedSubscription(self, message_type, topic, self._input(call, translation), self._keystore, sender,
                               self._time.stamp, self._rejections, supervisor.config.future_tolerance_s)
        self.create_service(ValidateSequence, topics.VALIDATE.name, self._on_validate)
        for service in (topics.HOLD, topics.RESUME, topics.ABORT):
            command = service.name.rpartition("/")[2]  # hold, resume, abort: the supervisor's method of each
            self.create_service(OperatorCommand, service.name, self._request(getattr(supervisor, command), (
                lambda request, command=command: sequencing_msgs.operator_command_request(request, command))))
        self.create_service(ConfirmStep, topics.CONFIRM_STEP.name,
                            self._request(supervisor.confirm_step, sequencing_msgs.confirm_step_request))
        self._action = ActionServer(self, RunDeployment, topics.RUN_DEPLOYMENT.name, self._execute,
                                    goal_callback=lambda goal: GoalResponse.ACCEPT,
                                    handle_accepted_callback=self._on_goal,
                                    cancel_callback=lambda goal_handle: CancelResponse.ACCEPT)
        # A journal in use at configure is another sequencer's: configure fails (ValueError), never serve.
        sequence_file = value(self, "sequence_file")
        loaded = self._supervisor.load_file(sequence_file, self._time.now(), f"{self.get_name()}/sequence_file "
                                            "parameter", at_start=True)
        self._emit(loaded)  # and the state: the first
        self._startup_events = loaded.events  # the event publisher is not active yet: published at activate
        if not loaded.accepted:
            self.get_logger().error(f"sequence {sequence_file} refused: {loaded.message}")
        self._time.create_timer(1.0 / finite_positive("tick_rate_hz", value(self, "tick_rate_hz")), self._tick)
        self._time.create_timer(1.0 / finite_positive("state_rate_hz", value(self, "state_rate_hz")),
                                lambda: self._publish_state(force=True))

    def activate(self) -> None:
        # What the journal gave at configure (JOURNAL_RESTORED, SAFE_HOLD, a torn tail): logged then, published now.
        for event in self._startup_events:
            self._event_pub.publish(sequencing_msgs.event_msg(event))
        self._startup_events = ()
        self._publish_state(force=True)

    def _supervisor_config(self) -> SupervisorConfig:
        """The parameters (ValueError naming a bad one), as the supervisor takes them."""
        reactions = {name: value(self, f"reaction_{name}") for name, _, _ in REACTION_PARAMETERS}
        for name, _, extra in REACTION_PARAMETERS:
            allowed = "hold or abort" + extra
            if reactions[name] not in allowed.split(" or "):
                raise ValueError(f"parameter reaction_{name} = {reactions[name]!r} must be {allowed}")
        durations = {name: finite_positive(name, value(self, name), allow_zero=name != "monitor_timeout_s")
                     for name, _, _ in DURATION_PARAMETERS}
        known, journal_dir = value(self, "known_actuators"), value(self, "journal_dir")
        operator_key = self._keystore and self._keystore.public_key(OPERATOR)  # what signs the operator's requests
        if self._keystore is not None and operator_key is None:
            raise ValueError(f"parameter key_dir: keystore {self._keystore.directory} has no {OPERATOR} key")
        return SupervisorConfig(
            module=read_module(self), limits=read_limits(self),
            journal_dir=Path(journal_dir) if journal_dir else Path(tempfile.mkdtemp(prefix="deploy_ros_journal_")),
            known_actuators=None if known is None else tuple(string_list(known)), policy=ReactionPolicy(**reactions),
            liveness=LivenessPolicy(durations.pop("liveness_resume_after_s"), durations.pop("liveness_hold_timeout_s")),
            operator_key=operator_key, **durations)

    def _emit(self, reply: Reply, goal_handle=None) -> None:
        """Do what a Reply asks: send its commands (signed), publish its events and rejections, log,
        publish the state if it changed, answer the goal it ended (`goal_handle`, else the one taken)."""
        if not (reply.commands or reply.events or reply.rejections or reply.notes or reply.state_changed
                or reply.outcome):
            return
        for command in reply.commands:
            tag = sign_command(self._key, command) if self._key is not None else b""
            release = isinstance(command, core_types.ReleaseCommand)
            (self._release_pub if release else self._coil_pub).publish(
                (sequencing_msgs.release_command_msg if release else sequencing_msgs.coil_command_msg)(command, tag))
        rejected = {reason for _, reason in reply.rejections}
        for event in reply.events:
            self._event_pub.publish(sequencing_msgs.event_msg(event))
            if event.code not in QUIET and not (event.code is EventCode.INPUT_REJECTED and event.detail in rejected):
                self._log_event(event)  # a rejection logs itself
        for interface, reason in reply.rejections:
            self._rejections.reject(interface, reason)  # logs too, throttled
        for note in reply.notes:
            self.get_logger().info(note)
        self._publish_state(force=reply.state_changed)
        if reply.outcome is not None:
            self._answer_goal(goal_handle or self._goal_handle, reply.outcome)
            self._publish_state(force=True)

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

    def _publish_state(self, force: bool = False) -> None:
        """The state, with the goal's feedback: at once when it changed (or `force`); IDLE, with
        the reason, without a core."""
        now = self._time.now()
        snapshot = self._supervisor.snapshot(now)
        message = (sequencing_msgs.sequence_state_msg(snapshot) if snapshot is not None
                   else sequencing_msgs.idle_state_msg(now.stamp, self._supervisor.refusal))
        key = (message.state, message.stage, message.step_index, tuple(message.released_sets), message.reason,
               message.step_mode, message.sequence_checksum)  # what is new enough to publish at once: not the clocks
        if force or key != self._last_key:
            if key != self._last_key:
                self.get_logger().info(
                    f"state {SequencerState(message.state).name} stage {message.stage} step {message.step_index} "
                    f"{message.step_id}{' reason: ' + message.reason if message.reason else ''}")
            self._last_key = key
            self._state_pub.publish(message)
            if self._goal_handle is not None and snapshot is not None:
                self._goal_handle.publish_feedback(sequencing_msgs.run_deployment_feedback(snapshot))

    def _input(self, call, translation):
        """The callback of a subscription: its message translated, to `call`."""
        return lambda message: self._emit(call(translation(message), self._time.now()))

    def _request(self, call, translation):
        """The callback of an operator service (hold, resume, abort, confirm_step): the request and
        its signature translated, to `call`; the response its reply."""
        def answer(request, response):
            reply = call(*translation(request), self._time.now())
            self._emit(reply)
            response.accepted, response.message = reply.accepted, reply.message
            response.state = int(self._supervisor.state(self._time.now()))
            return response
        return answer

    def _tick(self) -> None:
        if self._goal_handle is not None and self._goal_handle.is_cancel_requested:
            self._emit(self._supervisor.cancel_goal(self._time.now()))
        self._emit(self._supervisor.tick(self._time.now(), self._unmatched_topics()))

    def _unmatched_topics(self) -> list[str]:
        """The command topics nothing subscribes to yet: a node heard may not hear us yet (DDS
        matches each endpoint on its own), and a command sent before its reader matched is lost."""
        return [topic.name for publisher, topic in ((self._coil_pub, topics.COIL_COMMAND),
                                                    (self._release_pub, topics.RELEASE_COMMAND))
                if publisher.get_subscription_count() == 0]

    def _on_validate(self, request, response):
        validation = self._supervisor.validate(*sequencing_msgs.validate_sequence_request(request), self._time.now())
        self._emit(validation)
        response.valid, response.errors = validation.sequence is not None, list(validation.errors)
        response.loaded = validation.accepted and request.load
        if validation.sequence is not None:
            response.sequence_id, response.checksum = validation.sequence.id, validation.sequence.checksum
            response.step_count = len(validation.sequence.steps)
        return response

    def _on_goal(self, goal_handle) -> None:
        """A goal accepted: taken or refused at once, started at once or from the ticks, executed only
        once it has its result. rclpy's events executor iterates a waiting coroutine flat out (a whole
        core): so no coroutine waits through a run, and the goal stays ACCEPTED until then."""
        reply = self._supervisor.begin_goal(*sequencing_msgs.run_deployment_goal(goal_handle.request), self._time.now(),
                                            self._unmatched_topics())
        if reply.accepted:
            self._goal_handle = goal_handle
        self._emit(reply, goal_handle)

    def _answer_goal(self, goal_handle, outcome: RunOutcome) -> None:
        """Execute the goal (_execute), only to hand over its result."""
        if goal_handle is self._goal_handle:
            self._goal_handle = None
        self._results[bytes(goal_handle.goal_id.uuid)] = sequencing_msgs.run_deployment_result(outcome)
        goal_handle.execute()

    def _execute(self, goal_handle) -> RunDeployment.Result:
        """The action's execute callback: the goal's result, known before; canceled, succeeded or aborted."""
        result = self._results.pop(bytes(goal_handle.goal_id.uuid))
        (goal_handle.canceled if goal_handle.is_cancel_requested else goal_handle.succeed if result.success
         else goal_handle.abort)()
        return result

    def release(self) -> None:
        if self._supervisor is not None:
            self._supervisor.close()
            self._supervisor = None


def main(args=None):
    run_node(SequencerNode, args)


if __name__ == "__main__":
    main()
