"""Every interface of deploy_ros_msgs over real DDS between two processes.

A peer process (interfaces_peer.py: rclpy + deploy_ros_msgs only) echoes every message type,
serves every service type and the action; this test process sends distinctive values in every
field (ros_values.fill) and checks that every field comes back exactly. The list of types comes
from the .msg/.srv/.action files in msg_defs/, so a new interface file is covered automatically.
"""

import importlib
import pathlib
import sys

import pytest

from interfaces_peer import FEEDBACK_COUNT, smoke_qos
from ros_values import fill, seed_of, to_plain

HERE = pathlib.Path(__file__).resolve().parents[1]  # test/, where the peer lives
MSG_DEFS = HERE.parent / "msg_defs"
PACKAGE = "deploy_ros_msgs"
SEEDS = (1, 2)  # seed 1 fills every bounded sequence to its bound
DISCOVERY_S = 30.0
EXCHANGE_S = 30.0


def _names(folder: str, suffix: str) -> list:
    return sorted(path.stem for path in (MSG_DEFS / folder).glob(f"*.{suffix}"))


MSGS = _names("msg", "msg")
SRVS = _names("srv", "srv")
ACTIONS = _names("action", "action")


def _module(kind: str):
    return importlib.import_module(f"{PACKAGE}.{kind}")


def _leaves(plain, path=""):
    if isinstance(plain, dict):
        for key, value in plain.items():
            yield from _leaves(value, f"{path}.{key}")
    elif isinstance(plain, list):
        yield path + "[]", len(plain)  # an empty sequence is a default value
        for i, value in enumerate(plain):
            yield from _leaves(value, f"{path}[{i}]")
    else:
        yield path, plain


def _every_type():
    for name in MSGS:
        yield name, getattr(_module("msg"), name)
    for name in SRVS:
        srv = getattr(_module("srv"), name)
        yield f"{name}.Request", srv.Request
        yield f"{name}.Response", srv.Response
    for name in ACTIONS:
        action = getattr(_module("action"), name)
        for part in ("Goal", "Result", "Feedback"):
            yield f"{name}.{part}", getattr(action, part)


def test_interface_files_exist():
    assert MSGS and SRVS and ACTIONS, f"no interface files under {MSG_DEFS}"


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_values_are_not_defaults(seed):
    """The round trip proves something only if no field keeps its default value."""
    for name, cls in _every_type():
        for path, value in _leaves(to_plain(fill(cls, seed))):
            assert value not in (0, 0.0, "", False, b"\x00"), f"{name}{path} = {value!r}"


@pytest.fixture
def peer(spawn):
    child = spawn([sys.executable, str(HERE / "interfaces_peer.py"), "--package", PACKAGE,
                   "--msgs", *MSGS, "--srvs", *SRVS, "--action", *ACTIONS],
                  name="interfaces_peer")
    child.wait_for_output(r"^READY$", timeout=DISCOVERY_S)
    yield child
    assert child.poll() is None, f"the peer died:\n{child.output()}"


def test_every_message_round_trips(peer, ros_node):
    node = ros_node.node
    publishers, received = {}, {name: [] for name in MSGS}
    subscriptions = []
    for name in MSGS:
        cls = getattr(_module("msg"), name)
        publishers[name] = node.create_publisher(cls, f"/smoke/in/{name}", smoke_qos())
        subscriptions.append(node.create_subscription(
            cls, f"/smoke/out/{name}", received[name].append, smoke_qos()))
    ros_node.spin_until(
        lambda: all(p.get_subscription_count() for p in publishers.values())
        and all(s.get_publisher_count() for s in subscriptions),
        DISCOVERY_S, "the peer's echo subscriptions and publishers")

    sent = {name: [fill(getattr(_module("msg"), name), seed) for seed in SEEDS] for name in MSGS}
    for name in MSGS:
        for message in sent[name]:
            publishers[name].publish(message)
    ros_node.spin_until(lambda: all(len(received[name]) >= len(SEEDS) for name in MSGS),
                        EXCHANGE_S, "every message echoed back")

    for name in MSGS:
        assert [to_plain(m) for m in received[name]] == [to_plain(m) for m in sent[name]], name
        assert received[name] == sent[name], name


@pytest.mark.parametrize("name", SRVS)
def test_every_service_round_trips(peer, ros_node, name):
    srv_type = getattr(_module("srv"), name)
    client = ros_node.node.create_client(srv_type, f"/smoke/srv/{name}")
    ros_node.spin_until(client.service_is_ready, DISCOVERY_S, f"service {name}")
    for seed in SEEDS:
        request = fill(srv_type.Request, seed)
        response = ros_node.wait_future(client.call_async(request), EXCHANGE_S,
                                        f"the {name} response")
        # The peer answers with values seeded by the bytes of the request it received, so this
        # checks the request and the response.
        assert to_plain(response) == to_plain(fill(srv_type.Response, seed_of(request)))


@pytest.mark.parametrize("name", ACTIONS)
def test_action_runs_with_feedback(peer, ros_node, name):
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient

    action_type = getattr(_module("action"), name)
    client = ActionClient(ros_node.node, action_type, f"/smoke/action/{name}",
                          feedback_sub_qos_profile=smoke_qos())
    try:
        ros_node.spin_until(client.server_is_ready, DISCOVERY_S, f"action server {name}")
        goal = fill(action_type.Goal, 1)
        feedback = []
        goal_handle = ros_node.wait_future(
            client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback)),
            EXCHANGE_S, "the goal response")
        assert goal_handle.accepted
        # rclpy drops feedback that arrives after the result, so wait for it first.
        ros_node.spin_until(lambda: len(feedback) >= FEEDBACK_COUNT, EXCHANGE_S,
                            "every feedback message")
        result = ros_node.wait_future(goal_handle.get_result_async(), EXCHANGE_S, "the result")
        assert result.status == GoalStatus.STATUS_SUCCEEDED

        seed = seed_of(goal)
        assert to_plain(result.result) == to_plain(fill(action_type.Result, seed))
        assert [to_plain(f) for f in feedback] == [
            to_plain(fill(action_type.Feedback, seed + i)) for i in range(FEEDBACK_COUNT)]
    finally:
        client.destroy()
