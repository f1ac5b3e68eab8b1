"""One soak run: `deploy-ros launch --nodes-only` on a fast mock configuration, this process as
flight software and operator over DDS, the run's FaultScenario carried out, and what crossed DDS
recorded into an Observation for the audit.

The operator: sends the run_deployment goal (again after an abort or a sequencer restart, up to
MAX_GOALS: the sequencer resumes from its journal); resumes a HOLD once a second (the sequencer
refuses while the cause lasts); resumes a SAFE_HOLD only when every actuator the journal shows
fired without acknowledgement reports RELEASED, and gives up the run otherwise (it never fires a
hairpin a second time). Gives up after RUN_TIMEOUT_S.
"""
from __future__ import annotations

import copy
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE
from deploy_ros.launcher.config import DEFAULT_CONFIG, RUN_KEYSTORE
from deploy_ros.launcher.display import name_of
from deploy_ros.launcher.operator_key import run_operator_key
from deploy_ros.launcher.processes import Child, ProcessGroup, read_process_table, signal_group, stop_processes
from deploy_ros.model import topics
from deploy_ros.model.messages import ActuatorState, SequencerState
from deploy_ros.security.keys import Keystore
from deploy_ros.sequencing import DEFAULT_SEQUENCE
from deploy_ros.soak.audit import FORGED_COMMAND_ID, Injection, Observation, refused
from deploy_ros.soak.bad_inputs import CATALOGUE, message_type
from deploy_ros.soak.faults import BAD_INPUTS_AT_S, FaultScenario

MAX_GOALS = 6
RUN_TIMEOUT_S = 75.0
STARTUP_TIMEOUT_S = 40.0
INJECTION_SPACING_S = 0.05
"""Between two bad inputs: a keep_last history of depth 1 (sequence_state) would drop the first."""
INJECTION_ROUNDS = 5
"""Bad inputs not yet refused are published again, up to this many times in all."""
INJECTION_ROUND_S = 1.0
"""At least this long between the starts of two rounds, for a refusal to come back."""
SAFE_HOLD_PATIENCE_S = 6.0
"""How long the operator waits for an unacknowledged fire's actuator to report RELEASED."""

FAST_PARAMETERS = {
    "sequencer": {"actuator_timeout_s": 1.5, "monitor_timeout_s": 1.5, "reaction_actuator_lost": "hold",
                  "reaction_fatal": "hold", "start_timeout_s": 10.0},
    "monitor": {"stale_timeout_s": 1.0},
    "coil_mechanism": {"arm_length_m": 0.6, "max_accel_rad_s2": 4.0, "tension_rate_n_s": 6.0},
    "predictor": {"release_duration_s": 1.0},
    "structure_simulator": {"release_duration_s": 1.0},
}
"""A mock deployment of about 10 s: 6 rad of drum at 2 rad/s, 1 s snaps, quick tensioning."""
NODES = ["sequencer", "coil_mechanism", "hairpin_set1=hairpin_actuator", "hairpin_set2=hairpin_actuator",
         "predictor", "structure_simulator", "monitor", "lifecycle_manager"]


@dataclass(frozen=True)
class RunResult:
    deployed: bool
    outcome: str
    goals: int
    duration_s: float
    observation: Observation
    journal: Path | None


def write_run_config(directory: Path, scenario: FaultScenario) -> tuple[Path, dict]:
    """The launch configuration of a run (config/deploy_ros.yaml, FAST_PARAMETERS, the scenario's
    parameters, a fast sequence) in `directory`; its path and the sequence's actuator sets."""
    from deploy_ros.sequencing import load_sequence, write_sequence

    mapping = copy.deepcopy(yaml.safe_load(DEFAULT_SEQUENCE.read_text())["sequence"])
    for step in mapping["steps"]:
        step["ack_timeout_s"] = 1.0
        step["settle_timeout_s"] = {"uncoil": 20.0, "release": 8.0, "tension": 8.0}[step["kind"]]
        if step["kind"] == "uncoil":
            step["rate_rad_s"] = 2.0
    sequence_path = directory / "sequence.yaml"
    write_sequence(sequence_path, mapping)
    document = yaml.safe_load(DEFAULT_CONFIG.read_text())
    layers = [FAST_PARAMETERS, scenario.parameters,
              {name: {"sequence_file": str(sequence_path)} for name in ("sequencer", "predictor", "structure_simulator")},
              {"launcher": {"nodes": NODES, "structure_file": str(DEFAULT_STRUCTURE)}}]
    for layer in layers:
        for name, values in layer.items():
            section = document.setdefault(name, {"ros__parameters": {}})
            section["ros__parameters"] = {**(section.get("ros__parameters") or {}), **values}
    path = directory / "launch.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path, load_sequence(sequence_path).actuator_sets


class _Operator:
    """The soak's operator: an OperatorClient that runs goals and resumes, and on its node the
    soak's own observation of what crosses DDS (the client's events; commands, acks, statuses,
    refusals and measured configurations taken as they come) and the publishers of the bad inputs."""

    def __init__(self, context, seen: Observation, keystore: Keystore | None, operator_key):
        from deploy_ros_msgs.msg import (
            ActuatorAck, ActuatorStatus, CoilCommand, CoilState, InputRejection, ReleaseCommand, StructureConfiguration)

        from deploy_ros.launcher.client import OperatorClient
        from deploy_ros.nodes.qos import topic_qos

        self.client = OperatorClient(context, "soak_operator", keystore, operator_key)
        self.node = self.client.node
        self.seen = seen
        self.template: StructureConfiguration | None = None
        handlers = ((ReleaseCommand, topics.RELEASE_COMMAND, self._on_release),
                    (CoilCommand, topics.COIL_COMMAND, self._on_coil_command),
                    (ActuatorStatus, topics.ACTUATOR_STATUS, self._on_status),
                    (ActuatorAck, topics.ACTUATOR_ACK, self._on_ack),
                    (CoilState, topics.COIL_STATE, self._on_coil_state),
                    (InputRejection, topics.INPUT_REJECTIONS, self._on_rejection),
                    (StructureConfiguration, topics.MEASURED_CONFIGURATION, self._on_measured))
        for type_, topic, handler in handlers:
            self.node.create_subscription(type_, topic.name, handler, topic_qos(topic))
        self.client.follow(topics.SEQUENCE_EVENTS, self._on_event)
        self.publishers = {}
        for bad in CATALOGUE:
            if bad.topic.name not in self.publishers:
                self.publishers[bad.topic.name] = self.node.create_publisher(
                    message_type(bad.topic), bad.topic.name, topic_qos(bad.topic))
        self.parameter_clients = {}

    # ---------------------------------------------------------------- recording

    def _on_release(self, message) -> None:
        if message.command_id >= FORGED_COMMAND_ID:
            return
        self.seen.command_ids.add(message.command_id)
        if message.action == message.FIRE:
            self.seen.fires.append((time.monotonic(), message.actuator_id, message.command_id))

    def _on_coil_command(self, message) -> None:
        if message.command_id < FORGED_COMMAND_ID:
            self.seen.command_ids.add(message.command_id)

    def _on_status(self, message) -> None:
        self._note_accepted(message.actuator_id, message.last_command_id)
        if message.state == message.RELEASED:
            self.seen.released_at.setdefault(message.actuator_id, time.monotonic())

    def _on_ack(self, message) -> None:
        if message.result in (message.RELEASED, message.ALREADY_RELEASED):
            self.seen.released_at.setdefault(message.actuator_id, time.monotonic())

    def _on_coil_state(self, message) -> None:
        self._note_accepted("coil_mechanism", message.last_command_id)

    def _note_accepted(self, source: str, command_id: int) -> None:
        self.seen.highest_accepted_id[source] = max(command_id, self.seen.highest_accepted_id.get(source, 0))

    def _on_event(self, message) -> None:
        if message.code == "SET_RELEASED":
            self.seen.set_released_events.append(message.detail.split()[1])

    def _on_rejection(self, message) -> None:
        self.seen.rejections.append((time.monotonic(), message.node, message.interface, message.reason))

    def _on_measured(self, message) -> None:
        self.template = message

    # ---------------------------------------------------------------- acting

    def set_parameter(self, node_name: str, name: str, value) -> None:
        """Set one parameter of a running node (asynchronously)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        client = self.parameter_clients.get(node_name) or self.node.create_client(
            SetParameters, f"/{node_name}/set_parameters")
        self.parameter_clients[node_name] = client
        client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))

    def unrefused(self) -> list:
        """The catalogue entries some node has not yet reported refusing."""
        return [bad for bad in CATALOGUE if not all(
            any(refused(self.seen, i, node) for i in self.seen.injections if i.name == bad.name) for node in bad.nodes)]

    def heard_by_all(self, bad) -> bool:
        """Whether every node that must refuse `bad` subscribes to its topic yet (a node that is
        starting, or restarting after a kill, cannot refuse what it never received)."""
        listening = {f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                     for info in self.node.get_subscriptions_info_by_topic(bad.topic.name)}
        return set(bad.nodes) <= listening

    def inject(self, bad, keystore) -> None:
        """Publish one bad input of the catalogue and note what must refuse it."""
        self.seen.injections.append(Injection(time.monotonic(), bad.name, bad.topic.name, bad.nodes, bad.reason))
        self.publishers[bad.topic.name].publish(bad.wire(self.client.now(), keystore, self.template))

    def close(self) -> None:
        self.client.close()


def nodes_on_domain(domain_id: int, listen_s: float = 2.0) -> list[str]:
    """The ROS nodes discovered on `domain_id` within `listen_s` (loopback): a soak needs a domain
    of its own, or its audit counts another system's commands (a stopped soak's leftovers did)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("soak_domain_probe", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        end = time.monotonic() + listen_s
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
        names = sorted(name for name in node.get_node_names() if name != "soak_domain_probe")
        executor.shutdown()
        node.destroy_node()
        return names
    finally:
        context.try_shutdown()


def run_once(directory: Path, scenario: FaultScenario, domain_id: int) -> RunResult:
    """Carry out one run in `directory` (created) on ROS domain `domain_id`."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    directory.mkdir(parents=True)
    config_dir = directory / "run-config"
    config_dir.mkdir()
    config_path, actuator_sets = write_run_config(config_dir, scenario)
    run_dir = directory / "run"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    restarts = ProcessGroup(directory, env, table_dir=run_dir, log_prefix="soak-")
    deploy_ros = str(Path(sys.executable).parent / "deploy-ros")
    launcher = Child.start("launcher", [deploy_ros, "launch", str(config_path), "--run-dir", str(run_dir),
                                        "--nodes-only"], env, directory / "soak-launcher.log")
    seen = Observation(actuator_sets=dict(actuator_sets), set_order=list(actuator_sets))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    started, goals, deployed, operator = time.monotonic(), 0, False, None
    try:
        outcome = _wait_started(launcher, run_dir, started)
        if not outcome:
            operator = _Operator(context, seen, Keystore.load(run_dir / RUN_KEYSTORE), run_operator_key(run_dir))
            outcome = _wait_ready(operator, [a for members in actuator_sets.values() for a in members])
        if not outcome:
            deployed, outcome, goals = _operate(operator, restarts, scenario, run_dir)
    finally:
        if operator is not None:
            operator.close()
        context.try_shutdown()
        stop_processes([launcher, *restarts.children], ((signal.SIGINT, 10.0), (signal.SIGTERM, 2.0),
                                                        (signal.SIGKILL, 5.0)))
        for entry in read_process_table(run_dir).values():  # nodes the launcher could not stop
            signal_group(entry.pid, signal.SIGKILL)
    journals = sorted((run_dir / "journal").glob("*.jsonl"))
    return RunResult(deployed, outcome, goals, time.monotonic() - started, seen, journals[0] if journals else None)


def _wait_started(launcher: Child, run_dir: Path, started: float) -> str:
    """Wait until the launcher has started every node (its node table lists them all, so the
    run's keystore is there too); "" or the problem."""
    while len(read_process_table(run_dir)) < len(NODES):
        if launcher.poll() is not None:
            return f"the launcher exited with code {launcher.poll()}: {launcher.log_tail(3)}"
        if time.monotonic() - started > STARTUP_TIMEOUT_S:
            return f"the nodes were not started within {STARTUP_TIMEOUT_S:g} s"
        time.sleep(0.1)
    return ""


def _wait_ready(operator: _Operator, actuator_ids: list[str]) -> str:
    """The run's readiness wait (launcher.readiness), then a measured configuration to corrupt,
    within STARTUP_TIMEOUT_S of the nodes' start (as the launcher's startup_timeout_s); "" or the problem."""
    from deploy_ros.launcher.readiness import wait_ready

    started = time.monotonic()
    problem = wait_ready(operator.client, actuator_ids, STARTUP_TIMEOUT_S, operator.client.spin, lambda: None)
    while not problem and operator.template is None:
        if time.monotonic() - started > STARTUP_TIMEOUT_S:
            return f"no measured configuration within {STARTUP_TIMEOUT_S:g} s"
        operator.client.spin()
    return problem or ""


def _state_text(state) -> str:
    """A SequenceState for an outcome: its name, and its reason when it gives one."""
    if state is None:
        return "unknown (no state heard)"
    name = name_of(SequencerState, state.state)
    return f"{name}: {state.reason}" if state.reason else f"{name} (no reason given)"


def _operate(operator: _Operator, nodes: ProcessGroup, scenario: FaultScenario,
             run_dir: Path) -> tuple[bool, str, int]:
    """Run the deployment through the scenario, killing and restarting nodes with `nodes`;
    (deployed, outcome, goals sent)."""
    from deploy_ros_msgs.msg import SequenceState

    from deploy_ros.sequencing import JournalError, replay

    client = operator.client
    keystore = client.keystore
    start = time.monotonic()
    pending_kills = list(scenario.kills)
    restarts: list[tuple[float, str]] = []
    bad_inputs, rounds, next_injection_s, round_started_s = list(CATALOGUE), 1, BAD_INPUTS_AT_S, BAD_INPUTS_AT_S
    dropout_started = dropout_ended = False
    goals, last_resume, safe_hold_since = 0, 0.0, None
    client.send_goal()
    goals += 1
    while True:
        client.spin()
        elapsed = time.monotonic() - start
        if bad_inputs and elapsed >= next_injection_s and operator.heard_by_all(bad_inputs[0]):
            operator.inject(bad_inputs.pop(0), keystore)
            next_injection_s = elapsed + INJECTION_SPACING_S
            if not bad_inputs and rounds < INJECTION_ROUNDS:
                rounds += 1
                bad_inputs = operator.unrefused()
                round_started_s = next_injection_s = max(next_injection_s, round_started_s + INJECTION_ROUND_S)
        while pending_kills and elapsed >= pending_kills[0].at_s:
            kill = pending_kills.pop(0)
            nodes.kill(kill.process)
            restarts.append((elapsed + kill.restart_after_s, kill.process))
            if kill.process == "sequencer":
                client.forget_state()  # wait for the restarted one's state
                client.forget_goal()
        for due, name in [r for r in restarts if elapsed >= r[0]]:
            restarts.remove((due, name))
            nodes.restart(name)
        if scenario.dropout and not dropout_started and elapsed >= scenario.dropout[0]:
            operator.set_parameter("structure_simulator", "fault_dropout", True)
            dropout_started = True
        if scenario.dropout and dropout_started and not dropout_ended and elapsed >= sum(scenario.dropout):
            operator.set_parameter("structure_simulator", "fault_dropout", False)
            dropout_ended = True
        state = client.state
        if elapsed > RUN_TIMEOUT_S:
            return False, f"gave up after {RUN_TIMEOUT_S:g} s in state {_state_text(state)}", goals
        if state is None:
            continue
        if state.state == SequenceState.COMPLETE:
            return True, "deployed", goals
        if client.goal_lost():
            client.forget_goal()
        if state.state in (SequenceState.READY, SequenceState.ABORTED) and client.goal_over() and not restarts:
            if goals >= MAX_GOALS:
                return False, f"not deployed after {goals} goals, state {_state_text(state)}", goals
            if time.monotonic() - last_resume > 1.0:
                client.send_goal()
                goals += 1
                last_resume = time.monotonic()
        elif state.state == SequenceState.HOLD and time.monotonic() - last_resume > 1.0 and not restarts:
            client.command("resume", "soak operator")
            last_resume = time.monotonic()
        elif state.state == SequenceState.SAFE_HOLD:
            safe_hold_since = safe_hold_since or time.monotonic()
            try:
                journal = sorted((run_dir / "journal").glob("*.jsonl"))[0]
                unconfirmed = [f.actuator_id for f in replay(journal).unconfirmed_fires]
            except (IndexError, JournalError) as error:
                return False, f"journal unreadable in SAFE_HOLD: {error}", goals
            if all(a in client.actuators and client.actuators[a].state == ActuatorState.RELEASED
                   for a in unconfirmed):
                if time.monotonic() - last_resume > 1.0:
                    client.command("resume", "soak operator")
                    last_resume = time.monotonic()
            elif time.monotonic() - safe_hold_since > SAFE_HOLD_PATIENCE_S:
                return False, f"SAFE_HOLD: {', '.join(unconfirmed)} not released; operator gives up", goals
        if state.state != SequenceState.SAFE_HOLD:
            safe_hold_since = None
