"""Floods of refusable input over DDS: what a process on the domain that holds no key can do to a
deployment without firing, reordering or aborting anything (docs/reliability.md, "Floods").

Each forgery costs its receivers the most a message refused for its signature can: well formed,
stamped now, with a fresh counter (or, on a command topic, a command id above every genuine one,
from FORGED_COMMAND_ID) and a real sender's name (set1_arm0 on the actuator topics, a hosted
actuator on the release commands), a 64-byte tag where the signature goes, which is none. So
every one passes the checks that cost nothing and is refused only by its signature's
verification, or unchecked once its sender's check budget is spent. A Flood sends them at a set
rate, round robin over its topics.

    python -m deploy_ros.soak.flood [--topics T ...] [--rate 2400] [--seconds 5] [--from-extension 0.9]
"""
from __future__ import annotations

import argparse
import secrets
import struct
import sys
import time

import rclpy
from deploy_ros_msgs.msg import SquareConfiguration
from geometry_msgs.msg import Point
from rclpy.serialization import serialize_message

from deploy_ros.model import topics
from deploy_ros.model.timebase import sec_nanosec
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.soak.audit import FORGED_COMMAND_ID
from deploy_ros.soak.bad_inputs import message_type

INPUT_TOPICS = (topics.RELEASE_COMMAND, topics.ACTUATOR_ACK, topics.ACTUATOR_STATUS, topics.COIL_COMMAND,
                topics.COIL_STATE, topics.EXPECTED_CONFIGURATION, topics.MEASURED_CONFIGURATION, topics.DIVERGENCE,
                topics.SEQUENCE_STATE)
"""Every topic a deploy_ros node acts on."""
ACTUATOR = "set1_arm0"
"""The sender the forgeries on the actuator topics name, and the actuator the forged commands address."""
_MARKER = 0x5A5A_1234_5678_A5A5
"""A counter or command id the template is serialized with, to find where it lies."""


class Forgery:
    """Forged messages of one topic: a template serialized once, its stamp (and a command's expiry)
    and its counter or command id written anew for each."""

    def __init__(self, topic: topics.Topic):
        message = message_type(topic)()
        if hasattr(message, "actuator_id"):
            message.actuator_id = ACTUATOR
        if hasattr(message, "squares"):  # a configuration of the 3-square prototype: its real size
            message.squares = [SquareConfiguration(arm=arm, square=square, key_points=[Point()] * 8)
                               for arm in range(4) for square in range(1, 4)]
        if hasattr(message, "auth_counter"):
            message.auth_counter, message.auth_tag = _MARKER, list(secrets.token_bytes(64))
        else:  # a command: its id, and a 64-byte tag that is not the sequencer's signature
            message.command_id, message.auth_tag = _MARKER, list(secrets.token_bytes(64))
            message.action = 1  # ARM
        self._template = bytearray(serialize_message(message))
        self._id_at = self._template.find(struct.pack("<Q", _MARKER))
        self._command = not hasattr(message, "auth_counter")
        self._ids = FORGED_COMMAND_ID

    def next(self, now_s: float) -> bytes:
        """The next forgery, stamped `now_s` (a command valid for 1 s from it)."""
        raw = self._template
        struct.pack_into("<iI", raw, 4, *sec_nanosec(now_s))
        if self._command:
            struct.pack_into("<iI", raw, 12, *sec_nanosec(now_s + 1.0))
            self._ids += 1
            struct.pack_into("<Q", raw, self._id_at, self._ids)
        else:
            struct.pack_into("<Q", raw, self._id_at, time.time_ns())
        return bytes(raw)


class Flood:
    """Publishes forgeries on `flooded` topics at `rate_hz` in all (round robin) for `duration_s`
    from a node of its own (`flooder`), once the coil mechanism reports `from_extension` (0: at
    once): a process of its own, `python -m deploy_ros.soak.flood`, as an attacker would be."""

    def __init__(self, context, flooded=INPUT_TOPICS, rate_hz: float = 2400.0, duration_s: float = 5.0,
                 from_extension: float = 0.0):
        self.rate_hz, self.duration_s, self.from_extension = rate_hz, duration_s, from_extension
        self.sent = 0
        self.started_at = self.ended_at = None  # monotonic
        self._node = rclpy.create_node("flooder", context=context)
        self._executor = rclpy.executors.SingleThreadedExecutor(context=context)
        self._executor.add_node(self._node)
        self._extension = 0.0
        coil = message_type(topics.COIL_STATE)
        self._node.create_subscription(coil, topics.COIL_STATE.name, self._on_coil, topic_qos(topics.COIL_STATE))
        self._targets = [(self._node.create_publisher(message_type(t), t.name, topic_qos(t)), Forgery(t))
                         for t in flooded]

    def _on_coil(self, message) -> None:
        self._extension = max(self._extension, message.extension)

    def run(self) -> None:
        """Wait for the coil's extension, then flood for duration_s."""
        while self._extension < self.from_extension and rclpy.ok(context=self._node.context):
            self._executor.spin_once(timeout_sec=0.05)
        self.started_at = time.monotonic()
        end = self.started_at + self.duration_s
        count = len(self._targets)
        while (now := time.monotonic()) < end:
            if self.sent < (now - self.started_at) * self.rate_hz + 1:
                publisher, forgery = self._targets[self.sent % count]
                publisher.publish(forgery.next(time.time()))
                self.sent += 1
            else:
                time.sleep(min(0.002, self.started_at + self.sent / self.rate_hz - now))
        self.ended_at = time.monotonic()

    @property
    def achieved_hz(self) -> float:
        """Forgeries per second actually sent."""
        return self.sent / max(self.ended_at - self.started_at, 1e-9) if self.ended_at else 0.0

    def close(self) -> None:
        self._executor.shutdown()
        self._node.destroy_node()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Flood topics of a running deployment with refusable forgeries.")
    parser.add_argument("--topics", nargs="+", default=[t.name for t in INPUT_TOPICS],
                        help="topics to flood, round robin (default: every input topic)")
    parser.add_argument("--rate", type=float, default=2400.0, help="forgeries per second in all (default 2400)")
    parser.add_argument("--seconds", type=float, default=5.0, help="how long (default 5 s)")
    parser.add_argument("--from-extension", type=float, default=0.0,
                        help="begin once the coil reports this extension (default 0: at once)")
    args = parser.parse_args(argv)
    by_name = {t.name: t for t in INPUT_TOPICS}
    unknown = sorted(set(args.topics) - set(by_name))
    if unknown:
        parser.error(f"--topics: not input topics: {unknown} (they are {sorted(by_name)})")
    context = rclpy.Context()
    rclpy.init(context=context)
    flood = Flood(context, tuple(by_name[name] for name in args.topics), args.rate, args.seconds, args.from_extension)
    print(f"flood of {', '.join(args.topics)} at {args.rate:g}/s for {args.seconds:g} s, from extension "
          f"{args.from_extension:g}", flush=True)
    try:
        flood.run()
        print(f"flood ended: {flood.sent} sent in {flood.ended_at - flood.started_at:.2f} s "
              f"({flood.achieved_hz:.0f}/s)", flush=True)
    finally:
        flood.close()
        context.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
