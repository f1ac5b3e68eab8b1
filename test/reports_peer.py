"""Watches a deployment from one host (rclpy and deploy_ros_msgs only): prints one JSON line per
message taken on the topics below, until --seconds have passed. Every line has `t`, the
CLOCK_MONOTONIC reading when it arrived (one clock for every namespace of the machine, so a test
compares it with its own), and the sequence topics' lines `stamp`, the sender's stamp (the
sequencer's system clock):

    {"t": ..., "topic": "/deploy/divergence", "level": 3, "summary": "STALE: ..."}
    {"t": ..., "topic": "/deploy/input_rejections", "node": "/monitor", "interface": "...", "reason": "..."}
    {"t": ..., "topic": "/deploy/sequence_events", "stamp": ..., "code": "HOLD", "severity": 1,
     "step_index": 1, "step_id": "release_set1", "actuator_id": "", "detail": "..."}
    {"t": ..., "topic": "/deploy/sequence_state", "stamp": ..., "state": 4, "step_index": 1, "reason": "..."}
    {"t": ..., "topic": "/deploy/release_command", "stamp": ..., "action": 2, "actuator_id": "set1_arm0",
     "command_id": 7}

Run on the flight host, it is what the flight host saw, whatever another host's link does.
"""
import argparse
import json
import time

import rclpy
from deploy_ros_msgs.msg import DivergenceReport, InputRejection, ReleaseCommand, SequenceEvent, SequenceState
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


def _stamp(message) -> float:
    stamp = message.header.stamp if hasattr(message, "header") else message.stamp
    return stamp.sec + stamp.nanosec * 1e-9


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, required=True)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("reports_peer")

    def show(**fields) -> None:
        print(json.dumps({"t": time.monotonic(), **fields}), flush=True)

    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(DivergenceReport, "/deploy/divergence",
                             lambda m: show(topic="/deploy/divergence", level=m.level, summary=m.summary), reliable)
    node.create_subscription(InputRejection, "/deploy/input_rejections",
                             lambda m: show(topic="/deploy/input_rejections", node=m.node, interface=m.interface,
                                            reason=m.reason), reliable)
    node.create_subscription(SequenceEvent, "/deploy/sequence_events",
                             lambda m: show(topic="/deploy/sequence_events", stamp=_stamp(m), code=m.code,
                                            severity=m.severity, step_index=m.step_index, step_id=m.step_id,
                                            actuator_id=m.actuator_id, detail=m.detail), latched)
    node.create_subscription(SequenceState, "/deploy/sequence_state",
                             lambda m: show(topic="/deploy/sequence_state", stamp=_stamp(m), state=m.state,
                                            step_index=m.step_index, reason=m.reason), latched)
    node.create_subscription(ReleaseCommand, "/deploy/release_command",
                             lambda m: show(topic="/deploy/release_command", stamp=_stamp(m), action=m.action,
                                            actuator_id=m.actuator_id, command_id=m.command_id), reliable)
    print("READY", flush=True)
    deadline = time.monotonic() + args.seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
