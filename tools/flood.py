"""What flood of refusable input a default deployment survives: `deploy-ros launch` (every node its
own process) while another process (`python -m deploy_ros.soak.flood`) floods topics with forgeries.

    .venv/bin/python tools/flood.py [--topics all status measured ...] [--rates 2400 1000] [--seconds 5]
                                    [--from-extension 0.9] [--baseline] [--tree TREE] [--json] [CONFIG]

The flood begins when the coil reports --from-extension (0.9 of the default uncoil is about 2.5 s
before its end, so a 5 s flood covers the end of the uncoil and the first release) and lasts
--seconds; with "all" its rate is spread over every input topic, round robin. Per run: whether
the deployment completed, its wall time and reason, every HOLD and RESUMED (the sequencer may hold
while its inputs are drowned, and goes on by itself once it hears everything again), the genuine
FIRE commands seen (8: every hairpin once) and the rate the flooder reached. --tree runs the
deployment of another source tree (e.g. a worktree of an older main; the flooder is this tree's).
DDS stays on loopback.
Speed figures, not assertions: compare runs of one session.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

TOPICS = {"status": "/deploy/actuator_status", "measured": "/deploy/measured_configuration",
          "divergence": "/deploy/divergence", "ack": "/deploy/actuator_ack", "coil_state": "/deploy/coil_state",
          "expected": "/deploy/expected_configuration", "state": "/deploy/sequence_state",
          "release_command": "/deploy/release_command", "coil_command": "/deploy/coil_command"}
LOCALHOST = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def one_run(config: list[str], topic: str | None, rate: float, seconds: float, from_extension: float,
            tree: Path | None = None) -> dict:
    """One deployment, flooded on `topic` ("all": every input topic; None: not flooded)."""
    import rclpy
    from deploy_ros_msgs.msg import ReleaseCommand, SequenceEvent

    from deploy_ros.model import topics
    from deploy_ros.nodes.qos import topic_qos
    from deploy_ros.soak.audit import FORGED_COMMAND_ID

    env = {**os.environ, **LOCALHOST}
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("flood_observer", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    events, fires = [], []
    node.create_subscription(SequenceEvent, topics.SEQUENCE_EVENTS.name, lambda m: events.append((m.code, m.detail)),
                             topic_qos(topics.SEQUENCE_EVENTS))
    node.create_subscription(ReleaseCommand, topics.RELEASE_COMMAND.name,
                             lambda m: fires.append(m.actuator_id) if m.action == ReleaseCommand.FIRE
                             and m.command_id < FORGED_COMMAND_ID else None, topic_qos(topics.RELEASE_COMMAND))
    flooder = None
    if topic is not None:
        names = list(TOPICS.values()) if topic == "all" else [TOPICS[topic]]
        flooder = subprocess.Popen([sys.executable, "-m", "deploy_ros.soak.flood", "--topics", *names, "--rate",
                                    str(rate), "--seconds", str(seconds), "--from-extension", str(from_extension)],
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    started = time.monotonic()
    run_dir = Path(tempfile.mkdtemp(prefix="flood-"))
    launcher = subprocess.Popen([sys.executable, "-m", "deploy_ros.cli.main", "launch", *config, "--run-dir",
                                 str(run_dir)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env={**env, "PYTHONPATH": str(tree)} if tree else env, cwd=tree)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(launcher.stdout), daemon=True)
    reader.start()
    while launcher.poll() is None:
        executor.spin_once(timeout_sec=0.05)
    reader.join(10)
    flood_output = ""
    if flooder is not None:
        flooder.terminate()
        flood_output = flooder.communicate(timeout=10)[0]
    node.destroy_node()
    context.try_shutdown()
    output = "".join(lines)
    sent = re.search(r"flood ended: (\d+) sent in ([\d.]+) s \((\d+)/s\)", flood_output)
    reason = next((line.strip().removeprefix("reason: ") for line in lines if line.strip().startswith("reason:")), "")
    return {"topic": topic, "rate": rate, "sent_hz": int(sent.group(3)) if sent else 0,
            "exit_code": launcher.returncode, "deployed": "DEPLOYED in" in output and "NOT DEPLOYED" not in output,
            "wall_s": round(time.monotonic() - started, 1), "reason": reason,
            "holds": [detail for code, detail in events if code == "HOLD"],
            "resumed": [detail for code, detail in events if code == "RESUMED"],
            "fires": len(fires), "fired_once": len(fires) == len(set(fires)), "run_dir": str(run_dir)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", help="launch config (default: deploy-ros launch's)")
    parser.add_argument("--topics", nargs="+", choices=["all", *sorted(TOPICS)], default=["all", "status", "measured"])
    parser.add_argument("--rates", type=float, nargs="+", default=[2400.0, 1000.0], help="forgeries per second")
    parser.add_argument("--seconds", type=float, default=5.0, help="how long each flood lasts (default 5 s)")
    parser.add_argument("--from-extension", type=float, default=0.9,
                        help="coil extension at which the flood begins (default 0.9)")
    parser.add_argument("--baseline", action="store_true", help="one run without a flood first")
    parser.add_argument("--tree", type=Path, help="the deployment of another source tree")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    os.environ.update(LOCALHOST)
    config = [args.config] if args.config else []
    cases = ([(None, 0.0)] if args.baseline else []) + [(t, r) for t in args.topics for r in args.rates]
    runs = [one_run(config, topic, rate, args.seconds, args.from_extension, args.tree and args.tree.resolve())
            for topic, rate in cases]
    if args.json:
        print(json.dumps(runs, indent=2))
        return 0
    for run in runs:
        print(f"{run['topic'] or '(none)':<16} {run['rate']:6.0f}/s sent {run['sent_hz']:6d}/s  "
              f"deployed {str(run['deployed']):<5} {run['wall_s']:5.1f} s  holds {len(run['holds'])} "
              f"resumed {len(run['resumed'])}  FIREs {run['fires']}{'' if run['fired_once'] else ' (TWICE)'}  "
              f"{run['reason'][:100]}")
        for hold in run["holds"]:
            print(f"    HOLD: {hold[:150]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
