"""rclpy QoS profiles for the topic table of deploy_ros.model.topics, and its publishers."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from deploy_ros.model.topics import QosSpec

_RELIABILITY = {
    "reliable": ReliabilityPolicy.RELIABLE,
    "best_effort": ReliabilityPolicy.BEST_EFFORT,
}
_DURABILITY = {
    "volatile": DurabilityPolicy.VOLATILE,
    "transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
}


def qos_profile(spec: QosSpec) -> QoSProfile:
    """The QoSProfile of a QosSpec (keep_last history of spec.depth)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=_RELIABILITY[spec.reliability],
        durability=_DURABILITY[spec.durability],
    )


def topic_qos(topic) -> QoSProfile:
    """The QoSProfile of a deploy_ros.model.topics.Topic, e.g. topic_qos(topics.COIL_STATE)."""
    return qos_profile(topic.qos)


def create_topic_publisher(node, message_type, topic):
    """A publisher of `topic` with its QoS: a lifecycle publisher (silent unless ACTIVE) on a
    lifecycle node, a plain one on another (a test's or the soak's node)."""
    create = getattr(node, "create_lifecycle_publisher", node.create_publisher)
    return create(message_type, topic.name, topic_qos(topic))
