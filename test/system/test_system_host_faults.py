"""Faults of a deployment across three hosts (network namespaces the test makes, host_network.py;
each host's `deploy-ros launch --host`, as in test_system_hosts.py), one launched system for both:

1. The flight host's sequencer SIGKILLed once set 1 is journaled released (mid-release 1) and
   started again with its node-table command: it resumes from its journal with the actuators on
   their own host, and the ground launcher, whose goal died with it, sends the goal again.
2. Then the actuators host cut off for 3 s at set 2's FIRE, while set2_arm0's FIRE is in flight
   (its hairpin takes 1.6 s to come out, `fault_late`): no acknowledgement within the step's 2 s,
   and an unanswered FIRE aborts (docs/reliability.md, "Partitions"). The ground launcher ends NOT
   DEPLOYED with that reason. Once the link is back the late RELEASED acknowledgements reach the
   aborted sequencer, which journals them; the operator runs the ground station's launch again,
   and the deployment completes from the journal.

Over the three sequencer cores nothing fires twice or out of order: one FIRE per hairpin on the
flight host's wire, in the journal and in the actuators' own logs, set 2 after set 1 was out.
"""
from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass

import pytest

from conftest import next_domain_id, ros_env, wait_until
from host_network import host_network
from host_scenario import (
    Cut, Watcher, actuator_log, fires_inside, journal_records, launch_hosts, start_watcher)
from system_harness import ALL_ACTUATORS, THREE_HOSTS, system_config

from deploy_ros.cli.main import main
from deploy_ros.launcher.processes import read_process_table
from deploy_ros.sequencing import replay

HOSTS = tuple(THREE_HOSTS)
SET1, SET2 = ALL_ACTUATORS[:4], ALL_ACTUATORS[4:]
LATE = "set2_arm0"
CUT_S = 3.0
WAIT_S = 90.0
"""Each wait below: a bring-up, a restart and a release on 2 loaded cores take well under it."""
OVERRIDES = {
    "launcher": {"hosts": THREE_HOSTS},
    # A restarted sequencer's start waits for the monitor to judge its step (docs/reliability.md);
    # discovery of a new process across hosts on a loaded machine can take longer than 5 s.
    "sequencer": {"start_timeout_s": 20.0, "reaction_fatal": "hold"},
    "hairpin_set2": {"fault_late": LATE, "fault_late_s": 1.5},
}


@dataclass
class FaultRun:
    """What the scenario did and saw."""

    run_dirs: dict
    launchers: dict  # by host; "ground" the first ground launch
    again: object  # the second ground launch
    watcher: Watcher
    killed_wall: float
    restarted_wall: float
    cut: Cut
    journal_before_kill: list

    def outputs(self) -> str:
        children = {**self.launchers, "ground again": self.again}
        return "\n".join(f"----- {name}:\n{child.output()}" for name, child in children.items() if child)


@pytest.fixture(scope="module")
def faults(tmp_path_factory) -> FaultRun:
    with host_network(HOSTS) as network:
        root = tmp_path_factory.mktemp("host_faults")
        config = system_config(root, OVERRIDES)
        assert main(["provision", str(config), "--out", str(root / "keys")]) == 0
        env = ros_env(next_domain_id())
        watcher = start_watcher(network, env, root, 4 * WAIT_S)
        launchers, run_dirs = launch_hosts(network, config, root / "keys", root, env, HOSTS)
        flight = run_dirs["flight"]

        def journaled(kind: str, **fields) -> bool:
            return any(r["type"] == kind and all(r.get(k) == v for k, v in fields.items())
                       for r in journal_records(flight)) if list((flight / "journal").glob("*.jsonl")) else False

        # 1. Kill the sequencer once set 1 is journaled released, before set 2 is armed.
        wait_until(lambda: journaled("SET_RELEASED", set_id="set1"), WAIT_S, "set 1 journaled released")
        entry = read_process_table(flight)["sequencer"]
        os.kill(entry.pid, signal.SIGKILL)
        killed_wall = time.time()
        before = journal_records(flight)
        launchers["flight"].wait_for_output(rf"process sequencer \(pid {entry.pid}\) exited with code -9", 30)
        restarted_wall = time.time()
        network.start("flight", entry.command, env, root, name="sequencer-again")

        # 2. Cut the actuators host at the second life's first FIRE to set 2.
        wait_until(lambda: [r for r in watcher.fires() if r["actuator_id"] in SET2], WAIT_S,
                   "a FIRE to set 2 on the flight host's wire")
        network.cut("actuators")
        cut = Cut("actuators", time.monotonic(), time.time())
        try:
            wait_until(lambda: time.monotonic() - cut.t >= CUT_S, CUT_S + 1, "the cut's end")
        finally:
            cut.restored, cut.restored_wall = time.monotonic(), time.time()
            network.restore("actuators")
        wait_until(lambda: launchers["ground"].poll() is not None, WAIT_S, "the first ground launch to end")

        # 3. Once the late acknowledgements are journaled, the operator launches the ground station again.
        wait_until(lambda: not replay(next((flight / "journal").glob("*.jsonl"))).unconfirmed_fires
                   and journaled("SET_RELEASED", set_id="set2"), WAIT_S, "set 2's late acknowledgements journaled")
        again, _ = launch_hosts(network, config, root / "keys", root, env, ["ground"], name="deploy-ros-launch-again",
                                run_dirs={"ground": root / "ground-again"})
        wait_until(lambda: again["ground"].poll() is not None, WAIT_S, "the second ground launch to end")
        yield FaultRun(run_dirs, launchers, again["ground"], watcher, killed_wall, restarted_wall, cut, before)


def test_a_killed_sequencer_restarted_resumes_from_its_journal_and_the_ground_sends_its_goal_again(faults):
    before = faults.journal_before_kill
    assert sorted(r["actuator_id"] for r in before if r["type"] == "FIRE_SENT") == SET1, before[-5:]
    watcher = faults.watcher
    restored = [e for e in watcher.events("JOURNAL_RESTORED") if e["stamp"] > faults.restarted_wall]
    assert restored and restored[0]["step_id"] == "release_set1", restored
    assert "1 of 4 steps done, released sets: set1" in restored[0]["detail"], restored
    # Its READY may be replaced by RUNNING before a watcher matches the new writer (a history of 1):
    # the ground launcher's line says it saw it.
    ground = faults.launchers["ground"].output()
    assert "the sequencer restarted (a new core in READY): sending the run_deployment goal again" in ground, ground
    lives = [s for s in watcher.update()
             if s["topic"] == "/deploy/sequence_state" and s["stamp"] > faults.restarted_wall]
    running = [s for s in lives if s["state"] == 2]
    assert lives and lives[0]["state"] in (1, 2) and lives[0]["step_index"] == 1 and running, lives[:3]
    # The second life armed and fired set 2 only: set 1, released by the journal, not even armed.
    second = [r for r in watcher.fires() if r["stamp"] > faults.restarted_wall]
    assert sorted(r["actuator_id"] for r in second) == SET2, second
    restored_s, running_s = restored[0]["stamp"] - faults.restarted_wall, running[0]["stamp"] - faults.restarted_wall
    print(f"\nsequencer restart: journal restored {restored_s:.2f} s after it was started again, RUNNING "
          f"{running_s:.2f} s after (activated, READY, the ground's goal sent again, the start's checks)")


def test_an_actuators_cut_with_a_fire_in_flight_aborts_naming_it_and_the_journal_learns_the_release(faults):
    cut, watcher, flight = faults.cut, faults.watcher, faults.run_dirs["flight"]
    journal = journal_records(flight)
    inside = fires_inside(cut, watcher, journal, actuator_log(faults.run_dirs["actuators"]))
    in_flight = inside.pop("in_flight")
    assert not any(inside.values()), (str(cut), inside)
    assert all(c["sent"] is not None and c["sent"] < cut.wall for c in in_flight), (str(cut), in_flight)
    aborted = [e for e in watcher.events("ABORTED") if e["stamp"] > cut.wall]
    assert aborted and aborted[0]["stamp"] < cut.restored_wall, aborted
    assert "FIRE sent, awaiting RELEASED: no acknowledgement within 2 s from" in aborted[0]["detail"], aborted
    assert LATE in aborted[0]["detail"], aborted
    ground = faults.launchers["ground"]
    assert ground.poll() == 1 and LATE in ground.output().split("reason:")[-1], ground.output()
    # After the link came back, the late RELEASED acknowledgements were journaled after the abort.
    abort = next(r for r in journal if r["type"] == "ABORT" and r["t"] > cut.wall)
    late = [r for r in journal if r["type"] == "ACK" and r["seq"] > abort["seq"]]
    assert LATE in {r["actuator_id"] for r in late} and {r["result"] for r in late} == {1}, late  # RELEASED
    print(f"\nFIRE in flight at the cut: {len(in_flight)} taken by their hairpins after the cut (sent before it); "
          f"ABORTED {aborted[0]['stamp'] - cut.wall:.2f} s after the cut; "
          f"{len(late)} late RELEASED acknowledgements journaled, the last {late[-1]['t'] - cut.restored_wall:.2f} s "
          f"after the restore")


def test_the_ground_launched_again_completes_and_no_hairpin_fired_twice_or_out_of_order(faults):
    assert faults.again.poll() == 0, faults.outputs()
    out = faults.again.output()
    assert "DEPLOYED in" in out and "released sets, in order: set1, set2" in out, out
    journal = journal_records(faults.run_dirs["flight"])
    assert journal[-1]["type"] == "COMPLETE"
    state = replay(next((faults.run_dirs["flight"] / "journal").glob("*.jsonl")))
    assert state.complete and state.released_sets == ("set1", "set2") and not state.unconfirmed_fires, state
    assert [r["type"] for r in journal].count("OPEN") == 3  # two sequencer processes, a new core after the abort
    wire = [r["actuator_id"] for r in faults.watcher.fires()]
    fired = [r["actuator_id"] for r in journal if r["type"] == "FIRE_SENT"]
    taken = [c["actuator"] for c in actuator_log(faults.run_dirs["actuators"]) if c["to"] == "FIRING"]
    for where, order in (("wire", wire), ("journal", fired), ("actuators", taken)):
        assert sorted(order) == ALL_ACTUATORS and set(order[:4]) == set(SET1), (where, order)
    set1_out = next(r["seq"] for r in journal if r["type"] == "SET_RELEASED" and r["set_id"] == "set1")
    assert all(r["seq"] > set1_out for r in journal if r["type"] == "FIRE_SENT" and r["actuator_id"] in SET2)
