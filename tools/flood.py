"""What flood of bad input the nodes survive: a default deployment (`deploy-ros launch`, every node
its own process) while another process floods one topic with forged messages at a set rate.

    .venv/bin/python tools/flood.py [--rates 500 2000 0] [--topics status measured] [--json]

A forged message here is the worst case for the receivers: well-formed up to a signature that
has the right length and place, a fresh stamp and counter, and (on /deploy/actuator_status) a real
actuator id, so every one costs a full Ed25519 verification before it is refused. Rate 0 = as fast
as the flooder can publish. Per run: whether the deployment still completed with no WARN or FATAL
verdict and no HOLD, the deployment's wall time, and the rates the sequencer's state and the
monitor's verdicts kept during the flood (their nominal 2 Hz and 10 Hz), read by the flooder
itself. DDS stays on loopback. Speed figures, not assertions: compare runs of one session.
"""
from __future__ import annotations

import argparse
import json
import os
import secrets
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

DEPLOY_ROS = Path(sys.executable).with_name("deploy-ros")
TOPICS = {"status": "/deploy/actuator_status", "measured": "/deploy/measured_configuration",
          "divergence": "/deploy/divergence"}
LOCALHOST = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def forged(topic: str, stamp_ns: int, counter: int) -> bytes:
    """A message that passes every check before the signature: encapsulation, stamp, the sender
    (an actuator id on the status topic), 8-aligned counter, a 64-byte tag that is not a signature."""
    sec, nanosec = divmod(stamp_ns, 10**9)
    body = b"\x00\x01\x00\x00" + struct.pack("<iI", sec, nanosec)
    if topic == TOPICS["status"]:
        name = b"set1_arm0\x00"
        body += struct.pack("<I", len(name)) + name
    body += bytes(-(len(body) - 4) % 8 + 8 * 8)  # fields the receiver never reaches
    body += struct.pack("<Q", counter)
    return body + struct.pack("<I", 64) + secrets.token_bytes(64)


def flood(topic: str, rate: float, stop: threading.Event, out: dict) -> None:
    """Publish forged messages on `topic` at `rate` (0 = flat out) until `stop`; count what the
    sequencer's state and the monitor's verdict topics delivered meanwhile."""
    import rclpy
    from deploy_ros_msgs.msg import ActuatorStatus, DivergenceReport, SequenceState, StructureConfiguration
    from rclpy.executors import SingleThreadedExecutor

    from deploy_ros.model import topics
    from deploy_ros.nodes.qos import topic_qos

    types = {TOPICS["status"]: ActuatorStatus, TOPICS["measured"]: StructureConfiguration,
             TOPICS["divergence"]: DivergenceReport}
    by_name = {t.name: t for t in topics.TOPICS}
    rclpy.init()
    node = rclpy.create_node("flooder")
    counts = {"states": 0, "verdicts": 0}
    node.create_subscription(SequenceState, topics.SEQUENCE_STATE.name,
                             lambda m: counts.__setitem__("states", counts["states"] + 1),
                             topic_qos(topics.SEQUENCE_STATE), raw=True)
    node.create_subscription(DivergenceReport, topics.DIVERGENCE.name,
                             lambda m: counts.__setitem__("verdicts", counts["verdicts"] + 1),
                             topic_qos(topics.DIVERGENCE), raw=True)
    publisher = node.create_publisher(types[topic], topic, topic_qos(by_name[topic]))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    started, sent = time.monotonic(), 0
    while not stop.is_set():
        now = time.monotonic()
        if rate == 0 or sent < (now - started) * rate:
            publisher.publish(forged(topic, time.time_ns(), time.time_ns()))
            sent += 1
        else:
            executor.spin_once(timeout_sec=min(0.01, 1.0 / rate))
            continue
        if sent % 50 == 0:
            executor.spin_once(timeout_sec=0)
    elapsed = time.monotonic() - started
    out.update(sent=sent, flood_s=elapsed, rate_hz=sent / elapsed, state_hz=counts["states"] / elapsed,
               verdict_hz=counts["verdicts"] / elapsed)
    node.destroy_node()
    rclpy.try_shutdown()


def one_run(topic: str | None, rate: float) -> dict:
    """One deployment, flooded on `topic` (None: not flooded) from the first progress line to the end."""
    env = {**os.environ, **LOCALHOST}
    started = time.monotonic()
    launcher = subprocess.Popen([str(DEPLOY_ROS), "launch"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True, env=env)
    stop, figures, lines, flooder = threading.Event(), {}, [], None
    for line in launcher.stdout:
        lines.append(line)
        if "every node is up" in line and topic is not None and flooder is None:
            flooder = threading.Thread(target=flood, args=(topic, rate, stop, figures), daemon=True)
            flooder.start()
    launcher.wait()
    stop.set()
    if flooder is not None:
        flooder.join(30)
    output = "".join(lines)
    reason = next((line.strip().removeprefix("reason: ") for line in lines if line.strip().startswith("reason:")), "")
    return {"topic": topic, "rate": rate, "exit_code": launcher.returncode, "wall_s": time.monotonic() - started,
            "reason": reason,
            "deployed": "DEPLOYED in" in output and "NOT DEPLOYED" not in output,
            "worst_ok": "worst level OK" in output, "held": " HOLD " in output, **figures}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[500.0, 2000.0, 0.0],
                        help="messages per second (0 = as fast as possible)")
    parser.add_argument("--topics", nargs="+", choices=sorted(TOPICS), default=["status", "measured"])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    os.environ.update(LOCALHOST)
    runs = [one_run(None, 0.0)] + [one_run(TOPICS[name], rate) for name in args.topics for rate in args.rates]
    if args.json:
        print(json.dumps(runs, indent=2))
        return 0
    print(f"{'flooded topic':<32} {'asked':>7} {'sent/s':>8} {'deployed':>9} {'no WARN/FATAL':>14} {'HOLD':>5} "
          f"{'wall s':>7} {'state Hz':>9} {'verdict Hz':>11}")
    for run in runs:
        asked = "-" if run["topic"] is None else ("max" if run["rate"] == 0 else f"{run['rate']:.0f}")
        print(f"{run['topic'] or '(none: baseline)':<32} {asked:>7} {run.get('rate_hz', 0):8.0f} "
              f"{str(run['deployed']):>9} {str(run['worst_ok']):>14} {str(run['held']):>5} {run['wall_s']:7.1f} "
              f"{run.get('state_hz', float('nan')):9.2f} {run.get('verdict_hz', float('nan')):11.2f}"
              + (f"  {run['reason'][:100]}" if run["reason"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
