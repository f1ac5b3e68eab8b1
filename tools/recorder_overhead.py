"""Measure what the recorder costs the control path: command -> acknowledgement round trips over
DDS, and the publisher's publish() time, without and then with the recorder subscribed.

    .venv/bin/python tools/recorder_overhead.py [--bursts 60] [--rounds 2] [--domain 77]

Processes: predictor and structure_simulator (the 50 Hz configuration streams, the recorder's
main load), an echo actuator (this script with --echo: acknowledges every ReleaseCommand), and in
alternate halves the recorder. The measuring node sends release-step bursts (ARM then FIRE to 8
actuators, as the sequencer does) every 0.25 s. Prints percentiles per condition and the
recorder's own CPU, dropped and lost counts. DDS stays on loopback (LOCALHOST discovery).
"""
from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ACTUATORS = [f"set{s}_arm{a}" for s in (1, 2) for a in range(4)]


def echo() -> int:
    """An actuator stand-in: one ActuatorAck per ReleaseCommand, at once."""
    import rclpy
    from deploy_ros_msgs.msg import ActuatorAck, ReleaseCommand
    from rclpy.executors import ExternalShutdownException

    from deploy_ros.model import topics
    from deploy_ros.nodes.qos import topic_qos

    rclpy.init()
    node = rclpy.create_node("echo_actuator")
    ack = node.create_publisher(ActuatorAck, topics.ACTUATOR_ACK.name, topic_qos(topics.ACTUATOR_ACK))
    node.create_subscription(
        ReleaseCommand, topics.RELEASE_COMMAND.name,
        lambda m: ack.publish(ActuatorAck(actuator_id=m.actuator_id, command_id=m.command_id, action=m.action,
                                          result=ActuatorAck.ACCEPTED)),
        topic_qos(topics.RELEASE_COMMAND))
    try:
        rclpy.spin(node)  # rclpy's own SIGINT/SIGTERM handlers shut the context down
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


def measure(bursts: int) -> dict:
    """Round-trip and publish() times (s) of `bursts` release-step bursts."""
    import rclpy
    from deploy_ros_msgs.msg import ActuatorAck, ReleaseCommand
    from rclpy.executors import SingleThreadedExecutor

    from deploy_ros.model import topics
    from deploy_ros.nodes.qos import topic_qos

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("overhead_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sent, round_trips, publish_s = {}, [], []
    node.create_subscription(ActuatorAck, topics.ACTUATOR_ACK.name,
                             lambda m: round_trips.append(time.perf_counter() - sent.pop(m.command_id)),
                             topic_qos(topics.ACTUATOR_ACK))
    command = node.create_publisher(ReleaseCommand, topics.RELEASE_COMMAND.name,
                                    topic_qos(topics.RELEASE_COMMAND))
    deadline = time.monotonic() + 30
    while command.get_subscription_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    time.sleep(1.0)
    command_id = 0
    for _ in range(bursts):
        for action in (ReleaseCommand.ARM, ReleaseCommand.FIRE):
            for actuator in ACTUATORS:
                command_id += 1
                message = ReleaseCommand(actuator_id=actuator, set_id=actuator[:4], action=action,
                                         command_id=command_id)
                start = time.perf_counter()
                sent[command_id] = start
                command.publish(message)
                publish_s.append(time.perf_counter() - start)
        end = time.monotonic() + 0.25
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    end = time.monotonic() + 2
    while sent and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    node.destroy_node()
    context.try_shutdown()
    return {"round_trip": round_trips, "publish": publish_s, "missing": len(sent)}


def percentiles(values) -> str:
    ms = sorted(v * 1e3 for v in values)
    pick = lambda q: ms[min(len(ms) - 1, int(q * len(ms)))]  # noqa: E731
    return (f"median {statistics.median(ms):.3f}  p95 {pick(0.95):.3f}  p99 {pick(0.99):.3f}  "
            f"max {ms[-1]:.3f} ms (n={len(ms)})")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bursts", type=int, default=60, help="release-step bursts per condition and round")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of (without, with): drift hits both alike")
    parser.add_argument("--domain", type=int, default=77)
    parser.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo:
        return echo()
    from deploy_ros.nodes.lifecycle_manager import manager_command

    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(args.domain))
    python = sys.executable
    background = [subprocess.Popen([python, "-m", f"deploy_ros.nodes.{name}"], stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL) for name in ("predictor", "structure_simulator")]
    background.append(subprocess.Popen(manager_command(python, "predictor", "structure_simulator"),
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    background.append(subprocess.Popen([python, __file__, "--echo"]))
    out = Path(tempfile.mkdtemp(prefix="recorder_overhead_"))
    results = {"without recorder": {"round_trip": [], "publish": [], "missing": 0},
               "with recorder   ": {"round_trip": [], "publish": [], "missing": 0}}
    closing_lines = []
    try:
        time.sleep(3)
        for round_index in range(args.rounds):
            for label, recording in (("without recorder", False), ("with recorder   ", True)):
                recorder = None
                if recording:
                    recorder = subprocess.Popen(
                        [python, "-m", "deploy_ros.nodes.recorder", "--ros-args", "-p",
                         f"output_path:={out / f'overhead{round_index}.mcap'}"],
                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                    recorder_manager = subprocess.Popen(manager_command(python, "recorder", name="recorder_manager"),
                                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    time.sleep(4)
                result = measure(args.bursts)
                for key in ("round_trip", "publish"):
                    results[label][key] += result[key]
                results[label]["missing"] += result["missing"]
                if recorder is not None:
                    recorder_manager.terminate()
                    recorder_manager.wait(10)
                    recorder.send_signal(signal.SIGINT)
                    output = recorder.communicate(timeout=30)[0]
                    closing_lines += [line for line in output.splitlines() if line.startswith("recorder: closed")]
    finally:
        for process in background:
            process.terminate()
            process.wait(10)
    for label, result in results.items():
        print(f"{label}: command->ack round trip {percentiles(result['round_trip'])}; "
              f"publish() {percentiles(result['publish'])}; unanswered {result['missing']}")
    print("\n".join(closing_lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
