"""Peer process of test_executor.py: a node spun as every deploy_ros node is (runner.run_node: the
events executor driven by spin_once), counting what it receives.

Subscribes /executor_test/a and /executor_test/b (StructureConfiguration, serialized; reliable,
keep_last DEPTH so that DDS itself drops nothing); the sender numbers each topic's messages from 0
in header.stamp.sec. A timer on the steady clock ticks at 20 Hz; every fifth tick the peer
publishes on /executor_test/counts an InputRejection per topic: interface = the topic, rejected_count
= messages taken, reason = "in order" while every message came once and in order (else what broke),
and one with interface "ticks". Spins until SIGTERM / SIGINT.
"""
import struct
import sys

from deploy_ros_msgs.msg import InputRejection, StructureConfiguration
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from deploy_ros.nodes.node_main import run_node

DEPTH = 10000
TOPICS = ("/executor_test/a", "/executor_test/b")
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE)


class CountingNode(Node):
    def __init__(self):
        super().__init__("executor_peer")
        self.taken = {topic: 0 for topic in TOPICS}
        self.order = {topic: "in order" for topic in TOPICS}
        self.ticks = 0
        for topic in TOPICS:
            self.create_subscription(StructureConfiguration, topic, lambda raw, topic=topic: self._on(topic, raw),
                                     QOS, raw=True)
        self.counts = self.create_publisher(InputRejection, "/executor_test/counts", 10)
        self.create_timer(0.05, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on(self, topic: str, raw: bytes) -> None:
        (number,) = struct.unpack_from("<i", raw, 4)
        if number != self.taken[topic] and self.order[topic] == "in order":
            self.order[topic] = f"message {number} came as the {self.taken[topic]}th"
        self.taken[topic] += 1

    def _tick(self) -> None:
        self.ticks += 1
        if self.ticks % 5:
            return
        for topic in TOPICS:
            self.counts.publish(InputRejection(node="executor_peer", interface=topic, reason=self.order[topic],
                                               rejected_count=self.taken[topic]))
        self.counts.publish(InputRejection(node="executor_peer", interface="ticks", rejected_count=self.ticks))


if __name__ == "__main__":
    print("peer starting", flush=True)
    run_node(CountingNode, sys.argv)
