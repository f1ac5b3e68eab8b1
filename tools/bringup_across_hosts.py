"""Bring-up across three hosts against the single-host run, both measured in one run of this tool:
the time from the start of `deploy-ros launch` (of the first host, across hosts) until the launcher
that runs the deployment prints "every node is up" (the lifecycle manager ACTIVE, so every node
configured and activated, the sequencer READY, every actuator, the coil and a monitor verdict
heard, the recorder subscribed: what it waits for before its goal).

    .venv/bin/python tools/bringup_across_hosts.py [--runs 3] [--domain 150] [--json]    (as root)

Single host: `deploy-ros launch` of test/system_harness.py's system configuration, DDS on loopback.
Three hosts: the same configuration with launcher.hosts = THREE_HOSTS, each host a network namespace
of test/host_network.py, the three launchers started together as test_system_hosts.py starts them
(`--host`, the keys of `deploy-ros provision`, LOCALHOST with the other hosts as static peers).
Each run is stopped with SIGINT once ready, and the two setups alternate so that the machine's
other load falls on both alike. Prints per setup the median and range of the runs, and the ratio
of the medians.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))

from host_network import HostNetwork, missing_capability  # noqa: E402
from system_harness import DEPLOY_ROS, THREE_HOSTS, system_config  # noqa: E402

READY = "every node is up"
TIMEOUT_S = 120.0


def _until_ready(children: list, operator) -> float:
    """Seconds until `operator` prints READY (children started just before); stops them all."""
    started = time.monotonic()
    try:
        while READY not in operator.output():
            if operator.poll() is not None or time.monotonic() - started > TIMEOUT_S:
                raise RuntimeError(f"not ready (exit {operator.poll()}):\n{operator.output()}")
            time.sleep(0.02)
        return time.monotonic() - started
    finally:
        for child in children:
            child.signal_group(signal.SIGINT)
        for child in children:
            try:
                child.wait(20.0)
            except subprocess.TimeoutExpired:
                child.stop()


def single_host(work: Path, env: dict) -> float:
    from conftest import Child

    config = system_config(work)
    launcher = Child.start("single", [str(DEPLOY_ROS), "launch", str(config), "--run-dir", str(work / "run")],
                           env, work / "single.log")
    return _until_ready([launcher], launcher)


def three_hosts(work: Path, env: dict) -> float:
    from deploy_ros.cli.main import main

    config = system_config(work, {"launcher": {"hosts": THREE_HOSTS}})
    with open(os.devnull, "w") as quiet:
        saved, sys.stdout = sys.stdout, quiet
        try:
            assert main(["provision", str(config), "--out", str(work / "keys")]) == 0
        finally:
            sys.stdout = saved
    network = HostNetwork(THREE_HOSTS)
    try:
        network.open()
        launchers = [network.start(host, [DEPLOY_ROS, "launch", config, "--host", host, "--keys",
                                          work / "keys" / host / "keys", "--run-dir", work / host,
                                          "--static-peers", ",".join(network.peers(host))], env, work)
                     for host in THREE_HOSTS]
        return _until_ready(launchers, launchers[-1])
    finally:
        network.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--domain", type=int, default=150, help="ROS_DOMAIN_ID of the runs")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if missing_capability():
        print(f"needs network namespaces: {missing_capability()}", file=sys.stderr)
        return 2
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    times = {"single host": [], "three hosts": []}
    for _ in range(args.runs):
        for name, measure in (("single host", single_host), ("three hosts", three_hosts)):
            times[name].append(measure(Path(tempfile.mkdtemp(prefix="bringup-")), env))
    medians = {name: statistics.median(values) for name, values in times.items()}
    if args.json:
        print(json.dumps({"runs_s": times, "median_s": medians,
                          "ratio": medians["three hosts"] / medians["single host"]}))
        return 0
    for name, values in times.items():
        print(f"{name:12s} median {medians[name]:5.1f} s, range {min(values):5.1f}..{max(values):5.1f} s "
              f"over {len(values)} runs")
    print(f"three hosts / single host: {medians['three hosts'] / medians['single host']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
