"""CPU seconds each process of a whole deployment uses: `deploy-ros launch` run as a user runs it,
every node's user + system time read from /proc/<pid>/stat while it runs.

    .venv/bin/python tools/deployment_cpu.py [--runs 3] [--json] [CONFIG]

The run directory's node table (deploy_ros.launcher.processes) gives every node's pid; each is read every
0.2 s, and the last reading before the process ends is its CPU (a node idles at the end, so at
most a few ms are missed). The reading when the launcher says "every node is up" splits it into
start-up (imports, DDS discovery, waiting for the others) and the deployment itself. Prints per process the median and range over the runs, the flight nodes
together (sequencer, predictor, monitor, hairpin actuators, coil mechanism) and the whole system
with the launcher, against the wall time of the deployment. DDS stays on loopback.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from deploy_ros.launcher.processes import read_process_table

DEPLOY_ROS = Path(sys.executable).with_name("deploy-ros")
READY = "every node is up"
"""What the launcher prints once every node answers: the end of start-up."""
FLIGHT = ("sequencer", "predictor", "monitor", "hairpin_actuator", "coil_mechanism")
"""Executables of the nodes that fly (not the mock plant, not the recorder, not the launcher)."""
TICKS = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a live process, None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return (int(fields[11]) + int(fields[12])) / TICKS


def one_run(config: list[str]) -> dict:
    """One deployment: {process name: (executable, CPU s)} in all and at the first progress line
    (start-up), its wall time and exit code."""
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    started = time.monotonic()
    run_dir = Path(tempfile.mkdtemp(prefix="deployment-cpu-"))
    launcher = subprocess.Popen([str(DEPLOY_ROS), "launch", *config, "--run-dir", str(run_dir)],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    pids = {"launcher": ("launcher", launcher.pid)}
    last: dict[str, float] = {}
    startup: dict[str, float] = {}

    def note_nodes():
        pids.update({name: (entry.executable, entry.pid) for name, entry in read_process_table(run_dir).items()})

    def read_output():
        for line in launcher.stdout:
            if READY in line and not startup:
                note_nodes()
                startup.update({name: cpu_s(pid) or 0.0 for name, (_, pid) in list(pids.items())})

    reader = threading.Thread(target=read_output, daemon=True)
    reader.start()
    while launcher.poll() is None:
        note_nodes()
        for name, (_, pid) in list(pids.items()):
            value = cpu_s(pid)
            if value is not None:
                last[name] = value
        time.sleep(0.2)
    reader.join(5)
    return {"processes": {name: (pids[name][0], last.get(name, 0.0)) for name in pids},
            "startup": {name: (pids[name][0], startup.get(name, 0.0)) for name in pids},
            "wall_s": time.monotonic() - started, "exit_code": launcher.returncode}


def summarize(runs: list[dict]) -> dict:
    """Per process, the flight nodes and the whole system: median, min and max CPU s over the runs."""
    names = sorted({name for run in runs for name in run["processes"]})

    def spread(values):
        return {"median": statistics.median(values), "min": min(values), "max": max(values)}

    def figures(part):
        per_process = {name: spread([run[part].get(name, ("", 0.0))[1] for run in runs]) for name in names}
        flight = spread([sum(cpu for exe, cpu in run[part].values() if exe in FLIGHT) for run in runs])
        total = spread([sum(cpu for _, cpu in run[part].values()) for run in runs])
        return {"processes": per_process, "flight_nodes": flight, "total": total}

    return {"runs": len(runs), "exit_codes": [run["exit_code"] for run in runs],
            "wall_s": spread([run["wall_s"] for run in runs]), **figures("processes"), "startup": figures("startup")}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", help="launch config (default: deploy-ros launch's)")
    parser.add_argument("--runs", type=int, default=3, help="deployments to measure (default 3)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    result = summarize([one_run([args.config] if args.config else []) for _ in range(args.runs)])
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{result['runs']} deployments, exit codes {result['exit_codes']}, wall "
          f"{result['wall_s']['median']:.1f} s ({result['wall_s']['min']:.1f}-{result['wall_s']['max']:.1f})")
    startup = result["startup"]
    rows = [(name, figures, startup["processes"][name]) for name, figures in result["processes"].items()]
    rows += [("flight nodes", result["flight_nodes"], startup["flight_nodes"]),
             ("total", result["total"], startup["total"])]
    print(f"  {'process':<22} {'CPU s (range)':>20} {'of which start-up':>20}")
    for name, figures, start in rows:
        print(f"  {name:<22} {figures['median']:6.2f} ({figures['min']:5.2f}-{figures['max']:5.2f})"
              f" {start['median']:8.2f} ({start['min']:4.2f}-{start['max']:4.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
