"""Helpers of the system tests (test_system_*.py): a fast launch configuration, `deploy-ros launch`
as a child process, and an observer on the test's own rclpy node that records what crosses DDS.

Timings are shortened so that a whole mock deployment takes a few seconds: the drum pays out 6 rad
at up to 2 rad/s and cords tension at 6 N/s; releases keep their nominal 2 s snap (the predictor
at the nominal-path level, the simulated structure on its nominal timing, not the defaults' release
dynamics), since faster snaps turn the timing jitter of a loaded 2-core machine into residuals over
the thresholds. test_system_plant.py runs the defaults' levels over DDS.
"""
from __future__ import annotations

import copy
import os
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from deploy_ros.launcher.processes import read_process_table
from deploy_ros.model import topics
from deploy_ros.model.timebase import from_sec_nanosec
from deploy_ros.nodes.signing import reader_qos
from deploy_ros.sequencing import write_sequence

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config" / "deploy_ros.yaml"
STRUCTURE = ROOT / "config" / "prototype_1p7m.yaml"
DEFAULT_SEQUENCE = ROOT / "config" / "sequence_default.yaml"
DEPLOY_ROS = Path(sys.executable).parent / "deploy-ros"
ALL_ACTUATORS = [f"set{s}_arm{a}" for s in (1, 2) for a in range(4)]
THREE_HOSTS = {"flight": ["sequencer", "predictor", "monitor", "lifecycle_manager"],
               "actuators": ["coil_mechanism", "hairpin_set1", "hairpin_set2", "structure_simulator"],
               "ground": ["launcher", "recorder"]}
"""launcher.hosts of the README's deployment across machines, for config/deploy_ros.yaml's nodes."""


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:
        return stat.read().split(")")[-1].split()[0] != "Z"


def stamp_s(message_stamp) -> float:
    return from_sec_nanosec(message_stamp.sec, message_stamp.nanosec)


def run_to_exit(ros_node, launcher, timeout=90.0) -> int:
    """Spin the test's node until `deploy-ros launch` exits, then a little more for messages in
    flight; its exit code."""
    ros_node.spin_until(lambda: launcher.poll() is not None, timeout, "deploy-ros launch to exit")
    end = time.monotonic() + 0.3
    ros_node.spin_until(lambda: time.monotonic() > end, 2, "messages in flight")
    return launcher.poll()


def until(ros_node, launcher, predicate, timeout: float, what: str):
    """Spin the test's node until predicate() holds; fail at once (with the launcher's output) if
    `deploy-ros launch` exits first."""
    def done():
        if launcher.poll() is not None and not predicate():
            raise AssertionError(f"deploy-ros launch exited ({launcher.poll()}) while waiting for {what}:\n"
                                 f"{launcher.output()}")
        return predicate()
    return ros_node.spin_until(done, timeout, what)


def running(seen) -> bool:
    from deploy_ros_msgs.msg import SequenceState
    return seen.state() is not None and seen.state().state == SequenceState.RUNNING


def started_pids(launcher) -> dict:
    """The pids of the node processes of `deploy-ros launch`, by name, from its run's node table."""
    return {name: entry.pid for name, entry in read_process_table(launcher.run_dir).items()}


# The test machine (2 cores) runs eight processes per test, often beside other work: allow a
# second of silence before STALE.
# A process killed with SIGKILL can stall DDS delivery to the others for about 3 s (seen once
# in four full runs: every actuator and the coil "silent" 3 s after the monitor was killed), so
# actuator silence counts as lost only after 3.5 s.
FAST = {
    "launcher": {"startup_timeout_s": 40.0, "run_timeout_s": 60.0, "hold_timeout_s": 30.0},
    "sequencer": {"actuator_timeout_s": 3.5, "monitor_timeout_s": 1.5},
    "monitor": {"stale_timeout_s": 1.0},
    "coil_mechanism": {"arm_length_m": 0.6, "max_accel_rad_s2": 4.0, "tension_rate_n_s": 6.0},
    "predictor": {"level": "nominal-path", "envelope_level": "nominal-path"},
    "structure_simulator": {"timing": "nominal"},
}


def fast_sequence(path: Path, uncoil_rate: float = 2.0) -> Path:
    """The default sequence with a faster uncoil and short timeouts, written with its checksum."""
    mapping = yaml.safe_load(DEFAULT_SEQUENCE.read_text())["sequence"]
    for step in mapping["steps"]:
        # 2 s, not 1: once, after a node's SIGKILL and restart, no ack of a whole actuator process
        # arrived within 1 s in a fresh-clone CI run (delivery stalled, cause not found).
        step["ack_timeout_s"] = 2.0
        step["settle_timeout_s"] = {"uncoil": 20.0, "release": 6.0, "tension": 6.0}[step["kind"]]
        if step["kind"] == "uncoil":
            step["rate_rad_s"] = uncoil_rate
    write_sequence(path, mapping)
    return path


def _merge(base: dict, overrides: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        out[key] = _merge(out.get(key, {}), value) if isinstance(value, dict) else value
    return out


def system_config(tmp_path: Path, overrides: dict | None = None, uncoil_rate: float = 2.0,
                  nodes: list | None = None) -> Path:
    """A launch configuration in tmp_path: config/deploy_ros.yaml, FAST, then `overrides`
    ({node or "launcher": {parameter: value}}), on a fast sequence."""
    document = yaml.safe_load(CONFIG.read_text())
    sequence = fast_sequence(tmp_path / "sequence.yaml", uncoil_rate)
    layers = [FAST, {name: {"sequence_file": str(sequence)} for name in ("sequencer", "predictor",
                                                                         "structure_simulator")},
              {"launcher": {"structure_file": str(STRUCTURE)}}, overrides or {}]
    if nodes is not None:
        layers.append({"launcher": {"nodes": nodes}})
    for layer in layers:
        for name, params in layer.items():
            section = document.setdefault(name, {"ros__parameters": {}})
            section["ros__parameters"] = _merge(section.get("ros__parameters") or {}, params)
    path = tmp_path / "deploy_ros_test.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def launch(spawn, config: Path, run_dir: Path, *extra: str):
    """`deploy-ros launch CONFIG --run-dir RUN_DIR` as a child of the test (its `config` and `run_dir` noted)."""
    process = spawn([str(DEPLOY_ROS), "launch", str(config), "--run-dir", str(run_dir), *extra],
                    name="deploy-ros launch")
    process.config, process.run_dir = Path(config), Path(run_dir)
    return process


def wait_ready(ros_node, launcher, timeout: float = 60.0) -> None:
    """Wait, spinning the test's node too, with the launcher's readiness wait (what `deploy-ros
    launch` waits for before its goal) on an OperatorClient of the run (its keystore, its sequence);
    fail with what is missing, or at once if `deploy-ros launch` exits."""
    from deploy_ros.launcher.client import OperatorClient
    from deploy_ros.launcher.config import RUN_KEYSTORE, load_launch_config
    from deploy_ros.launcher.deployment import sequencer_sequence
    from deploy_ros.launcher.readiness import wait_ready as run_ready
    from deploy_ros.security.keys import Keystore

    wait_prepared(launcher)
    config = load_launch_config(launcher.config)
    sequence = sequencer_sequence(config)
    client = OperatorClient(ros_node.context, "test_readiness", Keystore.load(launcher.run_dir / RUN_KEYSTORE),
                            sequence_checksum=sequence.checksum)
    try:
        problem = run_ready(client, [a for members in sequence.actuator_sets.values() for a in members], timeout,
                            lambda: (client.spin(0.02), ros_node.executor.spin_once(timeout_sec=0.02)),
                            lambda: f"deploy-ros launch exited ({launcher.poll()})" if launcher.poll() is not None
                            else None, [spec.name for spec in config.nodes_of("recorder")])
    finally:
        client.close()
    assert problem is None, f"{problem}:\n{launcher.output()}"


def operator_requests(ros_node, launcher):
    """The test as the operator of the launcher's run: requests signed with the run's operator key
    (the operator client's requests), once the launcher has made it."""
    from deploy_ros.launcher.operator_key import run_operator_key
    from deploy_ros.launcher.requests import OperatorRequests
    wait_prepared(launcher)
    return OperatorRequests(ros_node.node, run_operator_key(launcher.run_dir))


def wait_prepared(launcher, timeout: float = 30.0) -> None:
    """Wait until `deploy-ros launch` has prepared its run directory (parameters, keystore) and
    started a node: its node table lists one."""
    deadline = time.monotonic() + timeout
    while not started_pids(launcher):
        if launcher.poll() is not None or time.monotonic() > deadline:
            raise AssertionError(f"deploy-ros launch started no node (exit {launcher.poll()}):\n{launcher.output()}")
        time.sleep(0.05)


def restart_node(spawn, run_dir: Path, name: str):
    """Start node `name` of a `deploy-ros launch --run-dir RUN_DIR` again with the command the
    launcher started it with (its node table's): the same parameter files, journal_dir, state_dir
    and key."""
    return spawn(list(read_process_table(run_dir)[name].command), name=f"{name} again")


def first_answer(ros_node, send, timeout: float, what: str, answer_within: float = 5.0):
    """send() a request (it returns the future of the answer) and spin until one is answered,
    sending it again every `answer_within` s while none is; the first answer's result.

    After a node was killed and restarted, a client may still count the dead process's server
    (DDS forgets a SIGKILLed participant only when its lease runs out) and a request sent before
    the new server's endpoints matched is lost; like an operator, ask again. Only for requests
    whose repetition is harmless (a second goal while one runs is refused)."""
    deadline = time.monotonic() + timeout
    futures = []
    while True:
        futures.append(send())
        resend_at = min(deadline, time.monotonic() + answer_within)
        ros_node.spin_until(lambda: any(f.done() for f in futures) or time.monotonic() >= resend_at,
                            answer_within + 5.0, what)
        answered = [f for f in futures if f.done()]
        if answered:
            return answered[0].result()
        if time.monotonic() >= deadline:
            raise AssertionError(f"no answer to {what} within {timeout} s ({len(futures)} sent)")


def child_pid(launcher, name: str, timeout: float = 30.0) -> int:
    """The pid of node process `name` of `deploy-ros launch`, once its run's node table lists it."""
    deadline = time.monotonic() + timeout
    while name not in started_pids(launcher):
        if launcher.poll() is not None or time.monotonic() > deadline:
            raise AssertionError(f"no process {name} in the node table of deploy-ros launch "
                                 f"(exit {launcher.poll()}):\n{launcher.output()}")
        time.sleep(0.05)
    return started_pids(launcher)[name]


def wait_exit(launcher, timeout: float) -> int:
    """Wait for the launcher to exit; its exit code."""
    deadline = time.monotonic() + timeout
    while launcher.poll() is None:
        if time.monotonic() > deadline:
            raise AssertionError(f"deploy-ros launch still running after {timeout} s:\n{launcher.output()}")
        time.sleep(0.1)
    return launcher.poll()


@dataclass
class Observer:
    """Everything of interest seen on DDS by the test's node, with receive times (monotonic)."""

    commands: list = field(default_factory=list)  # (t, ReleaseCommand)
    coil_commands: list = field(default_factory=list)
    states: list = field(default_factory=list)  # (t, SequenceState)
    events: list = field(default_factory=list)  # (t, SequenceEvent)
    reports: list = field(default_factory=list)  # (t, DivergenceReport)
    coil: list = field(default_factory=list)  # (t, CoilState)
    rejections: list = field(default_factory=list)  # (t, InputRejection) of every node

    def fires(self) -> Counter:
        from deploy_ros_msgs.msg import ReleaseCommand
        return Counter(c.actuator_id for _, c in self.commands if c.action == ReleaseCommand.FIRE)

    def fire_order(self) -> list[str]:
        from deploy_ros_msgs.msg import ReleaseCommand
        return [c.actuator_id for _, c in self.commands if c.action == ReleaseCommand.FIRE]

    def state(self):
        return self.states[-1][1] if self.states else None

    def codes(self) -> list[str]:
        return [e.code for _, e in self.events]


def observe(ros_node) -> Observer:
    """Subscribe the test's node to release/coil commands, state, events, divergence, coil state
    and every node's input rejections, each with a node's history (reader_qos), so that a flood
    the test's node reads slower than it comes does not push the genuine messages out unread."""
    from deploy_ros_msgs.msg import (
        CoilCommand, CoilState, DivergenceReport, InputRejection, ReleaseCommand, SequenceEvent, SequenceState)

    seen = Observer()
    node = ros_node.node
    for message_type, topic, store in (
            (ReleaseCommand, topics.RELEASE_COMMAND, seen.commands),
            (CoilCommand, topics.COIL_COMMAND, seen.coil_commands),
            (SequenceState, topics.SEQUENCE_STATE, seen.states),
            (SequenceEvent, topics.SEQUENCE_EVENTS, seen.events),
            (DivergenceReport, topics.DIVERGENCE, seen.reports),
            (CoilState, topics.COIL_STATE, seen.coil),
            (InputRejection, topics.INPUT_REJECTIONS, seen.rejections)):
        node.create_subscription(message_type, topic.name, lambda m, s=store: s.append((time.monotonic(), m)),
                                 reader_qos(topic))
    return seen


def set_parameters(ros_node, node_name: str, values: dict, timeout: float = 10.0) -> None:
    """Set parameters of a running node through its /<node>/set_parameters service."""
    from rclpy.parameter import Parameter
    from rcl_interfaces.srv import SetParameters

    client = ros_node.node.create_client(SetParameters, f"/{node_name}/set_parameters")
    ros_node.spin_until(lambda: client.service_is_ready(), timeout, f"/{node_name}/set_parameters")
    request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    results = ros_node.wait_future(client.call_async(request), timeout, f"set {values} on {node_name}").results
    assert all(r.successful for r in results), [r.reason for r in results]
    ros_node.node.destroy_client(client)


def call(ros_node, service_type, name: str, request, timeout: float = 10.0):
    """Call a service from the test's node; the response."""
    client = ros_node.node.create_client(service_type, name)
    ros_node.spin_until(lambda: client.service_is_ready(), timeout, f"service {name}")
    response = ros_node.wait_future(client.call_async(request), timeout, f"response of {name}")
    ros_node.node.destroy_client(client)
    return response


def resume(ros_node, reason: str, launcher, timeout: float = 15.0):
    """/sequencer/resume, retried while refused: the sequencer hears the monitor's recovery (or a
    restarted monitor, once DDS has matched them) maybe after the test does, so, like an operator,
    try again, as the launcher's run's operator. The last response."""
    from deploy_ros_msgs.srv import OperatorCommand

    deadline, requests = time.monotonic() + timeout, operator_requests(ros_node, launcher)
    while True:
        response = call(ros_node, OperatorCommand, "/sequencer/resume", requests.command("resume", reason))
        if response.accepted or time.monotonic() > deadline:
            return response
        end = time.monotonic() + 0.3
        ros_node.spin_until(lambda: time.monotonic() > end, 2, "a pause")


def write_config(tmp_path, launcher=None, sections=None) -> Path:
    """A launch configuration in tmp_path: an empty structure, the launcher's and the given nodes' parameters."""
    (tmp_path / "structure.yaml").write_text("/**:\n  ros__parameters:\n    structure: {}\n")
    document = {"launcher": {"ros__parameters": {"structure_file": "structure.yaml", **(launcher or {})}}}
    for name, params in (sections or {}).items():
        document[name] = {"ros__parameters": params}
    path = tmp_path / "launch.yaml"
    path.write_text(yaml.safe_dump(document))
    return path
