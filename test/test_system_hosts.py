"""The deployment across three hosts, each a network namespace the test makes (host_network.py):
flight (sequencer, predictor, monitor, lifecycle manager), actuators (hairpin actuators, coil
mechanism, structure simulator) and ground (the launcher, which runs the deployment as operator,
and the recorder). Each host runs `deploy-ros launch CONFIG --host NAME --keys DIR/NAME/keys` with
the keys `deploy-ros provision` wrote for it, its DDS discovery LOCALHOST with the other hosts as
static peers: traffic crosses only the test's own bridge.

One launched system is shared by the module's deployment tests: the deployment itself, the ground
recording, and a host's link taken down and up. The clock test runs processes of its own in the
same namespaces, with SUBNET discovery, before that system is started.
"""
from __future__ import annotations

import json
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from conftest import next_domain_id, ros_env, wait_until
from host_network import host_network
from system_harness import ALL_ACTUATORS, DEPLOY_ROS, THREE_HOSTS, system_config

from deploy_ros.cli.main import main
from deploy_ros.launcher.config import LAUNCHER, load_launch_config, node_command, write_run_parameters
from deploy_ros.launcher.processes import read_process_table
from deploy_ros.model import topics
from deploy_ros.nodes.common import CLOCK_OFFSET_PARAMETER
from deploy_ros.nodes.lifecycle_manager import manager_command
from deploy_ros.recording.run_record import load_run
from deploy_ros.security.keys import create_keystore

HOSTS = tuple(THREE_HOSTS)
RUN_TIMEOUT_S = 180.0
"""The whole deployment across hosts, bring-up included (about 40 s on 2 loaded cores)."""
READY = "every node is up"


@pytest.fixture(scope="module")
def network():
    with host_network(HOSTS) as network:
        yield network


def new_text(path_or_child, start: int) -> str:
    """What a log (a Child, or a file) holds beyond its first `start` characters."""
    text = path_or_child.output() if hasattr(path_or_child, "output") else Path(path_or_child).read_text()
    return text[start:]


# ------------------------------------------------------------------ clocks

CLOCK_NODES = ("predictor", "monitor", "structure_simulator")
CLOCK_TOLERANCE_S = 0.01
"""The README's clock requirement: every host within this of the flight computer."""


def _lines(peer, since: float) -> list[dict]:
    out = []
    for line in peer.output().splitlines():
        if line.startswith("{"):
            record = json.loads(line)
            if record["t"] >= since:
                out.append(record)
    return out


def test_a_sensor_clock_ahead_within_the_tolerance_is_accepted_and_beyond_it_refused(network, tmp_path):
    """The monitor (flight) judges the measured configuration the structure simulator (actuators)
    stamps on its host's clock against the predictor's stream (flight). With that clock
    CLOCK_TOLERANCE_S ahead the monitor is OK; 0.15 s ahead the measurements pass the signed
    message's checks but align with no expected sample (the monitor's align_tolerance_s is 0.05 s:
    only one delivered more than 0.1 s late would): STALE; 0.3 s ahead they are refused as stamped
    in the future (its future_tolerance_s, 0.2 s)."""
    env = ros_env(next_domain_id(), ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
    config = load_launch_config(system_config(tmp_path))
    keys = create_keystore(tmp_path / "keys", [])
    nodes = tuple(config.node(name) for name in CLOCK_NODES)
    parameters = write_run_parameters(config, tmp_path, keys, nodes=nodes)
    commands = {spec.name: node_command(spec, [config.structure_file, parameters], sys.executable) for spec in nodes}
    started = []

    def start(host: str, argv, name: str):
        started.append(network.start(host, argv, env, tmp_path, name=name))
        return started[-1]

    try:
        peer = start("ground", [sys.executable, Path(__file__).parent / "reports_peer.py", "--seconds", "120"],
                     "reports_peer")
        for name in ("predictor", "monitor"):
            start("flight", commands[name], name)
        manager = start("flight", manager_command(sys.executable, *CLOCK_NODES, check_period_s=0.5,
                                                  check_timeout_s=1.0, retry_period_s=1.0), "lifecycle_manager")
        peer.wait_for_output("READY", 30)

        def verdicts(since: float, wanted=lambda record: True) -> list[dict]:
            return [r for r in _lines(peer, since) if r["topic"] == topics.DIVERGENCE.name and wanted(r)]

        def refusals(since: float) -> list[str]:
            return [r["reason"] for r in _lines(peer, since) if r["topic"] == topics.INPUT_REJECTIONS.name
                    and r["node"] == "/monitor" and r["interface"] == topics.MEASURED_CONFIGURATION.name]

        for offset_s, outcome in ((CLOCK_TOLERANCE_S, "accepted"), (0.15, "not aligned"), (0.3, "refused")):
            logged = len(manager.output())
            simulator = start("actuators", [*commands["structure_simulator"], "-p",
                                            f"{CLOCK_OFFSET_PARAMETER}:={offset_s}"], f"structure_simulator_{offset_s}")
            wait_until(lambda: re.search(r"active: .* ACTIVE", new_text(manager, logged)), 60,
                       f"the manager ACTIVE with the simulator {offset_s:+g} s ahead")
            active_at = time.monotonic()
            expected = {"accepted": lambda r: r["level"] == 0,
                        "not aligned": lambda r: "newest measurement aligned with the expected" in r["summary"],
                        "refused": lambda r: r["level"] == 3 and refusals(active_at)}[outcome]
            first = wait_until(lambda: verdicts(active_at, expected), 15,
                               f"the monitor's verdict with the sensor {offset_s:+g} s ahead")[0]
            time.sleep(3.0)  # a window of verdicts with this clock
            window = verdicts(first["t"])
            assert len(window) >= 20, window  # 10 Hz
            stale = sum(r["level"] == 3 for r in window) / len(window)
            if outcome == "accepted":
                assert stale == 0 and not refusals(active_at), (window, refusals(active_at))
            elif outcome == "not aligned":
                assert stale >= 0.8 and not refusals(active_at), window
            else:
                assert stale == 1, window
                assert all(re.fullmatch(r"sensor message stamped 0\.[23]\d\d s in the future \(tolerance 0\.2 s\)",
                                        reason) for reason in refusals(active_at)), refusals(active_at)
            simulator.stop()
    finally:
        for child in reversed(started):
            child.stop()


# ------------------------------------------------------------------ the deployment across hosts

@dataclass
class ThreeHostRun:
    """One deployment across the three hosts: each host's launcher, run directory and keys."""

    config: Path
    keys: Path
    run_dirs: dict
    launchers: dict
    ground_exit: int
    bringup_s: float  # from the first host's start to the ground launcher's READY

    def outputs(self) -> str:
        return "\n".join(f"----- {host}:\n{child.output()}" for host, child in self.launchers.items())


@pytest.fixture(scope="module")
def deployed(network, tmp_path_factory) -> ThreeHostRun:
    """Provision the keys, start flight, actuators and ground, and wait for the ground launcher to
    end its deployment; flight and actuators keep their nodes up (until the module ends)."""
    root = tmp_path_factory.mktemp("three_hosts")
    config = system_config(root, {"launcher": {"hosts": THREE_HOSTS}})
    assert main(["provision", str(config), "--out", str(root / "keys")]) == 0
    env = ros_env(next_domain_id())
    launchers, run_dirs = {}, {}
    started = time.monotonic()
    for host in HOSTS:
        run_dirs[host] = root / host
        launchers[host] = network.start(host, [DEPLOY_ROS, "launch", config, "--host", host,
                                               "--keys", root / "keys" / host / "keys", "--run-dir", run_dirs[host],
                                               "--static-peers", ",".join(network.peers(host))],
                                        env, root, name="deploy-ros-launch")
    ground = launchers["ground"]
    up_at = None
    while ground.poll() is None and time.monotonic() - started < RUN_TIMEOUT_S:
        if up_at is None and READY in ground.output():
            up_at = time.monotonic()
        time.sleep(0.05)
    run = ThreeHostRun(config, root / "keys", run_dirs, launchers, ground.poll(),
                       (up_at or float("nan")) - started)
    print(f"\nbring-up across three hosts: {run.bringup_s:.1f} s from the first host's start to '{READY}'")
    return run


def test_a_default_deployment_across_three_hosts_completes(deployed):
    assert deployed.ground_exit == 0, deployed.outputs()
    ground = deployed.launchers["ground"].output()
    assert "DEPLOYED in" in ground and "released sets, in order: set1, set2; FIRE commands seen: 8" in ground
    for host, child in deployed.launchers.items():
        if host != "ground":
            assert child.poll() is None, deployed.outputs()  # still serving its nodes
            assert f"nodes of host {host} started; host ground runs the deployment" in child.output()
    # Each host started its own nodes only, from its own keys.
    for host, names in THREE_HOSTS.items():
        run_dir = deployed.run_dirs[host]
        assert set(read_process_table(run_dir)) == set(names) - {LAUNCHER}
        sections = yaml.safe_load((run_dir / "parameters.yaml").read_text())
        key_dirs = {section["ros__parameters"].get("key_dir") for section in sections.values()} - {None}
        assert key_dirs <= {str(deployed.keys / host / "keys")}
        assert not (run_dir / "keys").exists()
    assert [host for host in HOSTS if (deployed.keys / host / "keys" / "operator.key").exists()] == ["ground"]
    # The flight host's manager brought every node up by name, those of the other hosts too.
    manager = (deployed.run_dirs["flight"] / "lifecycle_manager.log").read_text()
    everyone = [spec.name for spec in load_launch_config(deployed.config).nodes if spec.name != "lifecycle_manager"]
    assert f"active: {', '.join(everyone)} ACTIVE" in manager
    # The sequencer's journal, on flight: every hairpin (on actuators) fired once, set 1 before set 2.
    (journal,) = (deployed.run_dirs["flight"] / "journal").glob("*.jsonl")
    records = [json.loads(line) for line in journal.read_text().splitlines()]
    fired = [r["actuator_id"] for r in records if r["type"] == "FIRE_SENT"]
    assert sorted(fired[:4]) == ALL_ACTUATORS[:4] and sorted(fired[4:]) == ALL_ACTUATORS[4:]
    assert records[-1]["type"] == "COMPLETE"


def test_the_ground_recording_holds_every_topic_of_every_host(deployed):
    assert deployed.ground_exit == 0, deployed.outputs()
    (path,) = deployed.run_dirs["ground"].glob("*.mcap")
    record = load_run(path)
    assert not record.problems
    config = load_launch_config(deployed.config)
    for host in config.hosts:
        executables = {spec.executable for spec in host.nodes}
        published = [topic.name for topic in topics.TOPICS if executables & set(topic.publishers)
                     and topic is not topics.INPUT_REJECTIONS]  # published only when an input is refused
        assert published or host.name == "ground"
        assert all(record.counts[name] > 0 for name in published), (host.name, record.counts)
    assert {m.msg.actuator_id for m in record.on(topics.ACTUATOR_STATUS.name)} == set(ALL_ACTUATORS)
    assert {m.msg.actuator_id for m in record.on(topics.ACTUATOR_ACK.name)} == set(ALL_ACTUATORS)
    logged = {m.msg.name for m in record.on("/rosout")}  # the log of every node but the recorder itself
    assert {spec.name for spec in config.nodes if spec.executable != "recorder"} <= logged, logged


def test_a_host_cut_off_goes_silent_and_is_heard_again_once_its_link_is_back(network, deployed):
    """A smoke check of the harness's partition: with the actuators host's link down, the flight
    monitor hears no measurement (STALE); with it up again, it judges them again."""
    monitor = deployed.run_dirs["flight"] / "monitor.log"
    logged = len(monitor.read_text())
    network.cut("actuators")
    try:
        wait_until(lambda: re.search(r"verdict STALE: newest measurement", new_text(monitor, logged)), 20,
                   "the flight monitor STALE")
        logged = len(monitor.read_text())
    finally:
        network.restore("actuators")
    wait_until(lambda: re.search(r"verdict OK", new_text(monitor, logged)), 30, "the flight monitor judging again")
