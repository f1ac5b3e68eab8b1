"""Safety under bad input over real DDS with every node its own process: bad input on
every topic, service and action refused with the reason and changing nothing, and a restarted
actuator refusing the replay of commands captured before its restart."""
import os
import signal
import sys
import time

from system_harness import ALL_ACTUATORS, STRUCTURE, call, child_pid, launch, observe, system_config

from deploy_ros.launcher.operator_key import run_operator_key
from deploy_ros.launcher.requests import OperatorRequests
from deploy_ros.model import messages, topics
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.security.auth import sign_command
from deploy_ros.security.keys import SEQUENCER, Keystore
from deploy_ros.soak.audit import FORGED_COMMAND_ID
from deploy_ros.soak.bad_inputs import CATALOGUE, message_type


def _pause(ros_node, seconds: float) -> None:
    end = time.monotonic() + seconds
    ros_node.spin_until(lambda: time.monotonic() > end, seconds + 5, "a pause")


def _rejections(ros_node) -> list:
    from deploy_ros_msgs.msg import InputRejection
    received = []
    ros_node.node.create_subscription(InputRejection, topics.INPUT_REJECTIONS.name, received.append,
                                      topic_qos(topics.INPUT_REJECTIONS))
    return received


def _restart(spawn, name: str, executable: str, run_dir):
    return spawn([sys.executable, "-m", f"deploy_ros.nodes.{executable}", "--ros-args", "-r", f"__node:={name}",
                  "--params-file", str(STRUCTURE), "--params-file", str(run_dir / "parameters.yaml")],
                 name=f"{name} again")


def _refused(rejections, node: str, interface: str, fragment: str) -> bool:
    return any(r.node == node and r.interface == interface and fragment in r.reason for r in rejections)


def test_bad_input_on_every_interface_is_refused_with_the_reason_and_changes_nothing(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.action import RunDeployment
    from deploy_ros_msgs.msg import ActuatorAck, ActuatorStatus, CoilState, ReleaseCommand, StructureConfiguration
    from deploy_ros_msgs.srv import ConfirmStep, OperatorCommand, ValidateSequence
    from rcl_interfaces.srv import SetParameters
    from rclpy.action import ActionClient
    from rclpy.parameter import Parameter

    seen = observe(ros_node)
    rejections = _rejections(ros_node)
    statuses, acks, measured = {}, [], []
    node = ros_node.node
    node.create_subscription(ActuatorStatus, topics.ACTUATOR_STATUS.name,
                             lambda m: statuses.__setitem__(m.actuator_id, m), topic_qos(topics.ACTUATOR_STATUS))
    node.create_subscription(ActuatorAck, topics.ACTUATOR_ACK.name, acks.append, topic_qos(topics.ACTUATOR_ACK))
    node.create_subscription(StructureConfiguration, topics.MEASURED_CONFIGURATION.name, measured.append,
                             topic_qos(topics.MEASURED_CONFIGURATION))
    publishers = {bad.topic.name: node.create_publisher(message_type(bad.topic), bad.topic.name, topic_qos(bad.topic))
                  for bad in CATALOGUE}
    run_dir = tmp_path / "run"
    launcher = launch(spawn, system_config(tmp_path), run_dir, "--nodes-only")
    ros_node.spin_until(lambda: set(statuses) == set(ALL_ACTUATORS) and measured and seen.coil and seen.state()
                        and all(p.get_subscription_count() for p in publishers.values()), 60, "every node up")
    keystore = Keystore.load(run_dir / "keys")
    journal_before = {p.name: p.read_bytes() for p in (run_dir / "journal").glob("*.jsonl")}

    # Every topic a node subscribes to: the catalogue, refused by each node named, with the reason.
    # What is not refused yet is sent again: a keep_last history may drop a sample before it is taken.
    def missing():
        return [bad for bad in CATALOGUE if not all(_refused(rejections, n, bad.topic.name, bad.reason)
                                                    for n in bad.nodes)]
    for _ in range(5):
        for bad in missing():
            now = node.get_clock().now().nanoseconds / 1e9
            publishers[bad.topic.name].publish(bad.wire(now, keystore, measured[-1]))
            _pause(ros_node, 0.05)
        _pause(ros_node, 0.5)
    assert not missing(), f"not refused: {[b.name for b in missing()]}"

    # Every service and the action, asked by the operator (signed when the run has a keystore):
    # refused with the reason, also on /deploy/input_rejections.
    operator = OperatorRequests(node, run_operator_key(run_dir))
    requests = [
        (OperatorCommand, topics.HOLD.name, operator.command("hold", "x" * 501), "longer than 500"),
        (OperatorCommand, topics.RESUME.name, operator.command("resume", "r"), "cannot resume in state READY"),
        (OperatorCommand, topics.ABORT.name, operator.command("abort", "y" * 600), "longer than 500"),
        (ConfirmStep, topics.CONFIRM_STEP.name, operator.confirm_step(3), "no step awaits confirmation"),
        (ValidateSequence, topics.VALIDATE.name, operator.validate("sequence: [", load=True), "refused"),
    ]
    for service_type, name, request, reason in requests:
        response = call(ros_node, service_type, name, request)
        refused = not response.valid if service_type is ValidateSequence else not response.accepted
        assert refused, (name, response)
        ros_node.spin_until(lambda: _refused(rejections, "/sequencer", name, reason), 10, f"refusal on {name}")
    client = ActionClient(node, RunDeployment, topics.RUN_DEPLOYMENT.name)
    ros_node.spin_until(client.server_is_ready, 10, "the action server")
    goal = ros_node.wait_future(client.send_goal_async(operator.goal(sequence_checksum="sha256:" + "0" * 64)),
                                10, "goal response")
    result = ros_node.wait_future(goal.get_result_async(), 10, "goal result").result
    assert not result.success and result.reason.startswith("the goal names sequence sha256:000"), result.reason
    ros_node.spin_until(lambda: _refused(rejections, "/sequencer", topics.RUN_DEPLOYMENT.name, "refused"), 10,
                        "refusal of the goal")
    for node_name, parameter, value, reason in (("hairpin_set1", "fault_stuck", "set2_arm0", "not hosted"),
                                                ("structure_simulator", "fault_lagging_arm", 7, "lagging_arm"),
                                                ("coil_mechanism", "fault_jam_at_extension", 3.0, "within 0..1")):
        response = call(ros_node, SetParameters, f"/{node_name}/set_parameters", SetParameters.Request(
            parameters=[Parameter(parameter, value=value).to_parameter_msg()]))
        assert not response.results[0].successful and reason in response.results[0].reason
        ros_node.spin_until(lambda: _refused(rejections, f"/{node_name}", f"{node_name}/set_parameters", reason),
                            10, f"refusal of {parameter}")

    # Nothing changed: no command accepted anywhere, the sequencer READY, its journal as it was.
    _pause(ros_node, 1.0)
    assert all(s.state == ActuatorStatus.SAFE and s.last_command_id == 0 for s in statuses.values()), statuses
    assert seen.coil[-1][1].state == CoilState.IDLE and seen.coil[-1][1].last_command_id == 0
    genuine = [c for _, c in seen.commands + seen.coil_commands if c.command_id < FORGED_COMMAND_ID]
    assert seen.state().state == seen.state().READY and not genuine  # only the forged ones went out
    assert {p.name: p.read_bytes() for p in (run_dir / "journal").glob("*.jsonl")} == journal_before
    sequencer_log = (run_dir / "sequencer.log").read_text()
    assert "input on /deploy/actuator_ack rejected: " in sequencer_log  # the reasons are logged too (throttled)
    assert launcher.poll() is None

    # A restarted actuator keeps its counter and its released hairpin: captured commands are replays.
    release = node.create_publisher(ReleaseCommand, topics.RELEASE_COMMAND.name, topic_qos(topics.RELEASE_COMMAND))
    captured = []
    for command_id, action in ((1, messages.ReleaseAction.ARM), (2, messages.ReleaseAction.FIRE)):
        now = node.get_clock().now().nanoseconds / 1e9
        command = messages.ReleaseCommand(now, now + 1.0, "set1_arm0", "set1", 1, action, command_id, 99)
        captured.append(sequencing_msgs.release_command_msg(command, sign_command(keystore.private_key(SEQUENCER), command)))
        release.publish(captured[-1])
        _pause(ros_node, 0.2)
    ros_node.spin_until(lambda: statuses["set1_arm0"].state == ActuatorStatus.RELEASED, 10, "set1_arm0 released")
    os.kill(child_pid(launcher, "hairpin_set1"), signal.SIGKILL)
    _pause(ros_node, 0.5)
    restarted_at = node.get_clock().now().nanoseconds / 1e9
    _restart(spawn, "hairpin_set1", "hairpin_actuator", run_dir)
    ros_node.spin_until(lambda: sequencing_msgs.from_time(statuses["set1_arm0"].stamp) > restarted_at, 30,
                        "status of the restarted actuator")
    assert statuses["set1_arm0"].state == ActuatorStatus.RELEASED and statuses["set1_arm0"].last_command_id == 2
    for message in captured:
        release.publish(message)
        _pause(ros_node, 0.1)
    ros_node.spin_until(lambda: sum(_refused([r], "/hairpin_set1", topics.RELEASE_COMMAND.name, "replayed")
                                    for r in rejections) >= 2, 10, "both replays refused")
    assert statuses["set1_arm0"].last_command_id == 2

