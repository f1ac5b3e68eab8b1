"""deploy_ros.model.topics topic table QoS -> rclpy QoSProfile (deploy_ros.nodes.qos)."""

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from deploy_ros.model import topics
from deploy_ros.nodes.qos import qos_profile, topic_qos


@pytest.mark.parametrize("topic", topics.TOPICS, ids=lambda t: t.name)
def test_every_topic_profile_matches_the_topic_table(topic):
    profile = topic_qos(topic)
    assert profile.history == HistoryPolicy.KEEP_LAST
    assert profile.depth == topic.qos.depth
    assert profile.reliability == {"reliable": ReliabilityPolicy.RELIABLE,
                                   "best_effort": ReliabilityPolicy.BEST_EFFORT}[topic.qos.reliability]
    assert profile.durability == {"volatile": DurabilityPolicy.VOLATILE,
                                  "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}[topic.qos.durability]


def test_services_default_matches_rclpy():
    from rclpy.qos import qos_profile_services_default as default

    profile = qos_profile(topics.SERVICES_DEFAULT_QOS)
    assert (profile.reliability, profile.durability, profile.depth) == (
        default.reliability, default.durability, default.depth)


@pytest.mark.parametrize("fields, parameter", [
    (("reliabel", "volatile", 10), "reliability"),
    (("reliable", "durable", 10), "durability"),
    (("reliable", "volatile", 0), "depth"),
    (("reliable", "volatile", True), "depth"),
])
def test_bad_qos_spec_names_the_field(fields, parameter):
    with pytest.raises(ValueError, match=f"^{parameter}: "):
        topics.QosSpec(*fields)
