"""A signed topic's subscription under a flood, on bytes as DDS hands them (no DDS here): the checks
that cost nothing come first, and each sender has a verification budget of its own, so that a
forger naming one actuator neither uses up another's share nor is verified past its own."""
import time

import pytest
from deploy_ros_msgs.msg import ActuatorStatus
from rclpy.serialization import serialize_message

from deploy_ros.model import messages, topics
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.signing import SignedSubscription, actuator_principal, label, sign_serialized
from deploy_ros.security.keys import Keystore, create_keystore
from deploy_ros.security.messages import Signer

FLOOD = 5000


class _Node:
    def create_subscription(self, msg_type, topic, callback, qos, raw):
        self.deliver = callback


class _Rejections:
    def __init__(self):
        self.reasons = []

    def reject(self, topic, reason):
        self.reasons.append(reason)


@pytest.fixture
def keystore(tmp_path):
    return Keystore.load(create_keystore(tmp_path / "keys", ["set1_arm0", "set2_arm0"]))


def _status(actuator: str, stamp_s: float) -> bytes:
    return serialize_message(sequencing_msgs.actuator_status_msg(messages.ActuatorStatus(
        stamp_s, actuator, actuator.split("_")[0], messages.ActuatorState.SAFE, 0)))


def _subscription(keystore):
    """A subscription whose check budgets see one instant: the whole flood arrives at once."""
    node, rejections, delivered = _Node(), _Rejections(), []
    SignedSubscription(node, ActuatorStatus, topics.ACTUATOR_STATUS, delivered.append, keystore, actuator_principal,
                       time.time, rejections, steady=lambda: 100.0)
    return node.deliver, rejections, delivered




def test_a_forger_naming_one_actuator_leaves_every_other_actuators_messages_verified(keystore):
    deliver, rejections, delivered = _subscription(keystore)
    genuine = Signer(keystore.private_key("set2_arm0"), label(ActuatorStatus))
    forger = Signer(keystore.private_key("set2_arm0"), label(ActuatorStatus))  # signs, but as set1_arm0: wrong key
    for k in range(FLOOD):
        deliver(sign_serialized(_status("set1_arm0", time.time()), forger))
        if k % 500 == 0:
            deliver(sign_serialized(_status("set2_arm0", time.time()), genuine))
    assert [m.actuator_id for m in delivered] == ["set2_arm0"] * (FLOOD // 500)
    verified = sum("authentication failed" in reason for reason in rejections.reasons)
    unchecked = sum("over set1_arm0's check budget" in reason for reason in rejections.reasons)
    assert (verified, unchecked) == (200, FLOOD - 200)  # the burst of set1_arm0's budget verified, no more


def test_replays_and_stale_copies_are_refused_before_any_verification_and_use_up_no_budget(keystore):
    deliver, rejections, delivered = _subscription(keystore)
    signer = Signer(keystore.private_key("set1_arm0"), label(ActuatorStatus))
    first = sign_serialized(_status("set1_arm0", time.time()), signer)
    deliver(first)
    stale = sign_serialized(_status("set1_arm0", time.time() - 60.0), signer)
    for _ in range(FLOOD):
        deliver(first)
        deliver(stale)
    assert len(delivered) == 1
    assert {reason.split(":")[0] for reason in rejections.reasons} == {"replayed or out of order", "stale"}
    deliver(sign_serialized(_status("set1_arm0", time.time()), signer))  # the budget is untouched
    assert len(delivered) == 2
