"""CPU seconds each process of a whole deployment uses, against its floor measured in the same run:
`deploy-ros launch` run as a user runs it, and beside it a bare node for each of its processes.

    .venv/bin/python tools/deployment_cpu.py [--runs 3] [--json] [--baseline TREE] [CONFIG]

A bare node has the subscriptions and publishers the topic table (deploy_ros.model.topics) gives
its node, the same QoS, the timers of its node at the rates of the launch config (the predictor's
paced loop too), and is spun as the node's main() spins it (that tree's run_node, with whatever
executor the node's main passes: the bare class is swapped in for the node's); it is a lifecycle
node, so it has the same lifecycle services, and does no work: its callbacks do nothing, it
publishes nothing. It runs through the same deployment, so it takes the same traffic. The
launcher's bare node takes the launcher's subscriptions, spun as its client spins them. Services
and clients are not in a bare node.

Every process's user + system time is read from /proc/<pid>/stat every 0.2 s. The reading when
the launcher says "every node is up" ends start-up (imports, DDS discovery, files, tables);
`cpu_s` is what a process used after it, to its end (a node idles at the end, so at most a few ms
are missed), `floor_cpu_s` what its bare node used over the same span, `ratio` their quotient
(median of the runs' ratios). Flight nodes: sequencer, predictor, monitor, lifecycle manager,
hairpin actuators, coil mechanism. `--baseline TREE` runs another source tree (e.g. a worktree of
an older main; same interface package) alternately with this one, each run with its own floors:
the JSON is this tree's figures, with the baseline's under "baseline". DDS stays on loopback.

    {"processes": {name: {"cpu_s", "startup_cpu_s", "floor_cpu_s", "ratio"}},
     "flight_total_cpu_s", "flight_total_floor_cpu_s", "flight_total_ratio", "runs", "wall_s", "exit_codes"}
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

READY = "every node is up"
"""What the launcher prints once every node answers: the end of start-up."""
FLIGHT = ("sequencer", "predictor", "monitor", "hairpin_actuator", "coil_mechanism", "lifecycle_manager")
"""Executables of the nodes that fly (not the mock plant, not the recorder, not the launcher)."""
LAUNCHER = "launcher"
TICKS = os.sysconf("SC_CLK_TCK")
TREE = Path(__file__).resolve().parent.parent
TIMERS = {
    "sequencer": (("tick_rate_hz", 20.0), ("state_rate_hz", 2.0)),
    "monitor": (("rate_hz", 10.0), ("diagnostics_rate_hz", 1.0)),
    "hairpin_actuator": (("tick_rate_hz", 50.0), ("status_rate_hz", 2.0)),
    "coil_mechanism": (("rate_hz", 20.0),),
    "structure_simulator": (("rate_hz", 50.0),),
    "lifecycle_manager": (("check_period_s", 1.0), ("retry_period_s", 2.0)),
    "recorder": (("wake_period_s", 0.2),),
}
"""Each node's timers: the launch config parameter of its rate (Hz) or period (s), and its default."""
PACED = {"predictor": ("rate_hz", 50.0)}
"""Nodes whose stream runs on a paced loop (deploy_ros.nodes.pacing) at a configured rate."""
LAUNCHER_SPIN_S = 0.05
"""The launcher spins its client's executor once per this (DeploymentSession.spin)."""


def cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a live process, None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return (int(fields[11]) + int(fields[12])) / TICKS


# ---------------------------------------------------------------- the bare nodes


def bare_periods(config: dict, name: str, executable: str) -> tuple[list[float], float]:
    """(timer periods s, paced loop rate Hz or 0) of node `name` under the launch config."""
    parameters = (config.get(name) or {}).get("ros__parameters") or {}
    periods = []
    for parameter, default in TIMERS.get(executable, ()):
        setting = float(parameters.get(parameter, default))
        periods.append(setting if parameter.endswith("_s") else 1.0 / setting)
    paced = PACED.get(executable)
    return periods, (float(parameters.get(paced[0], paced[1])) if paced else 0.0)


def run_bare(executable: str, name: str, periods: list[float], paced_hz: float) -> None:
    """Run one bare node (in a process of its own, the tree under test on PYTHONPATH) until SIGTERM."""
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.lifecycle import Node as LifecycleNode

    from deploy_ros.model import topics
    from deploy_ros.nodes.qos import topic_qos

    def message_class(type_name: str):
        package, kind, message = type_name.split("/")
        return getattr(importlib.import_module(f"{package}.{kind}"), message)

    recorded = ("/rosout",) if executable == "recorder" else ()

    class BareNode(LifecycleNode):
        def __init__(self):
            super().__init__(name)
            for topic in topics.TOPICS:
                if executable in topic.subscribers:
                    self.create_subscription(message_class(topic.type), topic.name, lambda raw: None,
                                             topic_qos(topic), raw=True)
                if executable in topic.publishers:
                    self.create_publisher(message_class(topic.type), topic.name, topic_qos(topic))
            if recorded:
                from rcl_interfaces.msg import Log
                self.create_subscription(Log, "/rosout", lambda raw: None, 100, raw=True)
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            for period in periods:
                self.create_timer(period, lambda: None, clock=steady)
            if paced_hz:
                from deploy_ros.nodes.pacing import PacedLoop
                self.loop = PacedLoop(self, paced_hz, lambda: None)

    if executable == LAUNCHER:
        rclpy.init()
        node = BareNode()
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        try:
            while rclpy.ok():
                executor.spin_once(timeout_sec=LAUNCHER_SPIN_S)
        except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
            pass
        return
    module = importlib.import_module(f"deploy_ros.nodes.{executable}")
    run_node = module.run_node
    module.run_node = lambda node_class, args=None, **spin_options: run_node(BareNode, args, **spin_options)
    module.main()


def start_bare(tree: Path, env: dict, config: dict, name: str, executable: str) -> subprocess.Popen:
    periods, paced_hz = bare_periods(config, name, executable)
    command = [sys.executable, str(Path(__file__).resolve()), "--bare", executable, "--bare-name", f"floor_{name}",
               "--bare-periods", ",".join(f"{p:.6g}" for p in periods), "--bare-paced-hz", str(paced_hz)]
    return subprocess.Popen(command, env=env, cwd=tree, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


# ---------------------------------------------------------------- one deployment


def launch_nodes(config: dict) -> list[tuple[str, str]]:
    """(name, executable) of every node the launch config starts."""
    launcher = (config.get(LAUNCHER) or {}).get("ros__parameters") or {}
    entries = launcher.get("nodes", [])
    return [(entry.partition("=")[0].strip(), (entry.partition("=")[2] or entry).strip()) for entry in entries]


def one_run(tree: Path, config_path: Path) -> dict:
    """One deployment of `tree` with its bare nodes: per process (executable, CPU s after start-up,
    CPU s of start-up, floor CPU s), wall time and exit code."""
    from deploy_ros.launcher.processes import read_process_table

    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "PYTHONPATH": str(tree)}
    config = yaml.safe_load(config_path.read_text())
    nodes = launch_nodes(config) + [(LAUNCHER, LAUNCHER)]
    bare = {name: start_bare(tree, env, config, name, executable) for name, executable in nodes}
    time.sleep(3.0)  # the bare nodes up before the deployment's nodes
    started = time.monotonic()
    run_dir = Path(tempfile.mkdtemp(prefix="deployment-cpu-"))
    launcher = subprocess.Popen([sys.executable, "-m", "deploy_ros.cli.main", "launch", str(config_path),
                                 "--run-dir", str(run_dir)], cwd=tree, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, env=env)
    executables = dict(nodes)
    pids = {LAUNCHER: launcher.pid}
    last: dict[str, float] = {}
    at_ready: dict[str, float] = {}
    floor_at_ready: dict[str, float] = {}

    def note_nodes():
        pids.update({name: entry.pid for name, entry in read_process_table(run_dir).items()})

    def read_output():
        for line in launcher.stdout:
            if READY in line and not at_ready:
                note_nodes()
                floor_at_ready.update({name: cpu_s(process.pid) or 0.0 for name, process in bare.items()})
                at_ready.update({name: cpu_s(pid) or 0.0 for name, pid in list(pids.items())})

    reader = threading.Thread(target=read_output, daemon=True)
    reader.start()
    while launcher.poll() is None:
        note_nodes()
        for name, pid in list(pids.items()):
            value = cpu_s(pid)
            if value is not None:
                last[name] = value
        time.sleep(0.2)
    floor_end = {name: cpu_s(process.pid) or 0.0 for name, process in bare.items()}
    reader.join(5)
    for process in bare.values():
        os.killpg(process.pid, 15)
    for process in bare.values():
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, 9)
    processes = {}
    for name in pids:
        startup = at_ready.get(name, 0.0)
        processes[name] = {"executable": executables.get(name, LAUNCHER), "startup_cpu_s": startup,
                           "cpu_s": last.get(name, 0.0) - startup,
                           "floor_cpu_s": floor_end.get(name, 0.0) - floor_at_ready.get(name, 0.0)}
    return {"processes": processes, "wall_s": time.monotonic() - started, "exit_code": launcher.returncode,
            "ready": bool(at_ready)}


def summarize(runs: list[dict]) -> dict:
    """Per process the median CPU s, start-up and floor over the runs and the median of the runs'
    ratios; the flight nodes' totals likewise."""
    names = sorted({name for run in runs for name in run["processes"]})

    def median(values):
        return round(statistics.median(values), 3)

    processes = {}
    for name in names:
        rows = [run["processes"][name] for run in runs if name in run["processes"]]
        processes[name] = {key: median([row[key] for row in rows]) for key in ("cpu_s", "startup_cpu_s", "floor_cpu_s")}
        processes[name]["ratio"] = median([row["cpu_s"] / row["floor_cpu_s"] for row in rows if row["floor_cpu_s"] > 0]
                                          or [float("nan")])
    flight = [[row for row in run["processes"].values() if row["executable"] in FLIGHT] for run in runs]
    totals = [(sum(row["cpu_s"] for row in rows), sum(row["floor_cpu_s"] for row in rows)) for rows in flight]
    return {"processes": processes,
            "flight_total_cpu_s": median([cpu for cpu, _ in totals]),
            "flight_total_floor_cpu_s": median([floor for _, floor in totals]),
            "flight_total_ratio": median([cpu / floor for cpu, floor in totals if floor > 0] or [float("nan")]),
            "runs": len(runs), "wall_s": median([run["wall_s"] for run in runs]),
            "exit_codes": [run["exit_code"] for run in runs]}


def print_table(title: str, result: dict) -> None:
    print(f"{title}: {result['runs']} deployments, exit codes {result['exit_codes']}, wall {result['wall_s']:.1f} s")
    print(f"  {'process':<22} {'CPU s':>7} {'start-up':>9} {'floor':>7} {'ratio':>6}")
    for name, row in result["processes"].items():
        print(f"  {name:<22} {row['cpu_s']:7.2f} {row['startup_cpu_s']:9.2f} {row['floor_cpu_s']:7.2f} "
              f"{row['ratio']:6.2f}")
    print(f"  {'flight nodes':<22} {result['flight_total_cpu_s']:7.2f} {'':>9} {result['flight_total_floor_cpu_s']:7.2f} "
          f"{result['flight_total_ratio']:6.2f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", help="launch config (default: each tree's config/deploy_ros.yaml)")
    parser.add_argument("--runs", type=int, default=3, help="deployments to measure per tree (default 3)")
    parser.add_argument("--baseline", type=Path, help="another source tree, run alternately with this one")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--bare", help=argparse.SUPPRESS)
    parser.add_argument("--bare-name", help=argparse.SUPPRESS)
    parser.add_argument("--bare-periods", default="", help=argparse.SUPPRESS)
    parser.add_argument("--bare-paced-hz", type=float, default=0.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.bare:
        run_bare(args.bare, args.bare_name, [float(p) for p in args.bare_periods.split(",") if p], args.bare_paced_hz)
        return 0
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    trees = {"current": TREE} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    for name, tree in trees.items():
        if not (tree / "deploy_ros" / "nodes").is_dir():
            parser.error(f"--baseline {tree}: not a deploy_ros source tree")
    runs = {name: [] for name in trees}
    for _ in range(args.runs):
        for name, tree in trees.items():
            config = Path(args.config).resolve() if args.config else tree / "config" / "deploy_ros.yaml"
            runs[name].append(one_run(tree, config))
    results = {name: summarize(tree_runs) for name, tree_runs in runs.items()}
    output = dict(results["current"], **({"baseline": results["baseline"]} if "baseline" in results else {}))
    if args.json:
        print(json.dumps(output, indent=2))
        return 0
    for name, result in results.items():
        print_table(f"{name} ({trees[name]})", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
