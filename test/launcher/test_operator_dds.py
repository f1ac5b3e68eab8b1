"""Operator authority over real DDS: a sequencer with a keystore takes a goal, resume,
confirm_step and a load only with the operator's signature; a separate process without the key
is refused each (the deployment unaffected), while its hold and abort work and are reported as
unauthenticated. Sequences are judged by the planner: at start and in validate."""
import json
import sys
import time
from pathlib import Path

import yaml

from lifecycle_harness import bring_up
from system_harness import ALL_ACTUATORS, STRUCTURE, fast_sequence, launch, observe, system_config, until
from deploy_ros.launcher.requests import OperatorRequests
from deploy_ros.model import topics
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.security.keys import OPERATOR, Keystore, create_keystore
from deploy_ros.sequencing import compute_checksum, load_validated

PEER = Path(__file__).resolve().parents[1] / "operator_peer.py"
PLANNER_REASON = "release order 2,3|1 is inadmissible for the structure: centre cord goes slack"


def _reordered(path: Path, source: Path) -> Path:
    """`source` releasing set 2 before set 1 (a valid file: checksum and all)."""
    mapping = yaml.safe_load(source.read_text())["sequence"]
    mapping["id"] += "-reordered"
    mapping["steps"][1], mapping["steps"][2] = mapping["steps"][2], mapping["steps"][1]
    path.write_text(yaml.safe_dump({"sequence": mapping, "checksum": compute_checksum(mapping)}, sort_keys=False))
    return path


def _peer(spawn, *requests) -> dict:
    """Run operator_peer.py (a process without the operator key); its answers by request."""
    child = spawn([sys.executable, str(PEER), *requests], name="operator_peer")
    assert child.wait(120) == 0, child.output()
    lines = [json.loads(line[len("RESULT "):]) for line in child.output().splitlines() if line.startswith("RESULT ")]
    assert [line["request"] for line in lines] == list(requests), child.output()
    return {line["request"]: line for line in lines}


def _sequencer(spawn, ros_node, tmp_path, params: dict):
    path = tmp_path / "sequencer.yaml"
    path.write_text(yaml.safe_dump({"sequencer": {"ros__parameters": params}}))
    child = spawn([sys.executable, "-m", "deploy_ros.nodes.sequencer", "--ros-args", "--params-file", str(STRUCTURE),
                   "--params-file", str(path)], name="sequencer")
    bring_up(ros_node, "sequencer")
    return child


def _operator(ros_node, keys: Path) -> OperatorRequests:
    return OperatorRequests(ros_node.node, Keystore.load(keys).private_key(OPERATOR))


def _answer(ros_node, service_type, name: str, request):
    client = ros_node.node.create_client(service_type, name)
    ros_node.spin_until(client.service_is_ready, 20, f"service {name}")
    return ros_node.wait_future(client.call_async(request), 20, f"answer of {name}")


def test_without_the_operator_key_nothing_goes_ahead_but_anyone_may_abort(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import SequenceState
    from deploy_ros_msgs.srv import ValidateSequence

    keys = create_keystore(tmp_path / "keys", ALL_ACTUATORS)
    good = fast_sequence(tmp_path / "good.yaml")
    other = fast_sequence(tmp_path / "other.yaml", uncoil_rate=1.5)
    reordered = _reordered(tmp_path / "reordered.yaml", good)
    seen = observe(ros_node)
    _sequencer(spawn, ros_node, tmp_path, {"sequence_file": str(good), "journal_dir": str(tmp_path / "journal"),
                                 "key_dir": str(keys)})
    ros_node.spin_until(lambda: seen.state() is not None and seen.state().state == SequenceState.READY, 60,
                        "the sequencer READY")
    loaded = load_validated(good)

    answers = _peer(spawn, "goal", f"load:{other}", f"forged-load:{other}", f"check:{reordered}", f"check:{other}",
                    "confirm:0", "resume", "forged-resume", "hold")
    assert not answers["goal"]["accepted"]
    assert answers["goal"]["message"].startswith("cannot start a deployment: unauthenticated"), answers["goal"]
    assert not answers[f"load:{other}"]["accepted"] and not answers[f"load:{other}"]["loaded"]
    assert answers[f"load:{other}"]["message"].startswith("cannot load a sequence: unauthenticated")
    assert "authentication failed" in answers[f"forged-load:{other}"]["message"]
    assert not answers[f"forged-load:{other}"]["loaded"]
    assert not answers[f"check:{reordered}"]["accepted"] and PLANNER_REASON in answers[f"check:{reordered}"]["message"]
    assert answers[f"check:{other}"]["accepted"] and not answers[f"check:{other}"]["loaded"]  # anyone may check
    assert answers["confirm:0"]["message"].startswith("cannot confirm: unauthenticated")
    assert answers["resume"]["message"].startswith("cannot resume: unauthenticated")
    assert answers["forged-resume"]["message"].startswith("cannot resume: authentication failed")
    assert not any(a["accepted"] for r, a in answers.items() if not r.startswith("check:"))
    assert answers["hold"]["message"] == "cannot hold in state READY"  # refused for the state, not the caller
    end = time.monotonic() + 0.5
    ros_node.spin_until(lambda: time.monotonic() > end, 5, "messages in flight")
    state = seen.state()
    assert state.state == SequenceState.READY and state.sequence_checksum == loaded.checksum
    assert not seen.commands and not seen.coil_commands
    refused = [r for _, r in seen.rejections if r.node == "/sequencer"]
    for interface, count in ((topics.RUN_DEPLOYMENT.name, 1), (topics.VALIDATE.name, 3),
                             (topics.CONFIRM_STEP.name, 1), (topics.RESUME.name, 2)):
        assert sum(r.interface == interface for r in refused) == count, (interface, refused)

    # The operator's signed load is taken, once; a copy of it is refused as a replay.
    operator = _operator(ros_node, keys)
    load = operator.validate(other.read_text(), load=True)
    response = _answer(ros_node, ValidateSequence, topics.VALIDATE.name, load)
    assert response.valid and response.loaded and response.checksum == load_validated(other).checksum, response
    ros_node.spin_until(lambda: seen.state().sequence_checksum == response.checksum, 10, "the new sequence loaded")
    again = _answer(ros_node, ValidateSequence, topics.VALIDATE.name, load)
    assert not again.loaded and again.errors[0].startswith("cannot load a sequence: replayed or out of order")
    signed_reordered = _answer(ros_node, ValidateSequence, topics.VALIDATE.name,
                               operator.validate(reordered.read_text(), load=True))
    assert not signed_reordered.loaded and PLANNER_REASON in "; ".join(signed_reordered.errors)
    assert seen.state().sequence_checksum == response.checksum

    # Abort is anyone's: it works, and its event says the caller was not authenticated.
    abort = _peer(spawn, "abort")["abort"]
    assert abort["accepted"] and abort["state"] == SequenceState.ABORTED, abort
    ros_node.spin_until(lambda: "ABORTED" in seen.codes(), 10, "the ABORTED event")
    event = next(e for _, e in seen.events if e.code == "ABORTED")
    assert "operator: peer abort (requested by a caller not authenticated (unauthenticated:" in event.detail, event


def test_a_sequence_file_the_planner_refuses_is_not_loaded_at_start(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import SequenceState

    reordered = _reordered(tmp_path / "reordered.yaml", fast_sequence(tmp_path / "good.yaml"))
    states = []
    ros_node.node.create_subscription(SequenceState, topics.SEQUENCE_STATE.name, states.append,
                                      topic_qos(topics.SEQUENCE_STATE))
    _sequencer(spawn, ros_node, tmp_path, {"sequence_file": str(reordered), "journal_dir": str(tmp_path / "journal")})
    ros_node.spin_until(lambda: states, 60, "the latched sequence state")
    assert states[-1].state == SequenceState.IDLE and PLANNER_REASON in states[-1].reason, states[-1]


def test_a_deployment_goes_on_only_on_the_operators_word_while_anyone_may_hold_it(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.action import RunDeployment
    from deploy_ros_msgs.msg import SequenceState
    from deploy_ros_msgs.srv import ConfirmStep, OperatorCommand
    from rclpy.action import ActionClient

    keys = tmp_path / "run" / "keys"  # the run's keystore: deploy-ros launch gives it to every node
    seen = observe(ros_node)
    config = system_config(tmp_path, {"sequencer": {"start_timeout_s": 30.0}})
    sequence = load_validated(tmp_path / "sequence.yaml")
    reordered = _reordered(tmp_path / "reordered.yaml", tmp_path / "sequence.yaml")
    launcher = launch(spawn, config, tmp_path / "run", "--nodes-only")
    until(ros_node, launcher, lambda: seen.state() is not None and seen.state().state == SequenceState.READY, 60,
          "the sequencer READY")
    before = _peer(spawn, "goal", f"load:{reordered}", "forged-goal")
    assert not any(answer["accepted"] for answer in before.values()), before
    assert seen.state().sequence_checksum == sequence.checksum and not seen.commands and not seen.coil_commands

    operator = _operator(ros_node, keys)
    client = ActionClient(ros_node.node, RunDeployment, topics.RUN_DEPLOYMENT.name)
    ros_node.spin_until(client.server_is_ready, 20, "the action server")
    handle = ros_node.wait_future(client.send_goal_async(operator.goal(True, sequence.checksum)), 20, "goal answer")
    assert handle.accepted
    result = handle.get_result_async()

    def awaiting():
        state = seen.state()
        return state.state == SequenceState.AWAITING_CONFIRM and state.step_index == 0

    until(ros_node, launcher, awaiting, 60, "step 0 to await confirmation")
    during = _peer(spawn, "confirm:0", "forged-confirm:0", "hold", "resume", "forged-resume", "goal")
    assert during["hold"]["accepted"] and during["hold"]["state"] == SequenceState.HOLD, during["hold"]
    assert not any(during[r]["accepted"] for r in ("confirm:0", "forged-confirm:0", "resume", "forged-resume", "goal"))
    assert during["resume"]["message"].startswith("cannot resume: unauthenticated")
    until(ros_node, launcher, lambda: seen.state().state == SequenceState.HOLD and "HOLD" in seen.codes(), 10,
          "the HOLD state and event")
    assert not seen.commands and not seen.coil_commands  # nothing moved
    hold = next(e for _, e in seen.events if e.code == "HOLD")
    assert "(requested by a caller not authenticated (unauthenticated:" in hold.detail, hold

    resumed = _answer(ros_node, OperatorCommand, topics.RESUME.name, operator.command("resume", "checked"))
    assert resumed.accepted, resumed.message
    until(ros_node, launcher, lambda: seen.state().state != SequenceState.HOLD, 10, "the resume to take effect")
    confirmed = []
    deadline = time.monotonic() + 120.0  # the states keep coming at 2 Hz: bound the whole walk, not each wait
    while not result.done():
        state = seen.state()
        assert time.monotonic() < deadline, f"the deployment did not finish within 120 s; last state {state}"
        assert state.state not in (SequenceState.HOLD, SequenceState.ABORTED), f"the deployment stopped: {state}"
        if state.state == SequenceState.AWAITING_CONFIRM and state.step_index not in confirmed:
            answer = _answer(ros_node, ConfirmStep, topics.CONFIRM_STEP.name, operator.confirm_step(state.step_index))
            assert answer.accepted, answer.message
            confirmed.append(state.step_index)
        until(ros_node, launcher, lambda: result.done() or seen.state() is not state, 60, "the next state")
    final = result.result().result
    assert final.success and final.final_state == SequenceState.COMPLETE, final
    assert confirmed == [0, 1, 2, 3]
    assert seen.fires() == {actuator: 1 for actuator in ALL_ACTUATORS}
    order = seen.fire_order()
    assert max(order.index(f"set1_arm{a}") for a in range(4)) < min(order.index(f"set2_arm{a}") for a in range(4))
    assert list(final.released_sets) == ["set1", "set2"]
