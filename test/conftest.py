"""Shared fixtures for tests that use DDS or start processes.

DDS isolation: every DDS-using test asks for ``ros_domain_id`` (directly or through the
fixtures below) and gets a ROS_DOMAIN_ID of its own, with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
so no traffic leaves loopback and concurrent tests or runs do not see each other.

    def test_x(ros_domain_id, ros_environ, spawn, ros_node):
        peer = spawn([sys.executable, "peer.py"])      # env defaults to ros_environ
        peer.wait_for_output("READY", timeout=20)
        ros_node.spin_until(lambda: ..., timeout=10, what="peer discovered")

* ``ros_env(domain_id, **extra) -> dict``: plain function; os.environ plus the DDS isolation
  variables (and ``extra``), for any subprocess.
* ``ros_domain_id -> int``: this test's domain id; also set in os.environ for the test's
  duration, so rclpy contexts created in-process use it too.
* ``ros_environ -> dict``: ``ros_env(ros_domain_id)``.
* ``spawn(cmd, env=None, name=None, cwd=None) -> Child``: starts a process with the launcher's
  supervisor (deploy_ros.launcher.processes.Child: its own process group, stdout+stderr to a log
  file); on teardown the whole group gets SIGTERM, then SIGKILL after a grace period. Children
  are also killed if the test process dies (PR_SET_PDEATHSIG; call spawn from the test's main
  thread), so none is orphaned. The logs of every child are printed when a test fails.
* ``ros_node -> RosNode``: an rclpy node in a context of its own on ``ros_domain_id`` with an
  executor; ``spin_until(predicate, timeout, what)`` and ``wait_future(future, timeout, what)``.
"""

import itertools
import os
import re
import sys
import time

import pytest

from deploy_ros.launcher import processes

LOCALHOST_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}

# Fast DDS accepts domain ids up to 232 (port arithmetic); 0 is everyone's default, so use 1..200.
DOMAIN_MIN, DOMAIN_COUNT = 1, 200
_domain_counter = itertools.count()
# The first id of this run depends on the pid, so runs side by side are unlikely to collide;
# within one run ids are distinct for DOMAIN_COUNT consecutive tests. Suites run side by side on
# purpose (one per work tree) set DEPLOY_ROS_TEST_DOMAIN_OFFSET to keep to ranges of their own.
_domain_offset = int(os.environ.get("DEPLOY_ROS_TEST_DOMAIN_OFFSET", os.getpid() * 7919)) % DOMAIN_COUNT


def next_domain_id() -> int:
    return DOMAIN_MIN + (_domain_offset + next(_domain_counter)) % DOMAIN_COUNT


def ros_env(domain_id: int, **extra: str) -> dict:
    """Environment for a child process using DDS on `domain_id`, loopback only."""
    if not 0 <= int(domain_id) <= 232:
        raise ValueError(f"domain_id: {domain_id} is outside Fast DDS's 0..232")
    env = dict(os.environ)
    env.update(LOCALHOST_ENV)
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["PYTHONUNBUFFERED"] = "1"
    env.update({key: str(value) for key, value in extra.items()})
    return env


@pytest.fixture
def ros_domain_id(monkeypatch) -> int:
    domain_id = next_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    for key, value in LOCALHOST_ENV.items():
        monkeypatch.setenv(key, value)
    return domain_id


@pytest.fixture
def ros_environ(ros_domain_id) -> dict:
    return ros_env(ros_domain_id)


class Child(processes.Child):
    """A process started by ``spawn`` (the launcher's Child: own process group, dies with the
    test process), with a wait for what it prints."""

    def wait_for_output(self, pattern: str, timeout: float) -> re.Match:
        """Wait until the output matches regex `pattern`; fail early if the child exits."""
        regex = re.compile(pattern, re.MULTILINE)
        deadline = time.monotonic() + timeout
        while True:
            match = regex.search(self.output())
            if match:
                return match
            if self.poll() is not None:
                raise AssertionError(
                    f"{self.name} exited with {self.poll()} before printing {pattern!r}:\n"
                    f"{self.output()}")
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"{self.name} did not print {pattern!r} within {timeout} s:\n{self.output()}")
            time.sleep(0.05)


@pytest.fixture
def spawn(request, tmp_path, ros_environ):
    children = []

    def start(cmd, env=None, name=None, cwd=None) -> Child:
        name = name or os.path.basename(str(cmd[1] if len(cmd) > 1 else cmd[0]))
        index = len(children)
        log_path = tmp_path / f"child{index}-{re.sub(r'[^A-Za-z0-9_.-]', '_', name)}.log"
        child = Child.start(name, cmd, ros_environ if env is None else env, log_path, cwd=cwd)
        children.append(child)
        return child

    yield start

    for child in reversed(children):
        child.stop()
    report = getattr(request.node, "rep_call", None)
    if report is not None and report.failed:
        for child in children:
            sys.stderr.write(f"\n----- {child.name} (exit {child.poll()}): {' '.join(child.command)}\n")
            sys.stderr.write(child.output())


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"rep_{report.when}", report)


def wait_until(predicate, timeout: float, what: str, pause=lambda: time.sleep(0.1)):
    """predicate()'s first truthy value, pause() between tries; fail naming `what` after `timeout` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        pause()


class RosNode:
    """An rclpy node in its own context with a single-threaded executor, for a test."""

    def __init__(self, name: str, domain_id: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.context = rclpy.Context()
        # pytest keeps its own Ctrl-C handling: rclpy installs no signal handlers here.
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate, timeout: float, what: str):
        """Spin until predicate() is truthy and return its value; fail after `timeout` s."""
        return wait_until(predicate, timeout, what, lambda: self.executor.spin_once(timeout_sec=0.05))

    def wait_future(self, future, timeout: float, what: str):
        """Spin until `future` is done and return its result; fail after `timeout` s."""
        self.spin_until(future.done, timeout, what)
        return future.result()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def ros_node(request, ros_domain_id):
    name = "test_" + re.sub(r"\W", "_", request.node.name)[:40]
    node = RosNode(name, ros_domain_id)
    yield node
    node.close()
