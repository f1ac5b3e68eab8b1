"""The monitor interlock over real DDS: sensor dropout is STALE (not a divergence), and the sequencer
fires nothing while the monitor is STALE or silent, even when its policy is to carry on.

Both tests set reaction_stale: continue, so the uncoil goes on without measurements and what
stops the release is the interlock (no ARM/FIRE without a live, fresh, non-STALE monitor).
"""
import os
import signal
import sys
import time

from system_harness import (
    ALL_ACTUATORS, STRUCTURE, child_pid, launch, observe, resume, run_to_exit, running, set_parameters,
    system_config, until)

# The test is the operator here: the sequencer does not resume its holds for lost liveness by itself.
CONTINUE_ON_STALE = {"sequencer": {"reaction_stale": "continue", "liveness_resume_after_s": 0.0}}


def _held_in_release_set1(seen):
    from deploy_ros_msgs.msg import SequenceState
    state = seen.state()
    return state is not None and state.state == SequenceState.HOLD and state.step_id == "release_set1"


def _resume_and_finish(ros_node, seen, launcher, since: float):
    from deploy_ros_msgs.msg import DivergenceReport, SequenceState

    until(ros_node, launcher, lambda: seen.reports and seen.reports[-1][0] > since
          and seen.reports[-1][1].level == DivergenceReport.OK,
          20, "a monitor verdict OK")
    recovered_at = time.monotonic()
    resumed = resume(ros_node, "monitor back", launcher)
    assert resumed.accepted, resumed.message
    assert run_to_exit(ros_node, launcher) == 0, launcher.output()
    assert seen.fires() == {actuator: 1 for actuator in ALL_ACTUATORS}
    assert all(t > recovered_at for t, _ in seen.commands), "a release command before the monitor was back"
    assert seen.state().state == SequenceState.COMPLETE


def test_sensor_dropout_is_stale_not_diverged_and_nothing_fires_while_stale(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import DivergenceReport
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    seen = observe(ros_node)
    diagnostics = []
    ros_node.node.create_subscription(  # the monitor's, not the lifecycle manager's
        DiagnosticArray, "/diagnostics",
        lambda a: None if a.status and a.status[0].name.startswith("lifecycle_manager") else diagnostics.append(a), 10)
    launcher = launch(spawn, system_config(tmp_path, CONTINUE_ON_STALE, uncoil_rate=1.0), tmp_path / "run")
    until(ros_node, launcher, lambda: running(seen), 60, "the deployment to run")
    set_parameters(ros_node, "structure_simulator", {"fault_dropout": True})
    dropped_at = time.monotonic()
    until(ros_node, launcher, lambda: _held_in_release_set1(seen), 30, "the sequencer to hold before set 1")
    held = seen.state()
    assert "not arming set1" in held.reason and ("STALE" in held.reason or "measurement" in held.reason), held.reason
    assert not seen.commands, "an ARM or FIRE went out while the monitor was STALE"

    # While measurements are missing the verdict is STALE, never a divergence.
    during = [r for t, r in seen.reports if t > dropped_at + 1.0]
    assert during and {r.level for r in during} == {DivergenceReport.STALE}
    assert all(not r.step_settled and not r.channels for r in during)
    assert "measurement" in during[-1].summary
    ros_node.spin_until(lambda: diagnostics and diagnostics[-1].status[0].level == DiagnosticStatus.STALE,
                        5, "/diagnostics STALE")

    set_parameters(ros_node, "structure_simulator", {"fault_dropout": False})
    _resume_and_finish(ros_node, seen, launcher, since=time.monotonic())


def test_nothing_fires_while_the_monitor_is_silent_and_a_restarted_monitor_lets_it_go_on(tmp_path, spawn,
                                                                                         ros_node):
    seen = observe(ros_node)
    run_dir = tmp_path / "run"
    launcher = launch(spawn, system_config(tmp_path, CONTINUE_ON_STALE, uncoil_rate=1.0), run_dir)
    monitor = child_pid(launcher, "monitor")
    until(ros_node, launcher, lambda: running(seen), 60, "the deployment to run")
    os.kill(monitor, signal.SIGKILL)
    until(ros_node, launcher, lambda: _held_in_release_set1(seen), 30, "the sequencer to hold before set 1")
    assert "monitor silent" in seen.state().reason, seen.state().reason
    assert not seen.commands, "an ARM or FIRE went out while the monitor was silent"

    restarted_at = time.monotonic()
    spawn([sys.executable, "-m", "deploy_ros.nodes.monitor", "--ros-args", "-r", "__node:=monitor",
           "--params-file", str(STRUCTURE), "--params-file", str(run_dir / "parameters.yaml")], name="monitor again")
    _resume_and_finish(ros_node, seen, launcher, since=restarted_at)
