#!/usr/bin/env python3
"""CPU time of the real predictor node streaming at a given rate, read from /proc (Linux).

Starts `python -m deploy_ros.nodes.predictor` on a private ROS domain (loopback only), counts the
expected configurations it publishes, and reads the node's user + system CPU time over a window:

  scenario static:    before any release (the folded star): the same configuration every tick
  scenario releasing: a release whose nominal duration outlasts the window, so every tick
                      computes a new configuration (the worst case)
  scenario dynamics:  timing=dynamics, a release that latches after ~0.4 s, then static
  scenario floor:     a bare paced publisher of the same message: the node's paced loop
                      (deploy_ros.nodes.pacing) publishing one serialized expected configuration,
                      spun as the node is, computing and signing nothing

and, in this process (--ticks), what one tick of a release costs on the node's stream path
(table sample, serialization in place) against the exact path it replaced (module model,
message objects, rosidl serialization), with the ratio. With the floor measured in the same run,
each scenario's `ratio` is its CPU over the floor's (None when the floor used less than /proc
counts, 10 ms: a window too short).

  .venv/bin/python tools/predictor_cpu.py [--rate 200] [--seconds 10] [--scenario all] [--ticks]
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from deploy_ros_msgs.msg import SequenceState, StructureConfiguration
from rclpy.serialization import serialize_message

from deploy_ros.benchmark.speed_accuracy import best_time
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.model import topics
from deploy_ros.model.structure import ARMS
from deploy_ros.nodes.configuration_msgs import ConfigurationEncoder, to_message
from deploy_ros.nodes.lifecycle_manager import manager_command
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.prediction.stream import PredictionStream
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated

SCENARIOS = {
    "floor": {"bare": True, "release": False},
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
    if setup.get("bare"):
        command = [sys.executable, str(Path(__file__).resolve()), "--bare-publisher", "--rate", str(rate_hz)]
        processes = [subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                      start_new_session=True)]
    else:
        command = [sys.executable, "-m", "deploy_ros.nodes.predictor", "--ros-args", "-p", f"rate_hz:={rate_hz}",
                   "-p", f"timing:={setup['timing']}", "-p", f"release_duration_s:={setup['release_duration_s']}"]
        processes = [subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                      start_new_session=True),
                     subprocess.Popen(manager_command(sys.executable, "predictor"), env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True)]
    node_process = processes[0]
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
            if node_process.poll() is not None:
                raise RuntimeError(f"{scenario}: the node exited: {node_process.stderr.read().decode()}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"{scenario}: the node did not stream within 60 s")
            executor.spin_once(timeout_sec=0.05)
        if setup["release"]:
            sequence = load_validated(DEFAULT_SEQUENCE)
            message = SequenceState(state=SequenceState.RUNNING, stage=SequenceState.STAGE_SETTLING, step_index=1,
                                    step_count=len(sequence.steps), step_id="release_set1", step_kind="release",
                                    sequence_id=sequence.id, sequence_checksum=sequence.checksum)
            deadline = time.monotonic() + 10.0
            while not any(step == 1 for step, _ in progress) and time.monotonic() < deadline:
                message.header.stamp = probe.get_clock().now().to_msg()  # again until the node has it
                state.publish(message)
                spin(0.25)
        spin(2.0)  # past start-up and the first ticks of the release
        count, cpu, wall = len(stamps), cpu_seconds(node_process.pid), time.monotonic()
        spin(seconds)
        cpu, wall, count = cpu_seconds(node_process.pid) - cpu, time.monotonic() - wall, len(stamps) - count
        released = any(step == 1 and value > 0 for step, value in progress)  # the node took the release
    finally:
        for process in processes:
            with contextlib.suppress(ProcessLookupError):  # it may have exited by itself
                os.killpg(process.pid, signal.SIGTERM)
            process.wait(10)
        probe.destroy_node()
        context.try_shutdown()
    return {"scenario": scenario, "rate_hz": rate_hz, "window_s": round(wall, 3), "received_hz": round(count / wall, 1),
            "cpu_fraction_of_one_core": round(cpu / wall, 4), "released": released}


def bare_publisher(rate_hz: float) -> None:
    """The floor: a node that publishes one serialized expected configuration (3-square module, the
    default sequence's first step) at rate_hz from the predictor's paced loop, spun as every node
    is, until SIGTERM."""
    from rclpy.node import Node

    from deploy_ros.nodes.pacing import PacedLoop
    from deploy_ros.nodes.qos import create_topic_publisher
    from deploy_ros.nodes.node_main import run_node

    sequence = load_validated(DEFAULT_SEQUENCE)
    timeline = DeploymentTimeline(load_structure()[0], sequence.steps, 2.0)
    encoder = ConfigurationEncoder(ARMS, timeline.module.n, timeline.steps[0].id)
    encoder.fill(PredictionStream(timeline).sample(0.0, 0, timeline.progress(0, None)))
    message = encoder.stamped(time.time())

    class BarePublisher(Node):
        def __init__(self):
            super().__init__("predictor")
            publisher = create_topic_publisher(self, StructureConfiguration, topics.EXPECTED_CONFIGURATION)
            self.loop = PacedLoop(self, rate_hz, lambda: publisher.publish(message))

    run_node(BarePublisher, [])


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
    parser.add_argument("--scenario", choices=[*SCENARIOS, "all"], default="all",
                        help="a scenario (measured after the floor) or all (default)")
    parser.add_argument("--ticks", action="store_true", help="only the in-process cost per tick, both paths")
    parser.add_argument("--bare-publisher", action="store_true", help=argparse.SUPPRESS)  # the floor's process
    args = parser.parse_args()
    if args.bare_publisher:
        bare_publisher(args.rate)
        return 0
    if args.ticks:
        print(json.dumps(tick_costs()), flush=True)
        return 0
    domain_id = int(os.environ.get("ROS_DOMAIN_ID") or random.randint(150, 230))
    floor = None
    for scenario in SCENARIOS if args.scenario == "all" else ["floor", args.scenario]:
        result = measure(scenario, args.rate, args.seconds, domain_id)
        if scenario == "floor":
            floor = result["cpu_fraction_of_one_core"]
        else:
            result["ratio"] = round(result["cpu_fraction_of_one_core"] / floor, 2) if floor else None
        print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
