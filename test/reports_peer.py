"""Watches a deployment's reports from another host (rclpy and deploy_ros_msgs only): prints one
JSON line per monitor verdict on /deploy/divergence and per refused input on
/deploy/input_rejections, with `t`, the CLOCK_MONOTONIC reading when it arrived (one clock for
every namespace of the machine, so a test compares it with its own), until --seconds have passed.

    {"t": ..., "topic": "/deploy/divergence", "level": 3, "summary": "STALE: ..."}
    {"t": ..., "topic": "/deploy/input_rejections", "node": "/monitor", "interface": "...", "reason": "..."}
"""
import argparse
import json
import time

import rclpy
from deploy_ros_msgs.msg import DivergenceReport, InputRejection
from rclpy.qos import QoSProfile, ReliabilityPolicy


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, required=True)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("reports_peer")

    def show(**fields) -> None:
        print(json.dumps({"t": time.monotonic(), **fields}), flush=True)

    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(DivergenceReport, "/deploy/divergence",
                             lambda m: show(topic="/deploy/divergence", level=m.level, summary=m.summary), reliable)
    node.create_subscription(InputRejection, "/deploy/input_rejections",
                             lambda m: show(topic="/deploy/input_rejections", node=m.node, interface=m.interface,
                                            reason=m.reason), reliable)
    print("READY", flush=True)
    deadline = time.monotonic() + args.seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
