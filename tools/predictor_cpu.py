#!/usr/bin/env python3
"""CPU time of the real predictor node streaming at a given rate, read from /proc (Linux).

Starts `python -m deploy_ros.nodes.predictor` on a private ROS domain (loopback only), counts the
expected configurations it publishes, and reads the node's user + system CPU time over a window:

  scenario static:    before any release (the folded star): the same configuration every tick
  scenario releasing: a release whose nominal duration outlasts the window, so every tick
                      computes a new configuration (the worst case)
  scenario dynamics:  timing=dynamics, a release that latches after ~0.4 s, then static

and, in this process (--ticks), what one tick of a release costs on the node's stream path
(table sample, serialization in place) against the exact path it replaced (module model,
message objects, rosidl serialization), with the ratio.

  .venv/bin/python tools/predictor_cpu.py [--rate 200] [--seconds 10] [--scenario all] [--ticks]
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import rclpy
from deploy_ros_msgs.msg import SequenceState, StructureConfiguration
from rclpy.serialization import serialize_message

from deploy_ros.benchmark.speed_accuracy import best_time
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.model import topics
from deploy_ros.model.structure import ARMS
from deploy_ros.nodes.convert import ConfigurationEncoder, to_message
from deploy_ros.nodes.lifecycle_manager import manager_command
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.prediction.stream import PredictionStream
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated

SCENARIOS = {
    "static": {"timing": "nominal", "release_duration_s": 2.0, "release": False},
    "releasing": {"timing": "nominal", "release_duration_s": 1e6, "release": True},
    "dynamics": {"timing": "dynamics", "release_duration_s": 2.0, "release": True},
}


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (s), from /proc/<pid>/stat."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(scenario: str, rate_hz: float, seconds: float, domain_id: int) -> dict:
    """Start the node, let it settle, and measure its CPU share and publish rate over `seconds`."""
    setup = SCENARIOS[scenario]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    command = [sys.executable, "-m", "deploy_ros.nodes.predictor", "--ros-args", "-p", f"rate_hz:={rate_hz}",
               "-p", f"timing:={setup['timing']}", "-p", f"release_duration_s:={setup['release_duration_s']}"]
    node_process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                    start_new_session=True)
    manager = subprocess.Popen(manager_command(sys.executable, "predictor"), env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    probe = rclpy.create_node("predictor_cpu_probe", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    stamps, progress = [], []

    def on_configuration(msg: StructureConfiguration) -> None:
        stamps.append(time.monotonic())
        progress.append((msg.step_index, msg.step_progress))
    probe.create_subscription(StructureConfiguration, topics.EXPECTED_CONFIGURATION.name, on_configuration,
                              topic_qos(topics.EXPECTED_CONFIGURATION))
    state = probe.create_publisher(SequenceState, topics.SEQUENCE_STATE.name, topic_qos(topics.SEQUENCE_STATE))

    def spin(duration: float) -> None:
        end = time.monotonic() + duration
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    try:
        deadline = time.monotonic() + 60
        while len(stamps) < 20:
            if node_process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"predictor did not stream: {node_process.stderr.read().decode()}")
            executor.spin_once(timeout_sec=0.05)
        if setup["release"]:
            sequence = load_validated(DEFAULT_SEQUENCE)
            message = SequenceState(state=SequenceState.RUNNING, stage=SequenceState.STAGE_SETTLING, step_index=1,
                                    step_count=len(sequence.steps), step_id="release_set1", step_kind="release",
                                    sequence_id=sequence.id, sequence_checksum=sequence.checksum)
            message.header.stamp = probe.get_clock().now().to_msg()
            state.publish(message)
        spin(2.0)  # past start-up and the first ticks of the release
        count, cpu, wall = len(stamps), cpu_seconds(node_process.pid), time.monotonic()
        spin(seconds)
        cpu, wall, count = cpu_seconds(node_process.pid) - cpu, time.monotonic() - wall, len(stamps) - count
        released = any(step == 1 and value > 0 for step, value in progress)  # the node took the release
    finally:
        for process in (manager, node_process):
            os.killpg(process.pid, signal.SIGTERM)
            process.wait(10)
        probe.destroy_node()
        context.try_shutdown()
    return {"scenario": scenario, "rate_hz": rate_hz, "window_s": round(wall, 3), "received_hz": round(count / wall, 1),
            "cpu_fraction_of_one_core": round(cpu / wall, 4), "released": released}


def tick_costs(ticks: int = 2000) -> dict:
    """Microseconds per tick of a release (four arms at their own progress), both paths."""
    sequence = load_validated(DEFAULT_SEQUENCE)
    timeline = DeploymentTimeline(load_structure()[0], sequence.steps, 2.0)
    step = min(timeline.release_of_step)
    stream, encoder = PredictionStream(timeline), ConfigurationEncoder(ARMS, timeline.module.n, timeline.steps[step].id)
    elapsed = np.linspace(0.0, 2.0, ticks)

    def exact():
        for t in elapsed:
            progress = timeline.progress(step, t + np.array([0.0, 0.01, 0.02, 0.03]))
            sample = timeline.sample(t, step, progress.partial, progress.full)
            serialize_message(to_message(sample, timeline.steps[step].id, progress.step_progress))

    def streamed():
        for t in elapsed:
            progress = timeline.progress(step, t + np.array([0.0, 0.01, 0.02, 0.03]))
            encoder.fill(stream.sample(t, step, progress), progress.step_progress)
            encoder.stamped(t)
    exact_us, stream_us = (best_time(path) / ticks * 1e6 for path in (exact, streamed))
    return {"ticks": ticks, "exact_path_us": round(exact_us, 1), "stream_path_us": round(stream_us, 1),
            "speedup": round(exact_us / stream_us, 1)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rate", type=float, default=200.0, help="rate_hz of the node (default 200)")
    parser.add_argument("--seconds", type=float, default=10.0, help="measurement window (default 10 s)")
    parser.add_argument("--scenario", choices=[*SCENARIOS, "all"], default="all")
    parser.add_argument("--ticks", action="store_true", help="only the in-process cost per tick, both paths")
    args = parser.parse_args()
    if args.ticks:
        print(json.dumps(tick_costs()), flush=True)
        return 0
    domain_id = random.randint(150, 230)
    for scenario in SCENARIOS if args.scenario == "all" else [args.scenario]:
        print(json.dumps(measure(scenario, args.rate, args.seconds, domain_id)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
