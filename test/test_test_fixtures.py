"""The DDS isolation and process fixtures of conftest.py, which every DDS test relies on."""

import os
import subprocess
import sys
import textwrap
import time

import pytest

import conftest


def test_domain_ids_are_distinct_and_in_fast_dds_range():
    ids = [conftest.next_domain_id() for _ in range(conftest.DOMAIN_COUNT)]
    assert len(set(ids)) == len(ids)
    assert all(1 <= i <= 200 for i in ids)


def test_ros_env_is_loopback_only_on_the_domain():
    env = conftest.ros_env(42, EXTRA="x")
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "42" and env["EXTRA"] == "x"
    with pytest.raises(ValueError, match="domain_id"):
        conftest.ros_env(233)


def test_ros_domain_id_is_in_the_test_environment(ros_domain_id):
    assert os.environ["ROS_DOMAIN_ID"] == str(ros_domain_id)
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_spawned_child_gets_the_ros_environment(spawn, ros_domain_id):
    child = spawn([sys.executable, "-c", "import os; print('ENV', os.environ['ROS_DOMAIN_ID'], "
                   "os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])"])
    child.wait_for_output(rf"^ENV {ros_domain_id} LOCALHOST$", timeout=30)
    assert child.wait(30) == 0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie is dead
        return stat.read().split(")")[-1].split()[0] != "Z"


def test_stop_kills_the_whole_process_group(spawn):
    # A child that ignores SIGTERM and has a grandchild: both must be gone after stop().
    script = textwrap.dedent("""
        import signal, subprocess, sys, time
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        grandchild = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
        print("GRANDCHILD", grandchild.pid, flush=True)
        time.sleep(600)
    """)
    child = spawn([sys.executable, "-c", script], name="stubborn")
    grandchild = int(child.wait_for_output(r"^GRANDCHILD (\d+)$", timeout=30)[1])
    start = time.monotonic()
    child.stop(grace_s=1.0)
    assert time.monotonic() - start < 10
    deadline = time.monotonic() + 10
    while _alive(grandchild) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(grandchild)
    assert child.poll() is not None


def test_children_die_with_the_test_process(tmp_path):
    # A process that uses Child and is then killed with SIGKILL (no teardown) leaves no child.
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {os.path.dirname(conftest.__file__)!r})
        import conftest
        child = conftest.Child.start("sleeper", [sys.executable, "-c", "import time; time.sleep(600)"],
                                     None, {str(tmp_path / "sleeper.log")!r})
        print(child.pid, flush=True)
        time.sleep(600)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pid = int(parent.stdout.readline())
        assert _alive(pid)
        parent.kill()
        parent.wait(10)
        deadline = time.monotonic() + 10
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(pid), "the child outlived its parent"
    finally:
        parent.kill()
        parent.wait()
