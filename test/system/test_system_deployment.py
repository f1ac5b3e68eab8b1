"""The whole deployment system over real DDS: every node its own process (`deploy-ros launch`),
an isolated ROS domain per test, and the test's own node counting what crosses DDS.

Must show: nominal deployment, every release once and in order; a stuck hairpin; the
inner square not completing; an actuator process killed mid-sequence. And Ctrl-C stops it all.
"""
import json
import os
import re
import signal
import sys

import pytest

from deploy_ros.launcher.config import load_launch_config
from system_harness import (
    ALL_ACTUATORS, alive, call, child_pid, launch, observe, operator_requests, resume, run_to_exit, running,
    set_parameters, stamp_s, started_pids, system_config, until)

def test_nominal_deployment_releases_every_set_once_in_order(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import CoilCommand, ReleaseCommand, SequenceState

    seen = observe(ros_node)
    config = system_config(tmp_path)
    launcher = launch(spawn, config, tmp_path / "run")
    assert run_to_exit(ros_node, launcher) == 0, launcher.output()
    output = launcher.output()
    assert "DEPLOYED in" in output and "NOT DEPLOYED" not in output

    # Every release exactly once, set 1 before set 2, each FIRE after its own ARM with its token.
    assert seen.fires() == {actuator: 1 for actuator in ALL_ACTUATORS}
    order = seen.fire_order()
    assert sorted(order[:4]) == ALL_ACTUATORS[:4] and sorted(order[4:]) == ALL_ACTUATORS[4:]
    arms = {c.actuator_id: c for _, c in seen.commands if c.action == ReleaseCommand.ARM}
    for _, command in seen.commands:
        assert len(command.auth_tag) == 64  # launcher.authenticate: every command is signed
        if command.action == ReleaseCommand.FIRE:
            arm = arms[command.actuator_id]
            assert command.arm_token == arm.arm_token and command.command_id > arm.command_id
    ids = [c.command_id for _, c in seen.commands]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    # ... and so is everything the nodes act on, each sender's counter growing.
    for stream in (seen.states, seen.reports, seen.coil):
        assert all(len(m.auth_tag) == 64 for _, m in stream)
        counters = [m.auth_counter for _, m in stream]
        assert counters == sorted(counters) and len(set(counters)) == len(counters)

    # Steps in order: uncoil, set 1, set 2, tension; each release only after the previous step settled.
    started = [e.step_id for _, e in seen.events if e.code == "STEP_STARTED"]
    assert started == ["uncoil", "release_set1", "release_set2", "tension"]
    settled_at = {e.step_id: stamp_s(e.header.stamp) for _, e in seen.events if e.code == "SETTLED"}
    assert set(settled_at) == set(started)
    fire_stamps = {c.actuator_id: stamp_s(c.stamp) for _, c in seen.commands if c.action == ReleaseCommand.FIRE}
    assert min(fire_stamps[a] for a in ALL_ACTUATORS[:4]) > settled_at["uncoil"]
    assert min(fire_stamps[a] for a in ALL_ACTUATORS[4:]) > settled_at["release_set1"]
    coil_actions = [c.action for _, c in seen.coil_commands]
    assert coil_actions == [CoilCommand.UNCOIL, CoilCommand.TENSION_CORDS]
    tension_stamp = stamp_s(seen.coil_commands[1][1].stamp)
    assert tension_stamp >= settled_at["release_set2"]  # sent on the same input that settled set 2
    assert any(s.extension == 1.0 for _, s in seen.coil) and seen.coil[-1][1].cord_tension_n == pytest.approx(3.0)

    final = seen.state()
    assert final.state == SequenceState.COMPLETE and list(final.released_sets) == ["set1", "set2"]
    # The sequencer's durable journal agrees: one FIRE per actuator, each acknowledged RELEASED.
    (journal,) = (tmp_path / "run" / "journal").glob("*.jsonl")
    records = [json.loads(line) for line in journal.read_text().splitlines()]
    fired = [r["actuator_id"] for r in records if r["type"] == "FIRE_SENT"]
    assert sorted(fired) == ALL_ACTUATORS and fired == order
    assert sum(r["type"] == "ACK" and r["result"] == 1 for r in records) == 8 and records[-1]["type"] == "COMPLETE"
    running_since = next(t for t, s in seen.states if s.state == SequenceState.RUNNING)
    assert {r.level for t, r in seen.reports if t > running_since} == {0}  # OK throughout
    # Live progress (not a TTY here: lines) shows step, fold angles and divergence status.
    assert re.search(r"step 2/4 release_set1 +RUNNING +SETTLING .*folds sq1 \d+/\d+ .*divergence OK", output)
    assert "released sets, in order: set1, set2; FIRE commands seen: 8" in output
    # Every node process is gone, and exited cleanly.
    pids = started_pids(launcher)
    assert set(pids) == {spec.name for spec in load_launch_config(config).nodes}
    assert not any(alive(pid) for pid in pids.values())
    assert "did not exit cleanly" not in output


def test_stuck_hairpin_times_out_to_safe_state_and_fires_nothing_later(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import SequenceState

    seen = observe(ros_node)
    # The three healthy arms of set 1 start to snap while the predictor waits for the whole set, so
    # the monitor may flag them before the ack timeout: here divergence only holds (it aborts by
    # default), so that the ack timeout, which aborts even while held, is what ends the run.
    config = system_config(tmp_path, {"hairpin_set1": {"fault_stuck": "set1_arm2"},
                                      "sequencer": {"reaction_warn": "hold", "reaction_fatal": "hold"}})
    launcher = launch(spawn, config, tmp_path / "run")
    assert run_to_exit(ros_node, launcher) == 1, launcher.output()
    final = seen.state()
    assert final.state == SequenceState.ABORTED and final.step_id == "release_set1"
    assert "no acknowledgement" in final.reason and "set1_arm2" in final.reason
    assert "ACK_TIMEOUT" in seen.codes() and "ABORTED" in seen.codes()
    # Set 1 was fired once (the stuck one never reported out); set 2 never armed nor fired.
    assert seen.fires() == {f"set1_arm{a}": 1 for a in range(4)}
    assert not [c for _, c in seen.commands if c.set_id == "set2"]
    assert list(final.released_sets) == []
    assert re.search(r"NOT DEPLOYED.*\n  reason: .*no acknowledgement.*set1_arm2", launcher.output())


def test_the_launch_files_goal_sender_deploys_as_the_runs_operator(tmp_path, spawn, ros_node):
    """`ros2 launch ... start_deployment:=true` runs deploy_ros.launcher.goal: the goal signed with
    the run's operator key, exit 0 once deployed."""
    seen = observe(ros_node)
    launcher = launch(spawn, system_config(tmp_path), tmp_path / "run", "--nodes-only")
    launcher.wait_for_output(r"^nodes started", 30)
    sender = spawn([sys.executable, "-m", "deploy_ros.launcher.goal", "--run-dir", str(tmp_path / "run"),
                    "--timeout", "90"], name="goal sender")
    until(ros_node, launcher, lambda: sender.poll() is not None, 100, "the goal sender to finish")
    assert sender.poll() == 0, sender.output()
    assert "success: True; released sets: set1, set2" in sender.output()
    assert seen.fires() == {actuator: 1 for actuator in ALL_ACTUATORS}


def test_inner_square_incomplete_holds_then_resumes_once_the_structure_recovers(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import DivergenceReport, SequenceState
    from deploy_ros_msgs.srv import OperatorCommand

    seen = observe(ros_node)
    config = system_config(tmp_path, {"structure_simulator": {"fault_inner_square_incomplete": True},
                                      "sequencer": {"reaction_fatal": "hold", "liveness_resume_after_s": 0.0}})
    launcher = launch(spawn, config, tmp_path / "run")

    def diverging():
        return [r for _, r in seen.reports if r.level in (DivergenceReport.WARN, DivergenceReport.FATAL)]

    until(ros_node, launcher, lambda: seen.state() is not None and seen.state().state == SequenceState.HOLD
          and diverging(), 60, "the sequencer to hold on a divergence")
    held = seen.state()
    assert held.step_id == "release_set1" and "monitor" in held.reason
    diverging = diverging()
    flagged = {(c.arm, c.square) for c in diverging[-1].channels if c.level != DivergenceReport.OK}
    assert flagged and {square for _, square in flagged} == {1}, flagged  # the inner square, on its arms
    assert not [c for _, c in seen.commands if c.set_id == "set2"]

    # Resume is refused while the structure still diverges.
    refused = call(ros_node, OperatorCommand, "/sequencer/resume",
                   operator_requests(ros_node, launcher).command("resume", "test"))
    assert not refused.accepted and "monitor" in refused.message
    set_parameters(ros_node, "structure_simulator", {"fault_inner_square_incomplete": False})
    until(ros_node, launcher, lambda: seen.reports[-1][1].level == DivergenceReport.OK, 20, "the monitor OK again")
    resumed = resume(ros_node, "recovered", launcher)
    assert resumed.accepted, resumed.message
    assert run_to_exit(ros_node, launcher) == 0, launcher.output()
    assert seen.fires() == {actuator: 1 for actuator in ALL_ACTUATORS}
    assert seen.state().state == SequenceState.COMPLETE


def test_actuator_process_killed_mid_sequence_is_detected_and_made_safe(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import CoilCommand, CoilState, SequenceState

    seen = observe(ros_node)
    launcher = launch(spawn, system_config(tmp_path, {"sequencer": {"liveness_hold_timeout_s": 3.0}}, uncoil_rate=0.8),
                      tmp_path / "run")
    victim = child_pid(launcher, "hairpin_set2")
    until(ros_node, launcher, lambda: running(seen), 60, "the deployment to run")
    os.kill(victim, signal.SIGKILL)
    assert run_to_exit(ros_node, launcher) == 1, launcher.output()
    final = seen.state()
    assert final.state == SequenceState.ABORTED and final.step_id == "uncoil", final
    # Held for the dead process's actuators (lost liveness), then aborted once held longer than
    # liveness_hold_timeout_s; only they are named.
    assert "for lost liveness, longer than liveness_hold_timeout_s = 3 s" in final.reason, final.reason
    assert "actuator status lost" in final.reason and "set2_arm" in final.reason, final.reason
    assert "set1_arm" not in final.reason, final.reason
    assert not seen.fires(), "nothing may fire after the loss"
    # Safe state: the moving coil was commanded to STOP, by the hold, and came to rest on it before
    # the launcher stopped the nodes; the ABORT may send another STOP should the drum still turn;
    # after the first STOP, nothing but STOP goes to the coil.
    commands = [c for _, c in seen.coil_commands]
    first_stop = next(i for i, c in enumerate(commands) if c.action == CoilCommand.STOP)
    assert all(c.action == CoilCommand.STOP for c in commands[first_stop:]), commands
    final_coil = seen.coil[-1][1]
    assert final_coil.last_command_id == commands[-1].command_id, final_coil
    assert final_coil.state == CoilState.STOPPED and final_coil.rate_rad_s == 0.0, final_coil  # the hold's STOP
    assert re.search(r"process hairpin_set2 \(pid \d+\) exited with code -9", launcher.output())


def test_sigint_aborts_the_deployment_and_stops_every_child(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import SequenceState

    seen = observe(ros_node)
    config = system_config(tmp_path, uncoil_rate=0.5)
    launcher = launch(spawn, config, tmp_path / "run")
    until(ros_node, launcher, lambda: running(seen), 60, "the deployment to run")
    pids = started_pids(launcher)
    launcher.process.send_signal(signal.SIGINT)
    assert run_to_exit(ros_node, launcher, timeout=30) == 130, launcher.output()
    assert seen.state().state == SequenceState.ABORTED and "cancelled" in seen.state().reason
    aborted = next(e for _, e in seen.events if e.code == "ABORTED")  # the cancel is an abort, reported
    assert "requested by a cancel of the goal (anyone's, not authenticated)" in aborted.detail, aborted
    assert not seen.fires()
    assert set(pids) == {spec.name for spec in load_launch_config(config).nodes}
    assert not any(alive(pid) for pid in pids.values())
    assert "did not exit cleanly" not in launcher.output()
