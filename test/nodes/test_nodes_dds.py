"""Single nodes over real DDS, driven by the test's node, which brings them up through their
lifecycle services: the hairpin actuator (signed ARM/FIRE, signed acks, no answer to a forged
command, idempotent release, faults at run time), the coil mechanism (uncoil, jam), the
sequencer's refusal of a bad sequence (IDLE with the reason, validate, a goal refused), its
refusal to configure while another sequencer holds its journal, and a node that refuses to
configure on a bad parameter or file and publishes nothing."""
import os
import re
import sys
import time

import pytest
import yaml

from lifecycle_harness import bring_up, state, transition
from system_harness import STRUCTURE, call, fast_sequence, set_parameters
from security_harness import check
from deploy_ros.model import topics
from deploy_ros.model import messages
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.nodes.signing import label, split_signed, message_stamp
from deploy_ros.security.auth import sign_command
from deploy_ros.security.keys import SEQUENCER, Keystore, create_keystore
from deploy_ros.security.messages import Verifier
from deploy_ros.sequencing import Journal, load_validated, write_sequence


def _node(spawn, executable: str, name: str, params: dict, tmp_path):
    """The node's process, UNCONFIGURED (its lifecycle services up)."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({name: {"ros__parameters": params}}))
    return spawn([sys.executable, "-m", f"deploy_ros.nodes.{executable}", "--ros-args", "-r", f"__node:={name}",
                  "--params-file", str(STRUCTURE), "--params-file", str(path)], name=name)


def _now(ros_node) -> float:
    return ros_node.node.get_clock().now().nanoseconds / 1e9


def test_hairpin_actuator_releases_only_on_an_authentic_arm_then_fire(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import ActuatorAck, ActuatorStatus, InputRejection, ReleaseCommand
    from rclpy.serialization import deserialize_message

    keystore = Keystore.load(create_keystore(tmp_path / "keys", ["a0", "a1"]))
    key = keystore.private_key(SEQUENCER)
    _node(spawn, "hairpin_actuator", "hp", {"actuator_ids": ["a0", "a1"], "set_ids": ["s", "s"],
                                            "key_dir": str(keystore.directory), "release_latency_s": 0.05}, tmp_path)
    bring_up(ros_node, "hp")
    acks, status, raw_acks, rejections = [], {}, [], []
    node = ros_node.node

    def on_ack(raw):
        raw_acks.append(raw)
        acks.append(deserialize_message(raw, ActuatorAck))

    node.create_subscription(ActuatorAck, topics.ACTUATOR_ACK.name, on_ack, topic_qos(topics.ACTUATOR_ACK),
                             raw=True)
    node.create_subscription(InputRejection, topics.INPUT_REJECTIONS.name, rejections.append,
                             topic_qos(topics.INPUT_REJECTIONS))
    node.create_subscription(ActuatorStatus, topics.ACTUATOR_STATUS.name,
                             lambda m: status.__setitem__(m.actuator_id, m.state), topic_qos(topics.ACTUATOR_STATUS))
    publisher = node.create_publisher(ReleaseCommand, topics.RELEASE_COMMAND.name,
                                      topic_qos(topics.RELEASE_COMMAND))
    ros_node.spin_until(lambda: set(status) == {"a0", "a1"} and publisher.get_subscription_count() > 0, 30,
                        "actuator status")
    next_id = iter(range(1, 100))

    def send(actuator, action, token, sign=True):
        now = _now(ros_node)
        command = messages.ReleaseCommand(now, now + 2.0, actuator, "s", 0, action, next(next_id), token)
        publisher.publish(sequencing_msgs.release_command_msg(command, sign_command(key, command) if sign else b""))
        ros_node.spin_until(lambda: any(a.command_id == command.command_id for a in acks)
                            or any(f"command {command.command_id} not answered" in r.reason for r in rejections)
                            or action == messages.ReleaseAction.FIRE, 10, "an ack or a refusal")
        return command

    unsigned = send("a0", messages.ReleaseAction.ARM, 77, sign=False)
    send("a0", messages.ReleaseAction.ARM, 77)
    fire = send("a0", messages.ReleaseAction.FIRE, 77)
    ros_node.spin_until(lambda: status.get("a0") == ActuatorStatus.RELEASED, 10, "a0 released")
    again = send("a0", messages.ReleaseAction.FIRE, 77)
    ros_node.spin_until(lambda: any(a.command_id == again.command_id for a in acks), 10, "second FIRE's ack")
    result = {a.command_id: a for a in acks}
    assert unsigned.command_id not in result  # a forged command is refused, not answered for the sequencer
    assert any("unauthenticated" in r.reason and f"command {unsigned.command_id}" in r.reason for r in rejections)
    verifier = Verifier(keystore, label(ActuatorAck), max_age_s=60.0)
    for raw, ack in zip(raw_acks, acks):  # every ack is signed by its own actuator, with growing counters
        body, counter, signature = split_signed(raw)
        assert check(verifier, ack.actuator_id, counter, message_stamp(raw), _now(ros_node), body, signature) is None
        verifier.accept(ack.actuator_id, counter)
        other = "a1" if ack.actuator_id == "a0" else "a0"
        assert "not" in check(Verifier(keystore, label(ActuatorAck)), other, counter, message_stamp(raw), _now(ros_node),
                              body, signature)
    assert result[fire.command_id].result == ActuatorAck.RELEASED
    assert result[again.command_id].result == ActuatorAck.ALREADY_RELEASED  # idempotent
    assert status["a1"] == ActuatorStatus.SAFE

    # Faults at run time: a1 answers FIRE with FAILED and goes to FAULT; an id not hosted is refused.
    set_parameters(ros_node, "hp", {"fault_nack": "a1"})
    send("a1", messages.ReleaseAction.ARM, 5)
    failed = send("a1", messages.ReleaseAction.FIRE, 5)
    ros_node.spin_until(lambda: any(a.command_id == failed.command_id for a in acks), 10, "a1's FIRE ack")
    assert {a.command_id: a for a in acks}[failed.command_id].result == ActuatorAck.FAILED
    ros_node.spin_until(lambda: status.get("a1") == ActuatorStatus.FAULT, 10, "a1 in FAULT")
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    refused = call(ros_node, SetParameters, "/hp/set_parameters", SetParameters.Request(
        parameters=[Parameter("fault_stuck", value="zz").to_parameter_msg()]))
    assert not refused.results[0].successful and "not hosted" in refused.results[0].reason


def test_coil_mechanism_uncoils_and_jams_when_told(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import CoilCommand, CoilState

    _node(spawn, "coil_mechanism", "coil", {"arm_length_m": 0.6, "max_accel_rad_s2": 4.0}, tmp_path)
    bring_up(ros_node, "coil")
    states = []
    ros_node.node.create_subscription(CoilState, topics.COIL_STATE.name, states.append,
                                      topic_qos(topics.COIL_STATE))
    publisher = ros_node.node.create_publisher(CoilCommand, topics.COIL_COMMAND.name,
                                               topic_qos(topics.COIL_COMMAND))
    ros_node.spin_until(lambda: states and publisher.get_subscription_count() > 0, 30, "coil state")
    set_parameters(ros_node, "coil", {"fault_jam_at_extension": 0.3})
    now = _now(ros_node)
    publisher.publish(sequencing_msgs.coil_command_msg(messages.CoilCommand(
        now, now + 2.0, 1, 0, messages.CoilAction.UNCOIL, rate_rad_s=2.0, target_extension=1.0)))
    ros_node.spin_until(lambda: states[-1].state == CoilState.JAMMED, 15, "the jam")
    jammed = states[-1]
    assert jammed.extension == 0.3 and jammed.brake_engaged and "jammed" in jammed.fault
    assert any(s.state == CoilState.UNCOILING for s in states) and jammed.last_command_id == 1
    t0, count = time.monotonic(), len(states)
    end = t0 + 1.0
    ros_node.spin_until(lambda: time.monotonic() > end, 5, "1 s of states")
    assert 12 <= len(states) - count <= 25  # 20 Hz


def test_sequencer_refuses_a_bad_sequence_and_loads_a_valid_one(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.action import RunDeployment
    from deploy_ros_msgs.msg import SequenceState
    from deploy_ros_msgs.srv import ValidateSequence
    from rclpy.action import ActionClient

    good = fast_sequence(tmp_path / "good.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text(good.read_text().replace("checksum: sha256:", "checksum: sha256:0"))
    _node(spawn, "sequencer", "sequencer", {"sequence_file": str(bad), "journal_dir": str(tmp_path / "journal"),
                                            "known_actuators": [f"set1_arm{a}" for a in range(4)],
                                            "start_timeout_s": 0.5}, tmp_path)
    bring_up(ros_node, "sequencer")
    states = []
    ros_node.node.create_subscription(SequenceState, topics.SEQUENCE_STATE.name, states.append,
                                      topic_qos(topics.SEQUENCE_STATE))
    ros_node.spin_until(lambda: states, 30, "the latched sequence state")
    assert states[-1].state == SequenceState.IDLE and "refused" in states[-1].reason and "checksum" in states[-1].reason

    # The good file names set2 actuators the inventory does not know: refused with that reason.
    response = call(ros_node, ValidateSequence, "/sequencer/validate",
                    ValidateSequence.Request(sequence_yaml=good.read_text(), load=True))
    assert not response.valid and not response.loaded
    assert any("unknown actuator 'set2_arm0'" in e for e in response.errors)
    assert states[-1].state == SequenceState.IDLE

    # A sequence within the inventory (two sets of set1's actuators, released 1 then 2,3) is
    # valid; checked only, it is not loaded; with load it becomes the loaded sequence.
    mapping = yaml.safe_load(good.read_text())["sequence"]
    mapping["id"] = "set1-only"
    mapping["actuators"] = {"set1a": ["set1_arm0", "set1_arm1"], "set1b": ["set1_arm2", "set1_arm3"]}
    mapping["steps"][1]["set"], mapping["steps"][2]["set"] = "set1a", "set1b"
    one_set = tmp_path / "one_set.yaml"
    write_sequence(one_set, mapping)
    checked = call(ros_node, ValidateSequence, "/sequencer/validate",
                   ValidateSequence.Request(sequence_yaml=one_set.read_text()))
    assert checked.valid and not checked.loaded and checked.sequence_id == "set1-only"
    assert states[-1].state == SequenceState.IDLE
    response = call(ros_node, ValidateSequence, "/sequencer/validate",
                    ValidateSequence.Request(sequence_yaml=one_set.read_text(), load=True))
    assert response.valid and response.loaded and response.errors == [] and response.sequence_id == "set1-only"
    assert response.step_count == 4
    ros_node.spin_until(lambda: states[-1].state == SequenceState.READY, 10, "READY")
    assert states[-1].sequence_id == "set1-only" and states[-1].step_count == 4
    # Empty contents check the loaded sequence.
    loaded = call(ros_node, ValidateSequence, "/sequencer/validate", ValidateSequence.Request())
    assert loaded.valid and loaded.sequence_id == "set1-only" and loaded.checksum == response.checksum

    # A goal with nothing else running waits start_timeout_s, then is refused naming what is missing.
    client = ActionClient(ros_node.node, RunDeployment, topics.RUN_DEPLOYMENT.name)
    ros_node.spin_until(client.server_is_ready, 10, "the action server")
    goal = ros_node.wait_future(client.send_goal_async(RunDeployment.Goal()), 10, "goal response")
    result = ros_node.wait_future(goal.get_result_async(), 10, "result").result
    assert not result.success and result.final_state == SequenceState.READY
    for missing in ("set1_arm0 (never reported)", "no coil mechanism state", "no monitor report"):
        assert missing in result.reason, result.reason
    # A goal naming another sequence than the loaded one is refused at once.
    other = ros_node.wait_future(client.send_goal_async(RunDeployment.Goal(sequence_checksum=load_validated(
        good).checksum)), 10, "goal response")
    result = ros_node.wait_future(other.get_result_async(), 10, "result").result
    assert not result.success and result.reason.startswith(f"the goal names sequence {load_validated(good).checksum}")

    # Back to the bad file: refused again, and the loaded sequence stays.
    response = call(ros_node, ValidateSequence, "/sequencer/validate",
                    ValidateSequence.Request(sequence_yaml=bad.read_text(), load=True))
    assert not response.valid and not response.loaded and any("checksum" in e for e in response.errors)
    assert states[-1].sequence_id == "set1-only"


def test_a_sequencer_whose_journal_another_holds_refuses_to_configure_with_the_reason(tmp_path, spawn, ros_node):
    sequence = load_validated(fast_sequence(tmp_path / "sequence.yaml"))
    journal_dir = tmp_path / "journal"
    journal_dir.mkdir()
    path = journal_dir / f"{sequence.id}-{sequence.checksum.removeprefix('sha256:')[:12]}.jsonl"
    params = {"sequence_file": str(tmp_path / "sequence.yaml"), "journal_dir": str(journal_dir)}
    holder = Journal.open(path, sequence, 0.0)  # stands for a sequencer already running on this journal
    before = path.read_bytes()
    second = _node(spawn, "sequencer", "sequencer", params, tmp_path)
    assert not transition(ros_node, "sequencer", "configure")
    assert state(ros_node, "sequencer") == "unconfigured"
    second.wait_for_output(rf"configure failed: journal {re.escape(str(path))} is in use by another sequencer "
                           rf"\(pid {os.getpid()};", 10)
    assert path.read_bytes() == before
    holder.close()  # the other sequencer has gone: configured again, this one takes the journal over
    bring_up(ros_node, "sequencer")
    second.wait_for_output(rf"loaded from .*; journal {re.escape(str(path))}", 60)


@pytest.mark.parametrize("executable, params, reason", [
    ("predictor", {"sequence_file": "BAD"}, "sequence"),
    ("structure_simulator", {"sequence_file": "BAD"}, "sequence"),
    ("monitor", {"sequence_file": "BAD"}, "sequence"),
    ("hairpin_actuator", {"arm_window_s": -1.0}, "parameter arm_window_s = -1.0 must be"),
    ("coil_mechanism", {"rate_hz": 0.0}, "parameter rate_hz = 0.0 must be"),
    ("sequencer", {"reaction_actuator_lost": "panic"}, "reaction_actuator_lost = 'panic' must be hold or abort"),
    ("recorder", {"niceness": 99}, "parameter niceness = 99 must be an integer in 0..19"),
])
def test_a_node_given_a_bad_parameter_refuses_to_configure_with_the_reason_and_publishes_nothing(
        tmp_path, spawn, ros_node, executable, params, reason):
    bad = tmp_path / "sequence.yaml"
    bad.write_text("sequence:\n  id: broken\n  steps: []\nchecksum: sha256:0\n")
    params = {key: str(bad) if value == "BAD" else value for key, value in params.items()}
    node = _node(spawn, executable, executable, {"journal_dir": str(tmp_path / "journal"), **params}
                 if executable == "sequencer" else params, tmp_path)
    assert not transition(ros_node, executable, "configure")
    assert state(ros_node, executable) == "unconfigured" and node.poll() is None
    node.wait_for_output(r"configure failed: ", 10)
    output = node.output()
    assert reason in output and "Traceback" not in output, output
    own = {"/rosout", "/parameter_events", f"/{executable}/transition_event"}  # every lifecycle node's

    def published() -> set:
        return {name for name, _ in ros_node.node.get_topic_names_and_types()
                if executable in {i.node_name for i in ros_node.node.get_publishers_info_by_topic(name)}} - own

    ros_node.spin_until(lambda: not published(), 10, f"{executable} publishing nothing of its own")
