"""Bring-up and the reactions to partitions and a restart, across three hosts against one host, all
measured in one run of this tool on the deployment of test/system_harness.py's system configuration
with launcher.hosts = THREE_HOSTS:

- three hosts: each host a network namespace of test/host_network.py running its own
  `deploy-ros launch --host` (the keys of `deploy-ros provision`, LOCALHOST discovery with the
  other hosts as static peers), as test_system_hosts.py starts them;
- one host, three launches: the same three `deploy-ros launch --host` side by side on loopback;
- one launch: `deploy-ros launch` without --host, the single-host run (bring-up only).

Measured, with the faults of test_system_hosts.py and test_system_host_faults.py:

0. bring-up: from the start of the first launch until the one that runs the deployment prints
   "every node is up" (the lifecycle manager ACTIVE, the sequencer READY, every actuator, the coil
   and a monitor verdict heard, the recorder subscribed: what it waits for before its goal);
1. the flight sequencer SIGKILLed once set 1 is journaled released and started again with its
   node-table command: its journal restored (the JOURNAL_RESTORED event's stamp, made at
   configure), and RUNNING (activated by the lifecycle manager, READY, the ground launcher's goal
   sent again, the start's checks), after the restart;
2. once set 2 is released, the actuators host cut off for 3 s (three hosts) or the structure
   simulator's measurements stopped for 3 s (one host: `fault_dropout`, what the flight monitor
   sees of the cut): the sequencer's HOLD after the outage began, its RESUMED (by itself) after
   it ended;
3. three hosts only: the ground host cut off for 4 s from the start of the tension step (the
   deployment completes meanwhile): a watcher on the ground host hears the sequencer's state
   again, and its COMPLETE event, after the link is back.

    .venv/bin/python tools/timings_across_hosts.py [--runs 3] [--domain 150] [--json]    (as root)

Times are the sequencer's stamps against the wall clock of the fault (one clock on this machine),
or a watcher's arrival. The setups alternate, so the machine's other load falls on all alike.
Prints per measurement the median and range of each setup and the ratio of the three hosts' median
to each other setup's.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))

from conftest import Child, RosNode, wait_until  # noqa: E402
from host_network import HostNetwork, missing_capability  # noqa: E402
from host_scenario import journal_records, launch_hosts, start_watcher  # noqa: E402
from system_harness import DEPLOY_ROS, THREE_HOSTS, set_parameters, system_config  # noqa: E402

from deploy_ros.launcher.processes import read_process_table, stop_processes  # noqa: E402

SETUPS = ("three hosts", "one host, three launches", "one launch")
WAIT_S = 90.0
OUTAGE_S, GROUND_CUT_S = 3.0, 4.0
READY = "every node is up"
RUNNING = 2  # SequenceState
BRINGUP = "bring-up: every node is up after the first start"


class Loopback:
    """Launches side by side on this machine (loopback, no static peers), started as a HostNetwork
    starts them on its hosts."""

    def __init__(self):
        self.children: list[Child] = []

    def start(self, host: str, argv, env: dict, log_dir: Path, name: str) -> Child:
        self.children.append(Child.start(f"{host} {name}", [str(a) for a in argv], env,
                                         Path(log_dir) / f"{host}-{name}.log"))
        return self.children[-1]

    def peers(self, host: str) -> list[str]:
        return []

    def close(self) -> None:
        """SIGINT first, as HostNetwork.close: a launcher stops its nodes."""
        stop_processes(self.children, ((signal.SIGINT, 15.0), (signal.SIGTERM, 5.0)))


def _first(watcher, predicate, what: str) -> dict:
    return wait_until(lambda: next((r for r in watcher.update() if predicate(r)), None), WAIT_S, what)


def _event(watcher, code: str, after_wall: float, step_id: str | None = None) -> dict:
    return _first(watcher, lambda r: r["topic"] == "/deploy/sequence_events" and r["code"] == code
                  and r["stamp"] > after_wall and step_id in (None, r["step_id"]), f"{code} after {after_wall:.3f}")


def _bringup(started: float, launcher) -> float:
    launcher.wait_for_output(READY, WAIT_S)
    return time.monotonic() - started


def _config(work: Path) -> Path:
    """Every setup's configuration: the three hosts' (a launch without --host starts every node),
    with test_system_host_faults.py's sequencer settings for a restart across hosts."""
    return system_config(work, {"launcher": {"hosts": THREE_HOSTS},
                                "sequencer": {"start_timeout_s": 20.0, "reaction_fatal": "hold"}})


def one_launch(work: Path, env: dict) -> dict[str, float]:
    """The single-host run's bring-up; stopped with SIGINT once up."""
    config, network = _config(work), Loopback()
    try:
        start_watcher(network, env, work, 2 * WAIT_S)
        started = time.monotonic()
        launcher = network.start("one", [DEPLOY_ROS, "launch", config, "--run-dir", work / "run"],
                                 env, work, name="deploy-ros-launch")
        return {BRINGUP: _bringup(started, launcher)}
    finally:
        network.close()


def with_faults(work: Path, env: dict, network) -> dict[str, float]:
    """One deployment on `network` (a HostNetwork, or Loopback for one host) with its faults."""
    from deploy_ros.cli.main import main

    config = _config(work)
    with open(os.devnull, "w") as quiet:  # without the listing of the keys
        saved, sys.stdout = sys.stdout, quiet
        try:
            assert main(["provision", str(config), "--out", str(work / "keys")]) == 0
        finally:
            sys.stdout = saved
    across = isinstance(network, HostNetwork)
    probe = None
    out = {}
    try:
        if across:
            network.open()
        watcher = start_watcher(network, env, work, 4 * WAIT_S)
        ground_watcher = start_watcher(network, env, work, 4 * WAIT_S, host="ground") if across else None
        started = time.monotonic()
        launchers, run_dirs = launch_hosts(network, config, work / "keys", work, env, THREE_HOSTS)
        out[BRINGUP] = _bringup(started, launchers["ground"])
        flight = run_dirs["flight"]
        if not across:  # the outage's parameter service discovered before it is due
            probe = RosNode("timings_across_hosts", int(env["ROS_DOMAIN_ID"]))
            set_parameters(probe, "structure_simulator", {"fault_dropout": False})

        # 1. restart
        wait_until(lambda: (flight / "journal").is_dir() and any(
            r["type"] == "SET_RELEASED" for r in journal_records(flight)), WAIT_S, "set 1 journaled released")
        entry = read_process_table(flight)["sequencer"]
        os.kill(entry.pid, signal.SIGKILL)
        launchers["flight"].wait_for_output(rf"process sequencer \(pid {entry.pid}\) exited", 30)
        restarted = time.time()
        network.start("flight", entry.command, env, work, name="sequencer-again")
        out["restart: journal restored after it"] = _event(watcher, "JOURNAL_RESTORED", restarted)["stamp"] - restarted
        out["restart: RUNNING after it"] = _first(
            watcher, lambda r: r["topic"] == "/deploy/sequence_state" and r["stamp"] > restarted
            and r["state"] == RUNNING, "RUNNING")["stamp"] - restarted

        # 2. outage once set 2 is released
        _event(watcher, "SET_RELEASED", restarted, "release_set2")
        if across:
            network.cut("actuators")
        else:
            set_parameters(probe, "structure_simulator", {"fault_dropout": True})
        began = time.time()
        time.sleep(OUTAGE_S)
        ended = time.time()
        if across:
            network.restore("actuators")
        else:
            set_parameters(probe, "structure_simulator", {"fault_dropout": False})
        out["outage: HOLD after it began"] = _event(watcher, "HOLD", began)["stamp"] - began
        out["outage: RESUMED after it ended"] = _event(watcher, "RESUMED", ended)["stamp"] - ended

        # 3. ground cut at the tension step
        if across:
            _event(watcher, "STEP_STARTED", ended, "tension")
            network.cut("ground")
            time.sleep(GROUND_CUT_S)
            restored = time.monotonic()
            network.restore("ground")
            out["ground cut: state heard again after the restore"] = _first(
                ground_watcher, lambda r: r["topic"] == "/deploy/sequence_state" and r["t"] > restored,
                "a state on the ground")["t"] - restored
            out["ground cut: COMPLETE event there after the restore"] = _first(
                ground_watcher, lambda r: r["topic"] == "/deploy/sequence_events" and r["code"] == "COMPLETE",
                "COMPLETE on the ground")["t"] - restored
        wait_until(lambda: launchers["ground"].poll() is not None, WAIT_S, "the ground launch to end")
        if launchers["ground"].poll() != 0:
            raise RuntimeError(f"not deployed:\n{launchers['ground'].output()}")
        return out
    finally:
        if probe is not None:
            probe.close()
        network.close()


def measure(setup: str, env: dict) -> dict[str, float]:
    work = Path(tempfile.mkdtemp(prefix="timings-across-hosts-"))
    if setup == "one launch":
        return one_launch(work, env)
    return with_faults(work, env, HostNetwork(THREE_HOSTS) if setup == "three hosts" else Loopback())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--domain", type=int, default=150, help="ROS_DOMAIN_ID of the runs")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if missing_capability():
        print(f"needs network namespaces: {missing_capability()}", file=sys.stderr)
        return 2
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # this process's probe
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), PYTHONUNBUFFERED="1")
    results: dict[str, dict[str, list[float]]] = {setup: {} for setup in SETUPS}
    for _ in range(args.runs):
        for setup in SETUPS:
            measured = measure(setup, env)
            print(f"{setup}: " + ", ".join(f"{name} {value:.2f} s" for name, value in measured.items()), file=sys.stderr)
            for name, value in measured.items():
                results[setup].setdefault(name, []).append(value)
    medians = {setup: {name: statistics.median(v) for name, v in values.items()} for setup, values in results.items()}
    if args.json:
        print(json.dumps({"runs_s": results, "median_s": medians}))
        return 0
    for name, across in results["three hosts"].items():
        line = [f"{name}: three hosts {medians['three hosts'][name]:.2f} s ({min(across):.2f}-{max(across):.2f})"]
        for setup in SETUPS[1:]:
            values = results[setup].get(name)
            if values:
                line.append(f"{setup} {medians[setup][name]:.2f} s ({min(values):.2f}-{max(values):.2f}), "
                            f"ratio {medians['three hosts'][name] / medians[setup][name]:.2f}")
        print("; ".join(line))
    return 0


if __name__ == "__main__":
    sys.exit(main())
