"""What the deployments across hosts share (test_system_hosts.py, test_system_host_faults.py):
starting the three hosts' `deploy-ros launch`, a watcher on the flight host (reports_peer.py), links
cut and restored on its signals with their times, and the records a FIRE leaves (on the wire as
the flight host saw it, in the journal, in the actuators' logs) to hold against those times.

Times: `t` is CLOCK_MONOTONIC (one clock for every namespace of the machine), `wall` the system
clock, which the sequencer stamps its messages and journal with and ROS stamps log lines with.
"""
from __future__ import annotations

import json
import math
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from system_harness import DEPLOY_ROS

PEER = Path(__file__).parent / "reports_peer.py"
FIRE = 2  # ReleaseCommand.FIRE
IN_FLIGHT_S = 0.25
"""A message on its way when a link goes down can still be taken this long after: a receiver logs
or stamps it when DDS hands it over, not when it crossed the link."""
LOG_LINE = re.compile(r"^\[(?P<level>\w+)\] \[(?P<wall>\d+\.\d+)\] \[(?P<node>[^\]]+)\]: (?P<text>.*)$")


@dataclass
class Cut:
    """A host's link taken down at `t` (once it was down) and brought up at `restored` (just before)."""

    host: str
    t: float
    wall: float
    restored: float = math.nan
    restored_wall: float = math.nan

    def holds(self, t: float) -> bool:
        """Whether monotonic `t` is inside the time the link was surely down."""
        return self.t < t < self.restored

    def holds_wall(self, wall: float) -> bool:
        return self.wall < wall < self.restored_wall

    def __str__(self) -> str:
        return f"{self.host} cut from {self.wall:.3f} to {self.restored_wall:.3f} ({self.restored - self.t:.2f} s)"


class Watcher:
    """The JSON lines reports_peer.py printed, read as they come."""

    def __init__(self, child):
        self.child = child
        self.lines: list[dict] = []
        self._read = 0

    def update(self) -> list[dict]:
        text = self.child.output()
        complete = text[:text.rfind("\n") + 1]
        for line in complete[self._read:].splitlines():
            if line.startswith("{"):
                self.lines.append(json.loads(line))
        self._read = len(complete)
        return self.lines

    def events(self, code: str | None = None) -> list[dict]:
        return [r for r in self.update() if r["topic"] == "/deploy/sequence_events" and code in (None, r["code"])]

    def fires(self) -> list[dict]:
        return [r for r in self.update() if r["topic"] == "/deploy/release_command" and r["action"] == FIRE]

    def event_seen(self, code: str, step_id: str) -> bool:
        return any(r["step_id"] == step_id for r in self.events(code))


def start_watcher(network, env: dict, log_dir: Path, seconds: float, host: str = "flight") -> Watcher:
    """reports_peer.py on `host`, subscribed (READY) before anything is published."""
    child = network.start(host, [sys.executable, PEER, "--seconds", seconds], env, log_dir, name="reports_peer")
    child.wait_for_output("READY", 30)
    return Watcher(child)


@dataclass
class Partitions:
    """Links to cut while a deployment runs: each (host, event code, step id, seconds) is cut once
    the flight host has seen that event of that step, and restored `seconds` later."""

    plan: list[tuple[str, str, str, float]]
    cuts: list[Cut] = field(default_factory=list)

    def drive(self, network, watcher: Watcher) -> None:
        """Cut or restore what is due now."""
        for cut, (_, _, _, seconds) in zip(self.cuts, self.plan):
            if math.isnan(cut.restored) and time.monotonic() - cut.t >= seconds:
                cut.restored, cut.restored_wall = time.monotonic(), time.time()
                network.restore(cut.host)
        if len(self.cuts) < len(self.plan) and all(not math.isnan(c.restored) for c in self.cuts):
            host, code, step_id, _ = self.plan[len(self.cuts)]
            if watcher.event_seen(code, step_id):
                network.cut(host)
                self.cuts.append(Cut(host, time.monotonic(), time.time()))

    def restore_all(self, network) -> None:
        for cut in self.cuts:
            if math.isnan(cut.restored):
                cut.restored, cut.restored_wall = time.monotonic(), time.time()
                network.restore(cut.host)

    def cut(self, host: str) -> Cut:
        (found,) = [c for c in self.cuts if c.host == host]
        return found


def launch_hosts(network, config: Path, keys: Path, root: Path, env: dict, hosts, name="deploy-ros-launch",
                 run_dirs: dict | None = None) -> tuple[dict, dict]:
    """`deploy-ros launch CONFIG --host H` on each of `hosts`, from its keys, the others as static
    peers (none: all on loopback), run directory root/<host> (or run_dirs[host]); (launchers, run
    directories) by host."""
    launchers, dirs = {}, {}
    for host in hosts:
        dirs[host] = (run_dirs or {}).get(host, root / host)
        peers = network.peers(host)
        launchers[host] = network.start(host, [DEPLOY_ROS, "launch", config, "--host", host,
                                               "--keys", keys / host / "keys", "--run-dir", dirs[host],
                                               *(["--static-peers", ",".join(peers)] if peers else [])],
                                        env, root, name=name)
    return launchers, dirs


def journal_records(run_dir: Path) -> list[dict]:
    """The flight journal's complete records."""
    (journal,) = (run_dir / "journal").glob("*.jsonl")
    return [json.loads(line) for line in journal.read_bytes().split(b"\n")[:-1]]


def actuator_log(run_dir: Path) -> list[dict]:
    """Every state change the hairpin actuators of a host logged: wall, actuator, from, to, command."""
    changes = []
    for log in sorted(run_dir.glob("hairpin_*.log")):
        for line in log.read_text().splitlines():
            match = LOG_LINE.match(line)
            change = match and re.fullmatch(r"(\S+): (\S+) -> (\S+) \(last command (\d+)\)", match["text"])
            if change:
                changes.append({"wall": float(match["wall"]), "actuator": change[1], "from": change[2],
                                "to": change[3], "command_id": int(change[4])})
    return sorted(changes, key=lambda change: change["wall"])


def fires_inside(cut: Cut, watcher: Watcher, journal: list[dict], actuators: list[dict]) -> dict:
    """Every FIRE inside the cut, by where it was seen: on the flight host's wire, in the journal,
    in the actuators' logs (a hairpin taking a FIRE: -> FIRING, later than IN_FLIGHT_S after the
    cut: `in_flight` lists those taken sooner, each with the time its FIRE was journaled)."""
    sent = {r["command_id"]: r["t"] for r in journal if r["type"] == "FIRE_SENT"}
    taken = [c for c in actuators if c["to"] == "FIRING" and cut.holds_wall(c["wall"])]
    return {"wire": [r for r in watcher.fires() if cut.holds(r["t"])],
            "journal": [r for r in journal if r["type"] == "FIRE_SENT" and cut.holds_wall(r["t"])],
            "actuators": [c for c in taken if c["wall"] > cut.wall + IN_FLIGHT_S],
            "in_flight": [{**c, "sent": sent.get(c["command_id"])} for c in taken
                          if c["wall"] <= cut.wall + IN_FLIGHT_S]}

