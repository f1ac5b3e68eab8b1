"""The lifecycle manager over real DDS: it brings managed nodes up in order and is ACTIVE only
while all are; it stays out of ACTIVE, naming the node and its reason, when one refuses to
configure; it leaves ACTIVE when a managed node is killed and comes back when it is restarted;
and the launcher's readiness question (launcher/readiness.py) reads it."""
import signal
import sys

import pytest
import yaml

from lifecycle_harness import state
from system_harness import STRUCTURE
from deploy_ros.launcher.readiness import ManagerState, wait_active
from deploy_ros.nodes.lifecycle_manager import manager_command

NODES = ("coil_mechanism", "hairpin_actuator")


def _nodes(spawn, tmp_path, names=NODES, **params):
    """Processes of `names` (UNCONFIGURED), each with its parameters of `params` (node: {name: value})."""
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({name: {"ros__parameters": params.get(name, {})} for name in NODES}))
    return {name: spawn([sys.executable, "-m", f"deploy_ros.nodes.{name}", "--ros-args", "--params-file",
                         str(STRUCTURE), "--params-file", str(path)], name=name) for name in names}


def _manager(spawn):
    return spawn(manager_command(sys.executable, *NODES, check_period_s=0.5, check_timeout_s=1.0, retry_period_s=1.0),
                 name="lifecycle_manager")


@pytest.fixture
def readiness(ros_node):
    return ManagerState(ros_node.node)


def _until(ros_node, readiness, active: bool, timeout: float, what: str):
    ros_node.spin_until(lambda: readiness.poll() == active, timeout, what)


def test_the_manager_brings_the_nodes_up_and_is_active_only_once_all_are(tmp_path, spawn, ros_node, readiness):
    from diagnostic_msgs.msg import DiagnosticArray

    diagnostics = []
    ros_node.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    _nodes(spawn, tmp_path)
    _manager(spawn)
    assert wait_active(ros_node.node, lambda: ros_node.executor.spin_once(timeout_sec=0.05), 60) is None
    assert [state(ros_node, name) for name in NODES] == ["active", "active"]
    ros_node.spin_until(lambda: any(s.name == "lifecycle_manager" and s.message == "every managed node ACTIVE"
                                    for array in diagnostics for s in array.status), 10, "the manager's diagnostics")
    statuses = {s.name: s.message for s in diagnostics[-1].status}
    assert statuses["lifecycle_manager: coil_mechanism"] == statuses["lifecycle_manager: hairpin_actuator"] == "active"


def test_a_node_that_refuses_to_configure_keeps_the_manager_out_of_active_with_its_reason(
        tmp_path, spawn, ros_node, readiness):
    _nodes(spawn, tmp_path, hairpin_actuator={"arm_window_s": -1.0})
    manager = _manager(spawn)
    manager.wait_for_output(r"not active: hairpin_actuator: configure failed: parameter arm_window_s = -1.0", 60)
    ros_node.spin_until(lambda: "hairpin_actuator: configure failed: parameter arm_window_s" in readiness.reason,
                        10, "the reason in the manager's diagnostics")
    # not ACTIVE: inactive, or activating while it tries again (autostart)
    assert not readiness.poll() and state(ros_node, "lifecycle_manager") in ("inactive", "activating")
    # the node before it is left as it was brought up; the one that failed changed nothing
    assert state(ros_node, "coil_mechanism") == "active" and state(ros_node, "hairpin_actuator") == "unconfigured"
    reason = wait_active(ros_node.node, lambda: ros_node.executor.spin_once(timeout_sec=0.05), 3)
    assert reason.startswith("not ready after 3 s: hairpin_actuator: configure failed: parameter arm_window_s")


def test_the_manager_leaves_active_when_a_node_is_killed_and_is_back_once_it_is_restarted(
        tmp_path, spawn, ros_node, readiness):
    children = _nodes(spawn, tmp_path)
    _manager(spawn)
    _until(ros_node, readiness, True, 60, "the manager ACTIVE")
    children["hairpin_actuator"].signal_group(signal.SIGKILL)
    _until(ros_node, readiness, False, 20, "the manager out of ACTIVE")
    ros_node.spin_until(lambda: "hairpin_actuator: no answer to get_state (was active)" in readiness.reason, 10,
                        "the lost node named")
    assert state(ros_node, "coil_mechanism") == "active"  # the others are left running
    _nodes(spawn, tmp_path, names=("hairpin_actuator",))  # as its supervisor restarts it: UNCONFIGURED
    _until(ros_node, readiness, True, 60, "the manager ACTIVE again")
    assert state(ros_node, "hairpin_actuator") == "active"
