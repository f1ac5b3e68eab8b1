"""A deployment under attack, over real DDS with every node its own process: while it runs, a
separate process (the test) forges, replays and re-signs what the sequencer and the monitor act on,
each at the moment it used to do harm. None may fire, reorder or abort anything: the deployment
completes, every hairpin fires once and in order, and each forgery is refused with its reason."""
import time

from system_harness import ALL_ACTUATORS, launch, observe, run_to_exit, system_config

from deploy_ros.model import messages, topics
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.nodes.signing import label, sign_serialized
from deploy_ros.security.keys import Keystore
from deploy_ros.security.messages import Signer

COMPROMISED = "set1_arm2"
"""The actuator whose private key the attacker holds: it may speak for itself, for no one else."""


def test_forgeries_and_replays_during_a_deployment_fire_reorder_and_abort_nothing(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import (
        ActuatorAck, ActuatorStatus, CoilCommand, CoilState, DivergenceReport, ReleaseCommand, SequenceState,
        StructureConfiguration)
    from rclpy.serialization import serialize_message

    seen = observe(ros_node)
    node = ros_node.node
    run_dir = tmp_path / "run"
    launcher = launch(spawn, system_config(tmp_path, uncoil_rate=1.0), run_dir)
    publishers = {topic.name: node.create_publisher(type_, topic.name, topic_qos(topic)) for type_, topic in (
        (CoilState, topics.COIL_STATE), (CoilCommand, topics.COIL_COMMAND),
        (DivergenceReport, topics.DIVERGENCE), (ActuatorAck, topics.ACTUATOR_ACK),
        (ActuatorStatus, topics.ACTUATOR_STATUS), (ReleaseCommand, topics.RELEASE_COMMAND),
        (StructureConfiguration, topics.MEASURED_CONFIGURATION), (SequenceState, topics.SEQUENCE_STATE))}
    raw_coil, measured, forged_counters, done = [], [], set(), set()
    node.create_subscription(CoilState, topics.COIL_STATE.name, raw_coil.append, topic_qos(topics.COIL_STATE),
                             raw=True)
    node.create_subscription(StructureConfiguration, topics.MEASURED_CONFIGURATION.name, measured.append,
                             topic_qos(topics.MEASURED_CONFIGURATION))

    def now() -> float:
        return node.get_clock().now().nanoseconds * 1e-9

    def send(topic, message, signed_by: str | None = None) -> None:
        """Publish `message` unsigned, or signed by a key the attacker holds."""
        message.auth_counter, message.auth_tag = time.time_ns(), []
        forged_counters.add(message.auth_counter)
        if signed_by is None:
            publishers[topic.name].publish(message)
            return
        keystore = Keystore.load(run_dir / "keys")
        signer = Signer(keystore.private_key(signed_by), label(type(message)))
        raw = sign_serialized(serialize_message(message), signer)
        forged_counters.add(int.from_bytes(raw[-76:-68], "little"))
        publishers[topic.name].publish(raw)

    replayed_fires: set[int] = set()

    def attack() -> None:
        state = seen.state()
        genuine = [m for _, m in seen.coil if m.auth_counter not in forged_counters]
        if state is None or not genuine:
            return
        coil = genuine[-1]
        if state.step_id == "uncoil" and 0.1 < coil.extension < 0.5 and "coil" not in done:
            done.add("coil")
            extended = sequencing_msgs.coil_state_msg(messages.CoilState(
                now(), CoilState.EXTENDED, coil.drum_angle_rad, 1.0, 0.0, True, 0.0, coil.last_command_id))
            send(topics.COIL_STATE, extended)  # the forged EXTENDED that once fired set 1 while coiled
            send(topics.COIL_STATE, extended, signed_by=COMPROMISED)  # an actuator speaking for the coil
            publishers[topics.COIL_STATE.name].publish(raw_coil[-1])  # a replay of the coil's own state
            next_id = coil.last_command_id + 1  # a forged coil command with the sequencer's next id
            publishers[topics.COIL_COMMAND.name].publish(sequencing_msgs.coil_command_msg(messages.CoilCommand(
                now(), now() + 1.0, next_id, 0, messages.CoilAction.STOP)))
        if state.step_id == "release_set1" and state.stage == SequenceState.STAGE_SETTLING and "report" not in done:
            done.add("report")
            settled = sequencing_msgs.divergence_report_msg(_verdict(now(), state.step_index))
            send(topics.DIVERGENCE, settled)  # the forged "settled" that once fired set 2 early
            send(topics.DIVERGENCE, settled, signed_by=COMPROMISED)
            send(topics.SEQUENCE_STATE, _state(now(), state.step_index + 2))
        set2_arms = [c for _, c in seen.commands if c.set_id == "set2" and c.action == ReleaseCommand.ARM]
        if set2_arms and "acks" not in done:
            done.add("acks")
            arm = set2_arms[-1]  # a copied ALREADY_RELEASED racing the genuine ACCEPTED
            send(topics.ACTUATOR_ACK, sequencing_msgs.ack_msg(messages.ActuatorAck(
                now(), arm.actuator_id, arm.command_id, int(arm.action), messages.AckResult.ALREADY_RELEASED)))
            send(topics.ACTUATOR_STATUS, sequencing_msgs.actuator_status_msg(_released_status(now(), "set2_arm0")))
            if measured:
                wrong = measured[-1]
                wrong.header.stamp = sequencing_msgs.to_time(now())
                wrong.squares[0].outer_fold_deg += 30.0
                wrong.auth_counter = time.time_ns()  # a fresh counter: not refused as a replay first
                publishers[topics.MEASURED_CONFIGURATION.name].publish(wrong)  # tampered, its tag kept
                send(topics.MEASURED_CONFIGURATION, wrong)
        for _, command in seen.commands:  # every genuine FIRE replayed at once, racing the original
            if command.action == ReleaseCommand.FIRE and command.command_id not in replayed_fires:
                replayed_fires.add(command.command_id)
                publishers[topics.RELEASE_COMMAND.name].publish(command)

    deadline = time.monotonic() + 120
    while launcher.poll() is None and time.monotonic() < deadline:
        ros_node.executor.spin_once(timeout_sec=0.02)
        attack()
    assert run_to_exit(ros_node, launcher) == 0, launcher.output()
    assert done == {"coil", "report", "acks"}, done  # every attack went out while it could do harm
    output = launcher.output()
    assert "DEPLOYED in" in output and "NOT DEPLOYED" not in output

    fires = {c.command_id: c for _, c in seen.commands if c.action == ReleaseCommand.FIRE}
    order = [c.actuator_id for c in sorted(fires.values(), key=lambda c: c.command_id)]
    assert sorted(order) == ALL_ACTUATORS and sorted(order[:4]) == ALL_ACTUATORS[:4]  # once each, set 1 first
    genuine_coil = [(t, m) for t, m in seen.coil if m.auth_counter not in forged_counters]
    extended_at = min(t for t, m in genuine_coil if m.state == CoilState.EXTENDED)
    first_fire_at = min(t for t, c in seen.commands if c.action == ReleaseCommand.FIRE)
    assert first_fire_at > extended_at  # not before the drum itself said EXTENDED
    genuine_settled = min(t for t, r in seen.reports if r.auth_counter not in forged_counters
                          and r.step_index == 1 and r.step_settled)
    set2_first_fire = min(t for t, c in seen.commands if c.action == ReleaseCommand.FIRE and c.set_id == "set2")
    assert set2_first_fire > genuine_settled  # only once the monitor itself saw set 1 latched
    codes = seen.codes()
    assert "ABORTED" not in codes and "HOLD" not in codes and "NACK" not in codes, codes

    def refused(node_name, topic, fragment):
        return any(r.node == node_name and r.interface == topic.name and fragment in r.reason
                   for _, r in seen.rejections)
    for node_name, topic, fragment in (
            ("/sequencer", topics.COIL_STATE, "carries no signature"),
            ("/sequencer", topics.COIL_STATE, "not coil_mechanism's"),
            ("/sequencer", topics.COIL_STATE, "replayed"),
            ("/coil_mechanism", topics.COIL_COMMAND, "unauthenticated"),
            ("/sequencer", topics.DIVERGENCE, "carries no signature"),
            ("/sequencer", topics.DIVERGENCE, "not monitor's"),
            ("/monitor", topics.SEQUENCE_STATE, "carries no signature"),
            ("/sequencer", topics.ACTUATOR_ACK, "carries no signature"),
            ("/sequencer", topics.ACTUATOR_STATUS, "carries no signature"),
            ("/monitor", topics.MEASURED_CONFIGURATION, "not sensor's"),
            ("/monitor", topics.MEASURED_CONFIGURATION, "carries no signature")):
        assert refused(node_name, topic, fragment), (node_name, topic.name, fragment)
    print(f"\nattacks refused: {len(seen.rejections)} rejections; FIREs replayed: {len(replayed_fires)}; "
          f"deployment completed with every hairpin fired once, in order")


def _verdict(stamp_s: float, step_index: int):
    from deploy_ros.monitoring.monitor import MonitorVerdict
    return MonitorVerdict(stamp_s=stamp_s, level=0, step_index=step_index, step_settled=True, measurement_age_s=0.01)


def _state(stamp_s: float, step_index: int):
    from deploy_ros_msgs.msg import SequenceState
    message = SequenceState(state=SequenceState.RUNNING, stage=SequenceState.STAGE_SETTLING, step_index=step_index,
                            step_count=4)
    message.header.stamp = sequencing_msgs.to_time(stamp_s)
    return message


def _released_status(stamp_s: float, actuator_id: str):
    from deploy_ros.model.messages import ActuatorState, ActuatorStatus
    return ActuatorStatus(stamp_s, actuator_id, "set2", ActuatorState.RELEASED, 0)
