"""The nodes' executor (deploy_ros.nodes.node_main: rclpy's events executor, driven by spin_once) runs
every callback: a burst of messages on two topics, counted by a peer process against what was sent,
arrives whole, once each and in order, and the peer's timer keeps ticking under it."""
import sys
import time
from pathlib import Path

from deploy_ros_msgs.msg import InputRejection, StructureConfiguration
from rclpy.serialization import serialize_message

from executor_peer import QOS, TOPICS

PEER = Path(__file__).parents[1] / "executor_peer.py"
SENT = 4000
"""Messages per topic: a burst the peer takes far slower than it comes (every one is still taken)."""


def test_a_burst_on_two_topics_is_taken_whole_once_and_in_order(spawn, ros_node):
    peer = spawn([sys.executable, str(PEER)], name="executor peer")
    node = ros_node.node
    counts = {}
    node.create_subscription(InputRejection, "/executor_test/counts",
                             lambda m: counts.__setitem__(m.interface, (m.rejected_count, m.reason)), 10)
    publishers = [node.create_publisher(StructureConfiguration, topic, QOS) for topic in TOPICS]
    ros_node.spin_until(lambda: all(p.get_subscription_count() for p in publishers) and "ticks" in counts, 30,
                        "the peer to subscribe and report")
    template = StructureConfiguration(squares=[])
    template.header.frame_id = "x" * 2800  # about the size of a configuration
    for number in range(SENT):
        template.header.stamp.sec = number
        raw = serialize_message(template)
        for publisher in publishers:
            publisher.publish(raw)
    sent_at, ticks_before = time.monotonic(), counts["ticks"][0]
    ros_node.spin_until(lambda: all(counts.get(topic, (0,))[0] >= SENT for topic in TOPICS), 60,
                        f"the peer to count {SENT} messages per topic (so far {counts})")
    ros_node.spin_until(lambda: counts["ticks"][0] > ticks_before, 10, "a tick after the burst")
    assert {topic: counts[topic] for topic in TOPICS} == {topic: (SENT, "in order") for topic in TOPICS}
    assert peer.poll() is None, peer.output()
    print(f"\n{2 * SENT} messages taken once each, in order, {time.monotonic() - sent_at:.1f} s after the burst")
