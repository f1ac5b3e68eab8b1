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


def test_the_host_network_fails_naming_what_the_machine_lacks_unless_told_to_skip(monkeypatch):
    import shutil

    import host_network

    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    monkeypatch.setattr(shutil, "which", lambda name: None)
    reason = host_network.missing_capability()
    assert reason.startswith("root") and "the `ip` command (iproute2)" in reason
    monkeypatch.delenv(host_network.SKIP_VARIABLE, raising=False)
    with pytest.raises(pytest.fail.Exception, match=f"needs network namespaces: root .*set {host_network.SKIP_VARIABLE}=1"):
        with host_network.host_network(["a", "b"]):
            pass
    monkeypatch.setenv(host_network.SKIP_VARIABLE, "1")
    with pytest.raises(pytest.skip.Exception, match="needs network namespaces: root"):
        with host_network.host_network(["a", "b"]):
            pass


def test_the_host_network_joins_its_hosts_only_to_each_other_and_leaves_nothing_behind():
    """Each host reaches the others over the bridge and has no other route; a cut host reaches
    none; closing deletes every namespace."""
    import host_network

    with host_network.host_network(["a", "b"]) as network:
        def ping(host: str, address: str) -> bool:
            """Whether `host` reaches `address`: a TCP connect to a closed port is refused (an
            answer) when it does, and times out or is unreachable when it does not."""
            probe = ("import socket, sys\n"
                     "try:\n    socket.create_connection((sys.argv[1], 9), timeout=1.0)\n"
                     "except ConnectionRefusedError:\n    sys.exit(0)\n"
                     "except OSError:\n    sys.exit(1)\n")
            return subprocess.run(network.command(host, [sys.executable, "-c", probe, address]),
                                  capture_output=True, timeout=10).returncode == 0

        routes = subprocess.run(network.command("a", ["ip", "route"]), capture_output=True, text=True,
                                timeout=10).stdout
        assert "default" not in routes and host_network.SUBNET in routes
        assert ping("a", network.addresses["b"])
        machine = subprocess.run(["ip", "-4", "-o", "addr", "show", "scope", "global"], capture_output=True,
                                 text=True, timeout=10).stdout.split()
        own = [word.split("/")[0] for before, word in zip(machine, machine[1:]) if before == "inet"]
        assert not [address for address in own if ping("a", address)]  # the machine's own network: no way there
        network.cut("b")
        assert not ping("a", network.addresses["b"])
        network.restore("b")
        assert ping("a", network.addresses["b"])
        made = list(network.namespaces.values()) + [network.switch]
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, timeout=10).stdout
    assert not [name for name in made if name in listed.split()]
