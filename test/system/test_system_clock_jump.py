"""A real clock step in a real process, every node a real process over real DDS: the
sequencer's wall clock is stepped an hour back in the middle of a deployment, twice (during the
uncoil, then once set 1 is out); then an actuator node's, just before its set is armed.

The step is injected with libfaketime (the python-libfaketime wheel vendors libfaketime.so.1): the
process runs with LD_PRELOAD of it, FAKETIME_TIMESTAMP_FILE naming a file that holds the offset
("+0", "-3600"), FAKETIME_CACHE_DURATION=1 so that the file is re-read every second, and
DONT_FAKE_MONOTONIC=1: CLOCK_REALTIME (so the ROS clock) steps, CLOCK_MONOTONIC does not, as in an
NTP step or a settimeofday. Fast DDS and rclpy run unchanged under it.

Only backward steps are injected. The vendored libfaketime fakes clock_gettime and
pthread_cond_timedwait but not sem_timedwait, pthread_cond_clockwait or pthread_mutex_timedlock, so
in a process stepped forward every wait with a CLOCK_REALTIME deadline (Fast DDS's shared-memory
listener, libstdc++'s system_clock waits) lasts an hour on the kernel's true clock: measured with a
1 s deadline, 1.00 s unstepped and still waiting after 8 s at +1 h. Such a process goes deaf a few
seconds after the step and stays deaf after the clock is put right (a bare rclpy echo node did the
same), which no real clock step does: the kernel and the process then agree on the time. A backward
step only makes those deadlines lie in the past. Both directions of every stamp check are still
met: a sequencer behind sends commands the actuators find expired and finds every input in the
future; an actuator behind sends statuses the sequencer finds stale and finds every command in the
future. Forward steps are covered per core with explicit times in test/nodes/test_clock_jump.py.

What must hold, and is checked from the test's own node:
* while the clock is stepped nothing is armed or fired, and the timeouts still expire on the
  steady clock: the sequencer holds once the monitor has been silent for monitor_timeout_s
  (every report now looks an hour ahead and is refused) and aborts once the actuators have been
  silent for actuator_timeout_s, seconds after the step, not an hour later (with the ROS clock
  held, as before, nothing at all happened: neither its timers nor its timeouts ran);
* an ARM the stepped sequencer sends (if set 2 is armed before the monitor counts as silent) is
  refused by its actuator as expired;
* an actuator whose clock is an hour behind is silent to the sequencer (its statuses look stale)
  and refuses its commands as stamped in the future: abort, nothing of its set fired;
* once the clock is right again, a new goal goes on from the journal, and over the whole run
  every hairpin is fired exactly once, set 2 only after set 1.

`deploy-ros launch --nodes-only` starts the nodes; the node to step is stopped before any goal
and started again by the test under libfaketime with the run's parameter file (same journal,
state directory, key). The test is flight software and operator. Every wait is on a condition, with generous
deadlines (2 loaded cores).
"""
import os
import signal
import sys
import time
from pathlib import Path

import pytest

from system_harness import (
    ALL_ACTUATORS, STRUCTURE, alive, child_pid, first_answer, launch, observe, operator_requests, resume,
    stamp_s, system_config, until)

libfaketime = pytest.importorskip("libfaketime", reason="python-libfaketime (requirements.lock) ships libfaketime.so")

from deploy_ros.model import topics  # noqa: E402

FAKETIME_SO = Path(libfaketime.__file__).resolve().parent / "vendor" / "libfaketime" / "src" / "libfaketime.so.1"
HOUR = 3600.0
NODES = ["sequencer", "coil_mechanism", "hairpin_set1=hairpin_actuator", "hairpin_set2=hairpin_actuator",
         "predictor", "structure_simulator", "monitor", "lifecycle_manager"]
# A goal to a (re)started sequencer waits up to start_timeout_s for every node to be heard.
# What a clock step does, not what the liveness policy makes of it: a silent actuator aborts, and
# the test resumes a hold as the operator (docs/sequencer.md, "Liveness", for the policy itself).
SETTINGS = {"sequencer": {"start_timeout_s": 20.0, "reaction_actuator_lost": "abort", "liveness_resume_after_s": 0.0}}
MONITOR_TIMEOUT_S, ACTUATOR_TIMEOUT_S = 1.5, 3.5  # system_harness.FAST
FAKETIME_CACHE_S = 1  # libfaketime re-reads the offset file this often: a step takes effect up to this late
MARGIN_S = FAKETIME_CACHE_S + 3.0  # and delivery and scheduling on a loaded 2-core machine
SET1, SET2 = ALL_ACTUATORS[:4], ALL_ACTUATORS[4:]
ARM, FIRE = 1, 2


class SteppedClock:
    """The wall clock of the processes started with `env()`: true time + `offset` s."""

    def __init__(self, path: Path):
        self.path = path
        self.set(0.0)

    def set(self, offset: float) -> None:
        temporary = self.path.with_suffix(".new")
        temporary.write_text(f"{offset:+.0f}\n")
        os.replace(temporary, self.path)  # a reader sees the old offset or the new one, whole

    def env(self, base: dict) -> dict:
        preload = " ".join(p for p in (str(FAKETIME_SO), base.get("LD_PRELOAD", "")) if p)
        # The offset file is re-read once a second, not on every clock read (FAKETIME_NO_CACHE): with
        # Fast DDS's threads all reading the clock, libfaketime's re-parse raced itself once
        # ("failed to parse FAKETIME timestamp ... +0") and the sequencer died of SIGSEGV.
        return dict(base, LD_PRELOAD=preload, FAKETIME_TIMESTAMP_FILE=str(self.path),
                    FAKETIME_CACHE_DURATION=str(FAKETIME_CACHE_S), DONT_FAKE_MONOTONIC="1",
                    FAKETIME_FORCE_MONOTONIC_FIX="0")


def _goal(ros_node, launcher, client, timeout=60.0):
    """A run_deployment goal, sent again until one is answered (system_harness.first_answer); it
    must be accepted, with `deploy-ros launch` still running."""
    requests = operator_requests(ros_node, launcher)
    handle = first_answer(ros_node, lambda: client.send_goal_async(requests.goal()), timeout,
                          "an answer to the run_deployment goal")
    assert launcher.poll() is None, f"deploy-ros launch exited ({launcher.poll()}):\n{launcher.output()}"
    assert handle.accepted
    return handle


def _result(ros_node, handle, timeout):
    return ros_node.wait_future(handle.get_result_async(), timeout, "the run_deployment result").result


def _states_since(seen, since):
    return [(t, s) for t, s in seen.states if t > since]


def _first_state(seen, since, state):
    return next((t for t, s in _states_since(seen, since) if s.state == state), None)


def _events_since(seen, since, code):
    return [e for t, e in seen.events if t > since and e.code == code]


def _refusals_since(seen, since, node="/sequencer"):
    """What `node` refused since `since`: (topic, reason) of its InputRejections."""
    return [(r.interface, r.reason) for t, r in seen.rejections if t > since and r.node == node]


def _monitor_ok(ros_node, launcher, seen, since, what, for_s=1.0):
    """Wait until the monitor has reported OK for `for_s` s (the sequencer hears it too) and the
    sequencer's own view, if it changed since `since`, last changed to OK: a goal started on a
    STALE view would be held at once (reaction_stale)."""
    from deploy_ros_msgs.msg import DivergenceReport

    def ok():
        views = [e for t, e in seen.events if t > since and e.code in ("MONITOR_STALE", "DIVERGENCE")]
        if views and not views[-1].detail.startswith("monitor OK"):
            return False
        reports = [(t, r.level) for t, r in seen.reports if t > since]
        if not reports or reports[-1][1] != DivergenceReport.OK:
            return False
        ok_since = reports[-1][0]
        for t, level in reversed(reports):
            if level != DivergenceReport.OK:
                break
            ok_since = t
        return time.monotonic() - ok_since >= for_s
    until(ros_node, launcher, ok, 60, what)


def _release_commands(seen, since=0.0, until_t=float("inf"), actions=(ARM, FIRE)):
    return [c for t, c in seen.commands if since < t <= until_t and c.action in actions]


def _system(tmp_path, spawn, ros_node, ros_environ, name: str, executable: str):
    """The nodes of `deploy-ros launch --nodes-only`, node `name` stopped before any goal and
    started again under libfaketime with the run's parameter file; (launcher, clock, seen,
    released_at, client), once the sequencer's action server is ready and its monitor OK."""
    from deploy_ros_msgs.action import RunDeployment
    from deploy_ros_msgs.msg import ActuatorStatus
    from rclpy.action import ActionClient

    assert FAKETIME_SO.is_file(), FAKETIME_SO
    seen = observe(ros_node)
    released_at = {}  # actuator -> when the test first saw its RELEASED status
    ros_node.node.create_subscription(
        ActuatorStatus, topics.ACTUATOR_STATUS.name,
        lambda m: released_at.setdefault(m.actuator_id, time.monotonic()) if m.state == ActuatorStatus.RELEASED
        else None, 50)
    client = ActionClient(ros_node.node, RunDeployment, topics.RUN_DEPLOYMENT.name)
    run_dir = tmp_path / "run"
    launcher = launch(spawn, system_config(tmp_path, SETTINGS, uncoil_rate=1.0, nodes=NODES), run_dir,
                      "--nodes-only")
    first = child_pid(launcher, name)
    launcher.wait_for_output(r"^nodes started", 60)
    os.kill(first, signal.SIGTERM)  # before any goal; a clean stop (the sequencer's drops its journal lock)
    launcher.wait_for_output(rf"process {name} \(pid {first}\) exited", 30)
    assert not alive(first)

    clock = SteppedClock(tmp_path / "faketime")
    started_at = time.monotonic()
    spawn([sys.executable, "-m", f"deploy_ros.nodes.{executable}", "--ros-args", "-r", f"__node:={name}",
           "--params-file", str(STRUCTURE), "--params-file", str(run_dir / "parameters.yaml")],
          env=clock.env(ros_environ), name=f"{name} under libfaketime")
    until(ros_node, launcher, lambda: _states_since(seen, started_at) and client.server_is_ready(), 60,
          "the sequencer's state and action server")
    _monitor_ok(ros_node, launcher, seen, started_at, "the sequencer to hear the monitor OK")
    return launcher, clock, seen, released_at, client


def _step_until_abort(ros_node, launcher, seen, clock, handle, offset_s):
    """Step the process's wall clock by `offset_s` and wait for the abort it must cause; the
    monotonic time of the step, of the first ABORTED state after it, and the goal's result."""
    from deploy_ros_msgs.msg import SequenceState

    clock.set(offset_s)
    stepped = time.monotonic()
    until(ros_node, launcher, lambda: _first_state(seen, stepped, SequenceState.ABORTED), 30, "the abort")
    return stepped, _first_state(seen, stepped, SequenceState.ABORTED), _result(ros_node, handle, 10)


def _put_right(ros_node, launcher, seen, clock) -> float:
    """Undo the step and wait for the monitor OK again, and for the sequencer's own stamps to be
    right (libfaketime reads the offset within a second): the operator's signed goal carries a
    stamp the sequencer judges on its clock. The monotonic time of the correction."""
    clock.set(0.0)
    corrected = time.monotonic()
    _monitor_ok(ros_node, launcher, seen, corrected, "the monitor OK once the clock is right")
    until(ros_node, launcher, lambda: [s for t, s in seen.states if t > corrected
                                       and abs(stamp_s(s.header.stamp) - time.time()) < 0.5], 10,
          "the sequencer's stamps right again")
    return corrected


def test_sequencer_wall_clock_stepped_an_hour_back_twice_mid_deployment(tmp_path, spawn, ros_node, ros_environ):
    from deploy_ros_msgs.msg import SequenceState

    launcher, clock, seen, released_at, client = _system(tmp_path, spawn, ros_node, ros_environ,
                                                         "sequencer", "sequencer")
    assert seen.state().state == SequenceState.READY

    # ---- 1. an hour back during the uncoil
    handle = _goal(ros_node, launcher, client)
    until(ros_node, launcher, lambda: seen.coil and seen.coil[-1][1].extension > 0.2, 60, "the uncoil under way")
    stepped, aborted_at, result = _step_until_abort(ros_node, launcher, seen, clock, handle, -HOUR)
    # The injection works: the sequencer's own stamps were an hour behind.
    assert any(stamp_s(s.header.stamp) < time.time() - HOUR + 60 for _, s in _states_since(seen, stepped))
    held_at = _first_state(seen, stepped, SequenceState.HOLD)
    hold = next(s for t, s in seen.states if t == held_at)
    # Every input is refused as stamped an hour ahead; the monitor counts as silent, then the actuators.
    assert any("in the future" in reason for _, reason in _refusals_since(seen, stepped))
    assert held_at is not None and "monitor silent" in hold.reason, hold.reason
    assert held_at - stepped <= MONITOR_TIMEOUT_S + MARGIN_S, held_at - stepped
    assert "actuator status lost" in result.reason and result.final_state == SequenceState.ABORTED, result
    assert ACTUATOR_TIMEOUT_S - 0.5 <= aborted_at - stepped <= ACTUATOR_TIMEOUT_S + MARGIN_S, aborted_at - stepped
    assert not _release_commands(seen), "an ARM or FIRE while the clock was an hour back"
    print(f"\nstep -1 h during the uncoil: HOLD after {held_at - stepped:.2f} s, ABORT after "
          f"{aborted_at - stepped:.2f} s ({result.reason})")

    # ---- 2. put right; a new goal goes on from the journal; an hour back again once set 1 is out
    corrected = _put_right(ros_node, launcher, seen, clock)
    handle = _goal(ros_node, launcher, client)
    until(ros_node, launcher, lambda: any("set1" in s.released_sets for _, s in _states_since(seen, corrected)), 90,
          "set 1 released")
    stepped, aborted_at, result = _step_until_abort(ros_node, launcher, seen, clock, handle, -HOUR)
    # Reports look an hour ahead again; set 2 is never fired: an ARM made on the stepped clock (if
    # set 2 was armed before the monitor counted as silent) is refused by its actuator as expired,
    # and the REJECTED ack (an hour ahead) by the sequencer: the ack timeout.
    assert any("in the future" in reason for _, reason in _refusals_since(seen, stepped))
    assert aborted_at - stepped <= ACTUATOR_TIMEOUT_S + MARGIN_S, aborted_at - stepped
    assert result.final_state == SequenceState.ABORTED, result
    assert not [c for c in _release_commands(seen, since=stepped, actions=(FIRE,))], "a FIRE an hour back"
    assert not [a for a in SET2 if a in released_at], "a set 2 hairpin released while the clock was wrong"
    stepped_arms = [c for c in _release_commands(seen, since=stepped, actions=(ARM,))
                    if stamp_s(c.stamp) < time.time() - HOUR + 60]
    expired = [m for t, m in seen.rejections if t > stepped and "expired" in m.reason]
    assert len(expired) >= len(stepped_arms), (stepped_arms, expired)
    held_at = _first_state(seen, stepped, SequenceState.HOLD)
    print(f"step -1 h after set 1: HOLD after {held_at - stepped if held_at else float('nan'):.2f} s, ABORT "
          f"after {aborted_at - stepped:.2f} s ({result.reason}); set 2 ARMs sent while stepped: "
          f"{len(stepped_arms)}, refused as expired: {len(expired)}")

    # ---- 3. put right again: the deployment completes; every hairpin fired once, in order
    _put_right(ros_node, launcher, seen, clock)
    result = _result(ros_node, _goal(ros_node, launcher, client), 120)
    assert result.success and result.final_state == SequenceState.COMPLETE, result
    assert list(result.released_sets) == ["set1", "set2"], result
    assert seen.fires() == {a: 1 for a in ALL_ACTUATORS}, seen.fires()
    first_set2_fire = min(t for t, c in seen.commands if c.action == FIRE and c.actuator_id in SET2)
    assert all(released_at[a] < first_set2_fire for a in SET1)
    assert launcher.poll() is None


def test_actuator_wall_clock_stepped_an_hour_back_before_its_set_refuses_commands_and_nothing_fires(
        tmp_path, spawn, ros_node, ros_environ):
    from deploy_ros_msgs.msg import SequenceState

    launcher, clock, seen, released_at, client = _system(tmp_path, spawn, ros_node, ros_environ,
                                                         "hairpin_set2", "hairpin_actuator")
    handle = _goal(ros_node, launcher, client)
    until(ros_node, launcher, lambda: "set1" in seen.state().released_sets, 90, "set 1 released")
    stepped, aborted_at, result = _step_until_abort(ros_node, launcher, seen, clock, handle, -HOUR)
    # Its statuses, an hour old, are refused by the sequencer: set 2 silent, abort. An ARM that
    # reached it once its clock had moved (the sequencer had refused a status of it) is refused as
    # stamped in the future, and the REJECTED ack (an hour old) by the sequencer.
    stale = [t for t, r in seen.rejections if t > stepped and r.node == "/sequencer"
             and r.interface == topics.ACTUATOR_STATUS.name and "stale: set2_arm" in r.reason]
    assert stale, _refusals_since(seen, stepped)
    arms = [c for c in _release_commands(seen, since=stale[0], actions=(ARM,)) if c.actuator_id in SET2]

    def refused():
        return [m for t, m in seen.rejections
                if t > stepped and m.node == "/hairpin_set2" and "in the future" in m.reason]
    deadline = time.monotonic() + 5.0  # the last refusals may still be on their way when the abort is seen
    ros_node.spin_until(lambda: len(refused()) >= len(arms) or time.monotonic() > deadline, 10, "the refusals")
    assert len(refused()) >= len(arms), (arms, refused())
    assert result.final_state == SequenceState.ABORTED and aborted_at - stepped <= ACTUATOR_TIMEOUT_S + MARGIN_S
    assert not _release_commands(seen, since=stepped, actions=(FIRE,)) and not [a for a in SET2 if a in released_at]
    print(f"\nactuator -1 h after set 1: ABORT after {aborted_at - stepped:.2f} s ({result.reason}); "
          f"set 2 ARMs sent once its clock had moved: {len(arms)}, refused as in the future: {len(refused())}")

    corrected = _put_right(ros_node, launcher, seen, clock)
    handle = _goal(ros_node, launcher, client)
    # The new core over the journal starts at set 2's ARM; if that comes before its first monitor
    # report, it holds ("not arming set2: no monitor report received"): the operator resumes.
    until(ros_node, launcher, lambda: seen.state().state in (SequenceState.HOLD, SequenceState.COMPLETE)
          and _states_since(seen, corrected + 0.5), 90, "the run to hold or complete")
    if seen.state().state == SequenceState.HOLD:
        assert "not arming set2" in seen.state().reason, seen.state().reason
        assert resume(ros_node, "clock right again", launcher).accepted
    result = _result(ros_node, handle, 120)
    assert result.success and result.final_state == SequenceState.COMPLETE, result
    assert seen.fires() == {a: 1 for a in ALL_ACTUATORS}, seen.fires()
    first_set2_fire = min(t for t, c in seen.commands if c.action == FIRE and c.actuator_id in SET2)
    assert all(released_at[a] < first_set2_fire for a in SET1)
