"""deploy_ros.launcher without ROS: the launch configuration, the run's parameter file, process
supervision, the progress display and the launcher's resume policy; and launch/deploy.launch.py
with stand-ins for the launch packages a full ROS install has."""
import functools
import io
import os
import signal
import subprocess
import sys
import textwrap
import time
import types
from pathlib import Path

import pytest
import yaml

from launch_stub import launch_arguments, load_launch_file
from system_harness import CONFIG, alive, write_config

from deploy_ros.launcher import config as launch_config
from deploy_ros.launcher.config import LaunchConfigError, NodeSpec, load_launch_config
from deploy_ros.launcher.processes import Child, ProcessGroup, read_process_table
from deploy_ros.launcher.display import (
    Display, Outcome, Progress, event_line, mean_folds, status_line, step_label, summary, worse_level)
from deploy_ros.security.keys import Keystore

ROOT = Path(__file__).resolve().parents[2]
# ------------------------------------------------------------------ configuration

def test_default_config_starts_every_node_of_the_prototype_with_two_actuator_processes():
    config = load_launch_config(CONFIG)
    assert {spec.executable for spec in config.nodes} == set(launch_config.NODE_EXECUTABLES)
    hairpins = config.nodes_of("hairpin_actuator")
    assert [spec.name for spec in hairpins] == ["hairpin_set1", "hairpin_set2"]
    hosted = sum((config.parameter(spec.name, "actuator_ids") for spec in hairpins), [])
    assert sorted(hosted) == sorted(config.parameter("sequencer", "known_actuators"))
    assert config.structure_file == ROOT / "config" / "prototype_1p7m.yaml"
    # Relative *_file parameters are resolved against the config's directory.
    assert config.parameter("sequencer", "sequence_file") == str(ROOT / "config" / "sequence_default.yaml")
    assert config.parameter("sequencer", "key_dir") == ""  # empty stays empty
    assert config.authenticate and not config.step_mode


def test_node_entries_name_or_name_equals_executable():
    assert launch_config.parse_node_entry("monitor") == NodeSpec("monitor", "monitor")
    assert launch_config.parse_node_entry("hp_a = hairpin_actuator") == NodeSpec("hp_a", "hairpin_actuator")
    with pytest.raises(LaunchConfigError, match="unknown executable 'talker'"):
        launch_config.parse_node_entry("x=talker")
    with pytest.raises(LaunchConfigError, match="not a valid ROS node name"):
        launch_config.parse_node_entry("9lives=monitor")


@pytest.mark.parametrize("launcher, message", [
    ({"nodes": ["sequencer", "monitor", "monitor"]}, "used twice"),
    ({"nodes": ["monitor"]}, "needs a sequencer"),
    ({"nodes": []}, "non-empty list"),
    ({"nodes": ["sequencer", "monitor"]}, "no lifecycle_manager: the managed nodes would stay unconfigured"),
    ({"run_timeout_s": -1.0}, "run_timeout_s"),
    ({"hold_timeout_s": float("nan")}, "hold_timeout_s"),
    ({"rest_timeout_s": -0.5}, "rest_timeout_s"),
    ({"step_mode": "yes"}, "step_mode"),
    ({"colour": "blue"}, "unknown launcher settings"),
    ({"structure_file": "missing.yaml"}, "does not exist"),
])
def test_bad_launch_configs_are_refused_with_the_reason(tmp_path, launcher, message):
    with pytest.raises(LaunchConfigError, match=message):
        load_launch_config(write_config(tmp_path, launcher))


SET1 = [f"set1_arm{a}" for a in range(4)]
SET2 = [f"set2_arm{a}" for a in range(4)]


@pytest.mark.parametrize("sections, message", [
    ({"a": None, "b": {"actuator_ids": SET2}}, "hosted by more than one node: set2_arm0 \\(a, b\\)"),
    ({"a": {"actuator_ids": SET1}, "b": {"actuator_ids": SET2[:1]}},
     "hosted by no node: set2_arm1, set2_arm2, set2_arm3"),
], ids=["a section left out hosts every default id", "an actuator of the sequence hosted by none"])
def test_a_launch_config_that_hosts_an_actuator_twice_or_not_at_all_is_refused(tmp_path, sections, message):
    launcher = {"nodes": ["sequencer", "a=hairpin_actuator", "b=hairpin_actuator", "monitor", "lifecycle_manager"]}
    path = write_config(tmp_path, launcher, {name: params for name, params in sections.items() if params})
    with pytest.raises(LaunchConfigError, match=message):
        load_launch_config(path)


def test_unreadable_or_malformed_config(tmp_path):
    with pytest.raises(LaunchConfigError, match="cannot read"):
        load_launch_config(tmp_path / "nope.yaml")
    (tmp_path / "bad.yaml").write_text("a: [")
    with pytest.raises(LaunchConfigError, match="not valid YAML"):
        load_launch_config(tmp_path / "bad.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n")
    with pytest.raises(LaunchConfigError, match="mapping"):
        load_launch_config(tmp_path / "list.yaml")


def test_run_parameters_give_the_run_its_journal_state_and_keystore(tmp_path):
    path = write_config(tmp_path, {"nodes": ["sequencer", "hp=hairpin_actuator", "monitor", "lifecycle_manager"]},
                        {"sequencer": {"sequence_file": "seq.yaml", "reaction_warn": "hold"},
                         "hp": {"actuator_ids": ["a"]}, "other": {"x": 1}})
    config = load_launch_config(path)
    assert config.extra_sections == {"other": {"x": 1}}
    keys = tmp_path / "run" / "keys"
    document = launch_config.run_parameters(config, tmp_path / "run", keys)
    assert list(document) == ["sequencer", "hp", "monitor", "lifecycle_manager"]
    # the manager brings up every other node launched, in launch order, unless told otherwise
    assert document["lifecycle_manager"]["ros__parameters"]["node_names"] == ["sequencer", "hp", "monitor"]
    assert "key_dir" not in document["lifecycle_manager"]["ros__parameters"]
    sequencer = document["sequencer"]["ros__parameters"]
    assert sequencer["journal_dir"] == str(tmp_path / "run" / "journal")
    for name in ("sequencer", "hp", "monitor"):  # every node that signs or checks messages
        assert document[name]["ros__parameters"]["key_dir"] == str(keys)
    assert document["hp"]["ros__parameters"]["state_dir"] == str(tmp_path / "run" / "state")
    assert "state_dir" not in document["monitor"]["ros__parameters"]
    assert sequencer["sequence_file"] == str(tmp_path / "seq.yaml")
    (tmp_path / "run").mkdir()
    written = launch_config.write_run_parameters(config, tmp_path / "run", None)
    assert "key_dir" not in yaml.safe_load(written.read_text())["hp"]["ros__parameters"]
    keystore = Keystore.load(launch_config.create_run_keystore(config, tmp_path / "run"))
    assert {"a", "sequencer", "monitor", "operator"} <= keystore.principals  # hosted ids too


def test_node_command_runs_the_module_with_its_name_and_parameter_files():
    command = launch_config.node_command(NodeSpec("hp", "hairpin_actuator"), ["/s.yaml", "/p.yaml"], "/py")
    assert command == ["/py", "-m", "deploy_ros.nodes.hairpin_actuator", "--ros-args", "-r", "__node:=hp",
                       "--params-file", "/s.yaml", "--params-file", "/p.yaml"]


# ------------------------------------------------------------------ processes

def test_stop_all_escalates_and_leaves_no_grandchild(tmp_path):
    group = ProcessGroup(tmp_path, dict(os.environ))
    # Its own SIGINT handler, as every node's (run_node): a child started from a background job
    # inherits SIGINT ignored, and Python then installs none (seen in a fresh-clone run under nohup).
    polite = group.start("polite", [sys.executable, "-c", "import signal, time; "
                                    "signal.signal(signal.SIGINT, signal.default_int_handler); "
                                    "print('up', flush=True); time.sleep(60)"])
    stubborn_script = textwrap.dedent("""
        import signal, subprocess, sys, time
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
        print("grandchild", child.pid, flush=True)
        time.sleep(60)
    """)
    stubborn = group.start("stubborn", [sys.executable, "-c", stubborn_script])
    deadline = time.monotonic() + 20
    while "grandchild" not in stubborn.log_path.read_text() and time.monotonic() < deadline:
        time.sleep(0.05)
    grandchild = int(stubborn.log_path.read_text().split()[-1])
    assert group.newly_exited() == []
    start = time.monotonic()
    codes = group.stop_all(grace_s=0.5)
    assert time.monotonic() - start < 15
    assert codes["polite"] == -signal.SIGINT or codes["polite"] == 1  # KeyboardInterrupt
    assert codes["stubborn"] == -signal.SIGKILL
    time.sleep(0.2)
    assert not alive(grandchild) and not alive(polite.pid) and not alive(stubborn.pid)
    assert "up" in polite.log_tail()


def test_a_child_that_ignores_sigterm_still_dies_with_its_launcher(tmp_path):
    """What a node wedged in its shutdown looks like to its parent's death: it must not outlive it."""
    parent_script = textwrap.dedent("""
        import subprocess, sys, time
        from deploy_ros.launcher.processes import die_with_parent
        child = subprocess.Popen([sys.executable, "-c", "import signal, time; "
                                  "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('ready', flush=True); "
                                  "time.sleep(60)"], stdout=subprocess.PIPE, preexec_fn=die_with_parent)
        child.stdout.readline()
        print(child.pid, flush=True)
        time.sleep(60)
    """)
    parent = subprocess.Popen([sys.executable, "-c", parent_script], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    parent.kill()
    parent.wait(10)
    deadline = time.monotonic() + 10
    while alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(child)


def test_newly_exited_reports_each_exit_once(tmp_path):
    group = ProcessGroup(tmp_path, dict(os.environ))
    child = group.start("quick", [sys.executable, "-c", "raise SystemExit(3)"])
    child.process.wait(20)
    assert [c.name for c in group.newly_exited()] == ["quick"]
    assert group.newly_exited() == []
    assert group.get("quick").poll() == 3 and group.get("other") is None


def _wait_output(child, text: str, count: int) -> None:
    deadline = time.monotonic() + 20
    while child.output().count(text) < count and time.monotonic() < deadline:
        time.sleep(0.05)
    assert child.output().count(text) == count, child.output()


def test_the_node_table_lists_every_start_and_restart_and_another_supervisor_kills_by_it(tmp_path):
    sleeper = [sys.executable, "-c", "import time; print('up', flush=True); time.sleep(60)"]
    group = ProcessGroup(tmp_path, dict(os.environ), table_dir=tmp_path)
    other = ProcessGroup(tmp_path, dict(os.environ), table_dir=tmp_path, log_prefix="other-")
    try:
        first = group.start("a", sleeper, "monitor")
        group.start("b", sleeper)
        table = read_process_table(tmp_path)
        assert list(table) == ["a", "b"]
        assert (table["a"].pid, table["a"].executable, table["a"].command) == (first.pid, "monitor", tuple(sleeper))
        assert table["a"].log_path == tmp_path / "a.log" and table["a"].started_at.endswith("+00:00")
        with pytest.raises(ValueError, match="running already"):
            group.start("a", sleeper)
        _wait_output(first, "up", 1)
        again = group.restart("a")  # stops the running one first
        assert first.poll() is not None and read_process_table(tmp_path)["a"].pid == again.pid != first.pid
        other.kill("b")  # not its child: found in the table
        group.get("b").wait(10)
        assert group.get("b").poll() == -signal.SIGKILL
        restarted = other.restart("b")  # the table's command, this group's log; the table keeps "a"
        table = read_process_table(tmp_path)
        assert table["b"].pid == restarted.pid and table["b"].log_path == tmp_path / "other-b.log"
        assert table["a"].pid == again.pid
        with pytest.raises(KeyError, match="no process c"):
            other.kill("c")
        _wait_output(again, "up", 2)  # a restart appends to the log
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no scratch left
    finally:
        group.stop_all(grace_s=0.5)
        other.stop_all(grace_s=0.5)
    assert read_process_table(tmp_path / "none") == {}


def test_child_stop_terminates_then_kills(tmp_path):
    child = Child.start("stubborn", [sys.executable, "-c", "import signal, time; "
                                     "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('up', flush=True); "
                                     "time.sleep(60)"], dict(os.environ), tmp_path / "stubborn.log")
    _wait_output(child, "up", 1)
    assert child.stop(grace_s=0.3) == -signal.SIGKILL


# ------------------------------------------------------------------ progress

def _progress(**fields):
    base = dict(state=2, stage=2, step_index=1, step_count=4, step_id="release_set1", step_kind="release",
                released_sets=("set1",), folds=((1, 170.4, 150.0), (2, 180.0, 135.0)), divergence_level=0)
    return Progress(**{**base, **fields})


def test_status_line_shows_step_stage_folds_and_divergence():
    line = status_line(_progress(), 12.34)
    assert line.startswith("[  12.3 s]")
    for part in ("step 2/4 release_set1", "RUNNING", "SETTLING", "folds sq1 170/150 sq2 180/135 deg",
                 "divergence OK", "released set1"):
        assert part in line, part
    held = status_line(_progress(state=4, reason="monitor WARN: x", divergence_level=1), 1.0)
    assert "HOLD" in held and "(monitor WARN: x)" in held and "divergence WARN" in held
    uncoil = status_line(_progress(step_index=0, step_id="uncoil", step_kind="uncoil", stage=2, extension=0.5,
                                   coil_state=1, released_sets=()), 3.0)
    assert "extension 0.50" in uncoil
    assert status_line(Progress(), 0.5) == "[   0.5 s] waiting for the sequencer"


def test_event_line_and_step_label():
    assert step_label(0, 4, "uncoil") == "1/4 uncoil" and step_label(2, 0, "") == "3"
    line = event_line(2.0, 2, "NACK", 1, 4, "release_set1", "set1_arm2", "FIRE command 7: FAILED")
    assert line == "[   2.0 s] ERROR NACK (step 2/4 release_set1) set1_arm2: FIRE command 7: FAILED"


def test_summary_lists_steps_sets_divergence_and_reason():
    progress = _progress(state=5, step_index=3, fires_sent=8, worst_level=1, divergence_summary="OK: settled")
    progress.step_started, progress.step_ended = {0: 1.0, 1: 4.0}, {0: 4.0, 1: 6.5}
    text = summary(Outcome(True, "", 7.0, "seq", "COMPLETE", ("set1", "set2"), 4, 4, "/tmp/run"),
                   progress, {0: "uncoil", 1: "release_set1"})
    assert text.splitlines()[0] == "deploy-ros launch: DEPLOYED in 7.0 s (sequence seq)"
    assert "step 1/4 uncoil" in text and "3.0 s" in text and "2.5 s" in text
    assert "released sets, in order: set1, set2; FIRE commands seen: 8" in text
    assert "worst level WARN" in text and "/tmp/run" in text and "reason" not in text
    failed = summary(Outcome(False, "ack timeout", 3.0), Progress(), {})
    assert "NOT DEPLOYED" in failed and "  reason: ack timeout" in failed
    blind = summary(Outcome(True, "", 30.0, unheard=((22.4, 26.9),)), progress, {})
    assert "  sequencer not heard 22.4-26.9 s (4.5 s): what it published then was shown as it arrived" in blind


def test_step_timing_and_worst_level():
    progress = Progress(state=2, step_index=0)
    progress.note_step(1.0)
    progress.step_index = 1
    progress.note_step(3.0)
    progress.state = 6
    progress.note_step(4.0)
    assert progress.step_started == {0: 1.0, 1: 3.0} and progress.step_ended == {0: 3.0, 1: 4.0}
    assert worse_level(0, 3) == 3 and worse_level(3, 2) == 2 and worse_level(1, 0) == 1  # FATAL > STALE > WARN


def test_mean_folds_averages_over_arms_and_skips_non_finite():
    rows = [(1, 170.0, 150.0), (1, 172.0, 152.0), (2, float("nan"), 1.0), (2, 180.0, 135.0)]
    assert mean_folds(rows) == ((1, 171.0, 151.0), (2, 180.0, 135.0))


def test_display_prints_lines_on_change_and_period_when_not_a_tty():
    out = io.StringIO()
    display = Display(out, is_tty=False, period_s=2.0)
    progress = _progress()
    display.update(progress, 0.0)
    display.update(progress, 0.5)  # nothing changed, within the period
    display.update(_progress(stage=1), 0.6)  # changed
    display.update(_progress(stage=1), 2.7)  # period
    display.line("event")
    assert out.getvalue().count("\n") == 4 and "\r" not in out.getvalue()


def test_display_redraws_one_line_on_a_tty():
    out = io.StringIO()
    display = Display(out, is_tty=True)
    display.update(_progress(), 0.0)
    display.line("an event")
    display.update(_progress(), 0.1)
    display.finish()
    text = out.getvalue()
    assert "\r\x1b[K" in text and "an event\n" in text and text.endswith("\n")


# ------------------------------------------------------------------ launch/deploy.launch.py

def _launch_file(monkeypatch):
    return load_launch_file(ROOT / "launch" / "deploy.launch.py", functools.partial(monkeypatch.setitem, sys.modules))


def _launch_context(tmp_path, **arguments):
    return {"config": str(CONFIG), "run_dir": str(tmp_path / "run"), "use_sim_time": "false",
            "start_deployment": "false", **arguments}


def test_launch_file_starts_the_same_nodes_with_the_same_parameter_files(monkeypatch, tmp_path):
    module = _launch_file(monkeypatch)
    description = module.generate_launch_description()
    env, opaque = description[0], description[-1]
    assert env.args == ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    assert launch_arguments(description) == {"config": str(CONFIG), "run_dir": "", "use_sim_time": "false",
                                             "start_deployment": "false"}
    actions = opaque.kwargs["function"](_launch_context(tmp_path, use_sim_time="true"))
    config = load_launch_config(CONFIG)
    nodes = actions[:len(config.nodes)]
    assert [(n.kwargs["name"], n.kwargs["executable"]) for n in nodes] == [(s.name, s.executable) for s in config.nodes]
    for node in nodes:
        assert node.kwargs["package"] == "deploy_ros"
        assert node.kwargs["parameters"] == [str(config.structure_file), str(tmp_path / "run" / "parameters.yaml"),
                                             {"use_sim_time": True}]
        assert node.kwargs["additional_env"] == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert (tmp_path / "run" / "keys").stat().st_mode & 0o077 == 0
    assert Keystore.load(tmp_path / "run" / "keys").public_key("set2_arm3") is not None
    # Every node's exit is watched; no goal is sent unless asked.
    handlers = [action.args[0].kwargs for action in actions[len(nodes):]]
    assert [h["target_action"] for h in handlers] == nodes
    assert all(h["on_exit"] is module._node_exited for h in handlers)


def test_a_node_exit_ends_the_launch_with_an_error_unless_it_is_shutting_down(monkeypatch):
    module = _launch_file(monkeypatch)
    event = types.SimpleNamespace(action=types.SimpleNamespace(name="monitor-6"), returncode=2)
    with pytest.raises(RuntimeError, match="monitor-6 exited with code 2"):
        module._node_exited(event, types.SimpleNamespace(is_shutdown=False))
    assert module._node_exited(event, types.SimpleNamespace(is_shutdown=True)) is None


def test_launch_file_start_deployment_sends_the_goal_and_ends_the_launch_with_it(monkeypatch, tmp_path):
    module = _launch_file(monkeypatch)
    function = module.generate_launch_description()[-1].kwargs["function"]
    goal, handler = function(_launch_context(tmp_path, start_deployment="true"))[-2:]
    # signed with the run's operator key: an unsigned `ros2 action send_goal` would be refused
    assert goal.kwargs["cmd"] == [sys.executable, "-m", "deploy_ros.launcher.goal", "--run-dir", str(tmp_path / "run")]
    assert handler.args[0].kwargs["target_action"] is goal and handler.args[0].kwargs["on_exit"] is module._goal_exited
    with pytest.raises(ValueError, match="start_deployment:='yes' must be true or false"):
        function(_launch_context(tmp_path / "other", start_deployment="yes"))


def test_the_goal_sender_ends_the_launch_and_its_failure_makes_it_non_zero(monkeypatch):
    module = _launch_file(monkeypatch)
    sender = types.SimpleNamespace(name="run_deployment-9")
    (shutdown,) = module._goal_exited(types.SimpleNamespace(action=sender, returncode=0), None)
    assert shutdown.kwargs == {"reason": "the run_deployment goal is finished"}
    with pytest.raises(RuntimeError, match="run_deployment-9 exited with code 1"):  # e.g. no action server
        module._goal_exited(types.SimpleNamespace(action=sender, returncode=1), None)


def test_the_live_display_shows_only_sequence_states_it_accepts(ros_node, ros_domain_id):
    import rclpy
    from deploy_ros_msgs.msg import SequenceState
    from rclpy.signals import SignalHandlerOptions

    from deploy_ros.launcher.display import Display
    from deploy_ros.launcher.session import DeploymentSession
    from deploy_ros.model import topics
    from deploy_ros.nodes.qos import topic_qos

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain_id, signal_handler_options=SignalHandlerOptions.NO)
    session = DeploymentSession(context, Display(io.StringIO(), is_tty=False), sequence_checksum="sha256:real")
    try:
        publisher = ros_node.node.create_publisher(SequenceState, topics.SEQUENCE_STATE.name,
                                                   topic_qos(topics.SEQUENCE_STATE))
        stamp = ros_node.node.get_clock().now().to_msg()

        def state(**fields):
            message = SequenceState(stamp=stamp, state=SequenceState.RUNNING, step_count=4, step_index=1,
                                    sequence_checksum="sha256:real", step_id="release_set1")
            for name, value in fields.items():
                setattr(message, name, value)
            return message

        for forged in (state(step_index=78), state(sequence_checksum="sha256:other", step_index=2)):
            publisher.publish(forged)
            before = session.client.states_refused
            ros_node.spin_until(lambda: (session.spin(0.01), session.client.states_refused > before)[1], 10,
                                "the forged state refused")
        assert session.progress.step_index is None or session.progress.step_index != 78
        publisher.publish(state())
        ros_node.spin_until(lambda: (session.spin(0.01), session.progress.step_index == 1)[1], 10, "a valid state shown")
        assert session.client.states_refused == 2
    finally:
        session.close()
        rclpy.try_shutdown(context=context)


# ------------------------------------------------------------------ readiness and the run directory

def _client(state=None, server=True, actuators=(), coil=True, level=None, subscribers=(), manager_active=True):
    """What readiness reads of an OperatorClient."""
    return types.SimpleNamespace(
        manager=types.SimpleNamespace(active=manager_active, poll=lambda: manager_active,
                                      reason="hairpin_set1: configure failed: parameter arm_window_s = -1.0"),
        state=None if state is None else types.SimpleNamespace(state=state, reason="no sequence"),
        action=types.SimpleNamespace(server_is_ready=lambda: server),
        actuators=dict.fromkeys(actuators), coil=object() if coil else None,
        report=None if level is None else types.SimpleNamespace(level=level, summary="STALE: no measurement"),
        node=types.SimpleNamespace(get_subscriptions_info_by_topic=lambda topic: [
            types.SimpleNamespace(node_name=name) for name in subscribers]))


def test_readiness_names_everything_missing_and_nothing_once_every_node_reports():
    from deploy_ros.launcher.readiness import missing

    READY, ABORTED, STALE, OK = 1, 6, 3, 0
    assert missing(_client(server=False, coil=False), ["a", "b"], ["recorder"]) == [
        "recorder recorder subscribed", "sequencer state READY or ABORTED", "the run_deployment action server",
        "status of actuators a, b", "coil mechanism state", "a monitor report"]
    assert missing(_client(READY, actuators=["a"], level=STALE), ["a"]) == [
        "a monitor verdict other than STALE (STALE: no measurement)"]
    assert missing(_client(READY, actuators=["a", "b"], level=OK, subscribers=["recorder"]), ["a"], ["recorder"]) == []
    assert missing(_client(ABORTED, actuators=["a"], level=OK), ["a"]) == []  # a goal goes on from the journal
    # the lifecycle manager's word comes first, with its reason naming the node that is not up
    assert missing(_client(READY, actuators=["a"], level=OK, manager_active=False), ["a"]) == [
        "every node ACTIVE (hairpin_set1: configure failed: parameter arm_window_s = -1.0)"]


def test_the_readiness_wait_gives_up_on_a_problem_a_refused_state_or_the_timeout():
    from deploy_ros.launcher.readiness import wait_ready

    READY, IDLE, OK = 1, 0, 0
    times = iter(range(100))

    def clock() -> int:  # one second per look
        return next(times)

    ready = _client(READY, actuators=["a"], level=OK)
    assert wait_ready(ready, ["a"], 5.0, lambda: None, lambda: None, clock=clock) is None
    assert wait_ready(ready, ["a"], 5.0, lambda: None, lambda: "the monitor exited", clock=clock) == "the monitor exited"
    assert wait_ready(_client(IDLE), ["a"], 5.0, lambda: None, lambda: None,
                      clock=clock) == "sequencer is IDLE, not READY or ABORTED: no sequence"
    late = wait_ready(_client(READY, level=OK), ["a"], 2.0, lambda: None, lambda: None, clock=clock)
    assert late == "not ready after 2 s: waiting for status of actuators a"
    down = wait_ready(_client(READY, actuators=["a"], level=OK, manager_active=False), ["a"], 2.0, lambda: None,
                      lambda: None, clock=clock)
    assert down.startswith("not ready after 2 s: waiting for every node ACTIVE (hairpin_set1: configure failed")


def test_a_run_directory_must_be_new_or_empty_and_is_prepared_before_anything_starts(tmp_path):
    from deploy_ros.launcher.deployment import RunDirectoryError, prepare_run

    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "journal").mkdir()
    with pytest.raises(RunDirectoryError, match="is not empty"):
        prepare_run(CONFIG, tmp_path / "used")
    run = prepare_run(CONFIG, tmp_path / "new")
    assert run.parameters == tmp_path / "new" / "parameters.yaml" and run.keystore == tmp_path / "new" / "keys"
    assert run.recording.parent == tmp_path / "new" and run.recording.suffix == ".mcap"
    assert list(run.sequence.actuator_sets) == ["set1", "set2"]
    path = write_config(tmp_path, {"nodes": ["sequencer", "recorder", "lifecycle_manager"]},
                        {"recorder": {"run_name": "a/b"}})
    with pytest.raises(LaunchConfigError, match="recorder.run_name"):
        prepare_run(path, tmp_path / "other")
