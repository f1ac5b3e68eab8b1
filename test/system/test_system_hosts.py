"""The deployment across three hosts, each a network namespace the test makes (host_network.py):
flight (sequencer, predictor, monitor, lifecycle manager), actuators (hairpin actuators, coil
mechanism, structure simulator) and ground (the launcher, which runs the deployment as operator,
and the recorder). Each host runs `deploy-ros launch CONFIG --host NAME --keys DIR/NAME/keys` with
the keys `deploy-ros provision` wrote for it, its DDS discovery LOCALHOST with the other hosts as
static peers: traffic crosses only the test's own bridge.

One launched system is shared by the module's deployment tests: the deployment itself, the ground
recording, and two partitions while it runs (PARTITIONS: the actuators host cut off in release 1,
the ground host from the start of release 2; host_scenario.py cuts them on what a watcher on the
flight host sees). The clock test runs processes of its own in the same namespaces, with SUBNET
discovery, before that system is started. test_system_host_faults.py restarts the flight host's
sequencer and cuts the actuators host with a FIRE in flight, on a system of its own.
"""
from __future__ import annotations

import json
import re
import sys
import time
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import pytest
import yaml

from conftest import next_domain_id, ros_env, wait_until
from host_network import host_network
from host_scenario import (
    IN_FLIGHT_S, Partitions, Watcher, actuator_log, fires_inside, journal_records, launch_hosts, start_watcher)
from system_harness import ALL_ACTUATORS, THREE_HOSTS, stamp_s, system_config

from deploy_ros.cli.main import main
from deploy_ros.launcher.config import LAUNCHER, load_launch_config, node_command, write_run_parameters
from deploy_ros.launcher.processes import read_process_table
from deploy_ros.model import topics
from deploy_ros.nodes.common import CLOCK_OFFSET_PARAMETER
from deploy_ros.nodes.lifecycle_manager import manager_command
from deploy_ros.recording import analysis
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


def new_text(child, start: int) -> str:
    """What a child's log holds beyond its first `start` characters."""
    return child.output()[start:]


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
        peer = start("ground", [sys.executable, Path(__file__).parents[1] / "reports_peer.py", "--seconds", "120"],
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

PARTITIONS = [("actuators", "SET_RELEASED", "release_set1", 3.0), ("ground", "STEP_STARTED", "release_set2", 4.0)]
"""The deployment's partitions: the actuators host cut off for 3 s once set 1 is released (its
FIREs answered, the snap under way), the ground host for 4 s from the start of release 2 (which,
with the tension step, takes about 3 s: the flight side finishes alone). They do not overlap: the
ground cut waits for release 2, which comes only after release 1 has gone on again."""
LINK_LOST = ("monitor", "measurement", "STALE", "actuator status lost")
"""What a hold for a lost link to the actuators names: a STALE or silent monitor (no measurements),
or an actuator's status silence."""


@dataclass
class ThreeHostRun:
    """One deployment across the three hosts: each host's launcher, run directory and keys, the
    flight host's watcher and the links cut while it ran."""

    config: Path
    keys: Path
    run_dirs: dict
    launchers: dict
    ground_exit: int
    bringup_s: float  # from the first host's start to the ground launcher's READY
    watcher: Watcher
    partitions: Partitions

    def outputs(self) -> str:
        return "\n".join(f"----- {host}:\n{child.output()}" for host, child in self.launchers.items())

    @cached_property
    def recording(self):
        """The ground recording, loaded once for the tests that read it."""
        (path,) = self.run_dirs["ground"].glob("*.mcap")
        return load_run(path)


@pytest.fixture(scope="module")
def deployed(network, tmp_path_factory) -> ThreeHostRun:
    """Provision the keys, start flight, actuators and ground, cut the links of PARTITIONS on the
    flight host's view of the sequence, and wait for the ground launcher to end its deployment;
    flight and actuators keep their nodes up (until the module ends)."""
    root = tmp_path_factory.mktemp("three_hosts")
    config = system_config(root, {"launcher": {"hosts": THREE_HOSTS}})
    assert main(["provision", str(config), "--out", str(root / "keys")]) == 0
    env = ros_env(next_domain_id())
    watcher = start_watcher(network, env, root, RUN_TIMEOUT_S + 60)
    partitions = Partitions(PARTITIONS)
    started = time.monotonic()
    launchers, run_dirs = launch_hosts(network, config, root / "keys", root, env, HOSTS)
    ground = launchers["ground"]
    up_at = None
    try:
        while ground.poll() is None and time.monotonic() - started < RUN_TIMEOUT_S:
            if up_at is None and READY in ground.output():
                up_at = time.monotonic()
            partitions.drive(network, watcher)
            time.sleep(0.02)
    finally:
        partitions.restore_all(network)
    run = ThreeHostRun(config, root / "keys", run_dirs, launchers, ground.poll(),
                       (up_at or float("nan")) - started, watcher, partitions)
    print(f"\nbring-up across three hosts: {run.bringup_s:.1f} s from the first host's start to '{READY}'")
    return run


def test_a_default_deployment_across_three_hosts_completes(deployed):
    """It completes through both partitions (the tests below say what each did)."""
    assert deployed.ground_exit == 0, deployed.outputs()
    assert [cut.host for cut in deployed.partitions.cuts] == [host for host, *_ in PARTITIONS], deployed.outputs()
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
    record = deployed.recording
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


def test_the_actuators_host_cut_off_in_release_1_holds_fires_nothing_and_goes_on_once_heard_again(deployed):
    """Cut once set 1 is released, while it snaps: the monitor hears no measurement and the
    sequencer holds, naming it, fires nothing, goes on by itself once the monitor has been OK again
    for liveness_resume_after_s, and completes (set 2 after the cut)."""
    assert deployed.ground_exit == 0, deployed.outputs()
    cut, watcher = deployed.partitions.cut("actuators"), deployed.watcher
    journal = journal_records(deployed.run_dirs["flight"])
    actuators = actuator_log(deployed.run_dirs["actuators"])
    # Nothing fired while it was cut off: not on the wire the flight host saw, not in the journal,
    # not in the actuators' own logs; every hairpin fired once, set 1 before the cut, set 2 after it.
    inside = fires_inside(cut, watcher, journal, actuators)
    assert not any(inside.values()), (str(cut), inside)  # set 1's FIREs were all answered before
    wire = watcher.fires()
    assert sorted(r["actuator_id"] for r in wire) == ALL_ACTUATORS, wire
    assert all((r["t"] < cut.t) == (r["actuator_id"] in ALL_ACTUATORS[:4]) for r in wire), (str(cut), wire)
    taken = [c for c in actuators if c["to"] == "FIRING"]
    assert sorted(c["actuator"] for c in taken) == ALL_ACTUATORS, actuators
    assert all((c["wall"] < cut.wall) == (c["actuator"] in ALL_ACTUATORS[:4]) for c in taken), (str(cut), taken)
    # The hold: in release 1, after the cut and before the link came back, for the lost link.
    holds = [e for e in watcher.events("HOLD") if e["stamp"] > cut.wall]
    assert holds and holds[0]["step_id"] == "release_set1" and holds[0]["stamp"] < cut.restored_wall, holds
    assert any(word in holds[0]["detail"] for word in LINK_LOST), holds[0]
    # It went on by itself after the link was back, and release 1 settled after that.
    resumed = [e for e in watcher.events("RESUMED") if e["stamp"] > holds[0]["stamp"]]
    assert resumed and "resumed by itself" in resumed[0]["detail"] and resumed[0]["stamp"] > cut.restored_wall, resumed
    assert len(resumed) >= len(holds), (holds, resumed)  # every hold ended by itself
    settled = [e for e in watcher.events("SETTLED") if e["step_id"] == "release_set1"]
    assert settled and settled[0]["stamp"] >= resumed[0]["stamp"], settled
    assert not watcher.events("ABORTED")
    stale = [e for e in watcher.events("MONITOR_STALE") if e["stamp"] > cut.wall]
    print(f"\nactuators cut {cut.restored - cut.t:.2f} s: monitor STALE {stale[0]['stamp'] - cut.wall:.2f} s, "
          f"HOLD {holds[0]['stamp'] - cut.wall:.2f} s after the cut ({holds[0]['detail']}); resumed by itself "
          f"{resumed[0]['stamp'] - cut.restored_wall:.2f} s after the restore" if stale else "")


def _steady_topics_of(config, host: str) -> list[str]:
    """The steady topics the ground recorder cannot hear with `host` cut off: all of them for
    ground itself, else those published by a node of `host`."""
    executables = {spec.executable for spec in config.host(host).nodes}
    return [name for name in analysis.STEADY_TOPICS
            if host == "ground" or executables & set(next(t for t in topics.TOPICS if t.name == name).publishers)]


def test_the_ground_host_cut_off_mid_deployment_the_flight_side_goes_on_and_the_ground_then_sees_all(deployed):
    """Cut from the start of release 2 for 4 s: the flight side fires set 2, tensions and completes
    alone; once the link is back the ground launcher hears the sequencer again, shows the true
    state and ends DEPLOYED; the recording has every event the flight host saw and every command
    the journal holds, and its gaps (what volatile topics lost) are named, in both cuts' windows."""
    assert deployed.ground_exit == 0, deployed.outputs()
    cut, watcher = deployed.partitions.cut("ground"), deployed.watcher
    alone = [e for e in watcher.events() if cut.holds_wall(e["stamp"])]
    assert {"FIRE_SENT", "SET_RELEASED", "SETTLED"} <= {e["code"] for e in alone}, alone
    assert not [e for e in alone if e["code"] in ("HOLD", "ABORTED")], alone
    ground = deployed.launchers["ground"].output()
    silent = re.search(r"sequencer not heard for \d+\.\d s", ground)
    again = re.search(r"sequencer heard again after (\d+\.\d) s", ground)
    shown_to = 0.05  # the launcher shows the silence to 0.1 s
    assert silent and again and float(again[1]) >= cut.restored - cut.t - shown_to, ground
    assert "FIRE commands seen: 8" in ground  # the launcher's count of FIRE_SENT events: none missed

    record = deployed.recording
    origin = record.origin_ns * 1e-9  # a recording time + origin: the ground's system clock
    recorded = {(stamp_s(m.header.stamp), m.code, m.actuator_id, m.detail) for _, m in record.on(
        topics.SEQUENCE_EVENTS.name)}
    missed = [e for e in watcher.events() if (e["stamp"], e["code"], e["actuator_id"], e["detail"]) not in recorded]
    assert not missed, missed
    commands = {m.command_id for _, m in record.on(topics.RELEASE_COMMAND.name) + record.on(topics.COIL_COMMAND.name)}
    journaled = {r["command_id"] for r in journal_records(deployed.run_dirs["flight"]) if r["type"].endswith("_SENT")}
    assert journaled <= commands, sorted(journaled - commands)
    gaps = analysis.silences(record)
    config = load_launch_config(deployed.config)
    for each in deployed.partitions.cuts:
        named = {gap.topic for gap in gaps
                 if gap.start + origin <= each.wall + IN_FLIGHT_S and gap.end + origin >= each.restored_wall}
        assert set(_steady_topics_of(config, each.host)) <= named, (str(each), gaps)
    after = [t + origin for t, _ in record.on(topics.SEQUENCE_STATE.name) if t + origin > cut.restored_wall]
    print(f"\nground cut {cut.restored - cut.t:.2f} s: the recorder heard the sequencer again "
          f"{after[0] - cut.restored_wall:.2f} s after the restore; launcher: '{again[0][:60]}...'; gaps named: "
          + "; ".join(f"{g.topic} {g.start:.1f}-{g.end:.1f} s" for g in gaps))
