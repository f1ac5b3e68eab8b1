"""Managed nodes in tests: a test that starts nodes by themselves brings them up through their
standard lifecycle services (lifecycle_msgs), from the test's node, as the lifecycle manager does.

    spawn([sys.executable, "-m", "deploy_ros.nodes.monitor"])
    bring_up(ros_node, "monitor")                      # configure, then activate
    assert transition(ros_node, "monitor", "deactivate") and state(ros_node, "monitor") == "inactive"

A test that needs the manager itself starts it with deploy_ros.nodes.lifecycle_manager.manager_command.
"""
import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState

TRANSITIONS = {"configure": Transition.TRANSITION_CONFIGURE, "activate": Transition.TRANSITION_ACTIVATE,
               "deactivate": Transition.TRANSITION_DEACTIVATE, "cleanup": Transition.TRANSITION_CLEANUP}


def _call(ros_node, service_type, name: str, request, timeout: float, resend_s: float | None = None):
    """The answer of service `name`; with resend_s an idempotent request is sent again every
    resend_s (one sent to a restarted node before its new server matched is lost)."""
    client = ros_node.node.create_client(service_type, name)
    try:
        ros_node.spin_until(client.service_is_ready, timeout, f"{name} available")
        if resend_s is None:
            return ros_node.wait_future(client.call_async(request), timeout, f"{name} answered")
        futures = []

        def answered():
            if not futures or time.monotonic() - futures[-1][0] > resend_s:
                futures.append((time.monotonic(), client.call_async(request)))
            return next((future.result() for _, future in futures if future.done()), None)
        return ros_node.spin_until(answered, timeout, f"{name} answered")
    finally:
        ros_node.node.destroy_client(client)


def state(ros_node, node: str, timeout: float = 30.0) -> str:
    """The label of the node's lifecycle state ("unconfigured", "inactive", "active", ...)."""
    return _call(ros_node, GetState, f"/{node}/get_state", GetState.Request(), timeout,
                 resend_s=2.0).current_state.label


def transition(ros_node, node: str, name: str, timeout: float = 30.0) -> bool:
    """Whether the node accepted lifecycle transition `name` (configure, activate, deactivate, cleanup).

    A change of state is not sent again, so the node is first heard answering get_state: a request
    sent as soon as a new server is seen can be lost while its reply path is still matching."""
    state(ros_node, node, timeout)
    request = ChangeState.Request(transition=Transition(id=TRANSITIONS[name], label=name))
    return _call(ros_node, ChangeState, f"/{node}/change_state", request, timeout).success


def bring_up(ros_node, *nodes: str, timeout: float = 30.0) -> None:
    """Configure, then activate each node, in order; fail naming the node that refused."""
    for node in nodes:
        for name in ("configure", "activate"):
            assert transition(ros_node, node, name, timeout), f"{node} refused to {name}"
