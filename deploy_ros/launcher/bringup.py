"""The system's readiness, as the lifecycle manager (deploy_ros.nodes.lifecycle_manager) states
it: its own lifecycle state is ACTIVE exactly while every managed node is ACTIVE."""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState

from deploy_ros.model import topics
from deploy_ros.nodes.qos import topic_qos

MANAGER = "lifecycle_manager"


class ManagerState:
    """Asks /<manager>/get_state from `node` (each `poll()`, one request at a time) and keeps
    the manager's newest reason from its /diagnostics status."""

    def __init__(self, node, manager: str = MANAGER):
        self.manager = manager
        self.active = False
        self.reason = f"no answer from /{manager}/get_state yet"
        self._client = node.create_client(GetState, f"/{manager}/get_state")
        self._pending = None
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, self._on_diagnostics,
                                 topic_qos(topics.DIAGNOSTICS))

    def poll(self) -> bool:
        """Whether the manager last said ACTIVE; sends the next question once the last is answered."""
        if self._pending is not None and self._pending.done():
            state = self._pending.result().current_state
            self.active = state.id == State.PRIMARY_STATE_ACTIVE
            if not self.active and self.reason.startswith("no answer"):
                self.reason = f"{self.manager} is {state.label}"
            self._pending = None
        if self._pending is None and self._client.service_is_ready():
            self._pending = self._client.call_async(GetState.Request())
        return self.active

    def _on_diagnostics(self, array: DiagnosticArray) -> None:
        for status in array.status:
            if status.name == self.manager and status.message:
                self.reason = status.message


def wait_active(node, spin_once, timeout_s: float, manager: str = MANAGER) -> str | None:
    """Spin (spin_once(), the caller's executor) until the manager is ACTIVE: None, or after
    timeout_s why not (the manager's reason, naming the node that is not up)."""
    state = ManagerState(node, manager)
    deadline = time.monotonic() + timeout_s
    while not state.poll():
        if time.monotonic() > deadline:
            return f"not ready after {timeout_s:g} s: {state.reason}"
        spin_once()
    return None
