"""When the system is up and a run is ready for its goal.

The system is up when the lifecycle manager (deploy_ros.nodes.lifecycle_manager) is ACTIVE, which
it is exactly while every managed node is ACTIVE: the one readiness question, which flight
software asks too (`/lifecycle_manager/get_state`). A run is ready for its goal once, beyond
that, the sequencer, actuators, coil and monitor have been heard (`missing`): the one readiness
wait of `deploy-ros launch`, the soak, the goal sender of `ros2 launch` and the system tests."""
from __future__ import annotations

import time

from deploy_ros_msgs.msg import DivergenceReport, SequenceState
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState

from deploy_ros.launcher.display import name_of
from deploy_ros.model import topics
from deploy_ros.model.messages import SequencerState
from deploy_ros.nodes.qos import topic_qos

MANAGER = "lifecycle_manager"
"""The lifecycle manager's node name in every launch config."""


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


GOAL_STATES = (SequenceState.READY, SequenceState.ABORTED)
"""Sequencer states a goal can start from: READY, and ABORTED, where the goal gets a new core over
the journal that goes on from it (the sequencer of another host outlives a ground launch that
ended in an abort; launching the ground station again is how its operator goes on)."""
REFUSED_STATES = (SequenceState.IDLE, SequenceState.SAFE_HOLD, SequenceState.COMPLETE)
"""Sequencer states in which a run will not become ready by waiting."""


def missing(client, actuator_ids, recorders=()) -> list[str]:
    """What the run still lacks: the lifecycle manager ACTIVE (as last polled), the sequencer in
    a GOAL_STATES state with its action server, a status of every actuator of `actuator_ids`, the coil's state,
    a monitor verdict other than STALE, and every node of `recorders` subscribed to the events
    (so the record misses none)."""
    out = [] if client.manager.active else [f"every node ACTIVE ({client.manager.reason})"]
    subscribed = {info.node_name for info in client.node.get_subscriptions_info_by_topic(topics.SEQUENCE_EVENTS.name)}
    if set(recorders) - subscribed:
        out.append("recorder " + ", ".join(sorted(set(recorders) - subscribed)) + " subscribed")
    if client.state is None or client.state.state not in GOAL_STATES:
        out.append("sequencer state READY or ABORTED")
    if not client.action.server_is_ready():
        out.append("the run_deployment action server")
    absent = sorted(set(actuator_ids) - set(client.actuators))
    if absent:
        out.append("status of actuators " + ", ".join(absent))
    if client.coil is None:
        out.append("coil mechanism state")
    if client.report is None:
        out.append("a monitor report")
    elif client.report.level == DivergenceReport.STALE:
        out.append(f"a monitor verdict other than STALE ({client.report.summary})")
    return out


def wait_ready(client, actuator_ids, timeout_s: float, spin, problem, recorders=(), clock=time.monotonic) -> str | None:
    """spin() until nothing is `missing`; the reason it gives up, or None once ready. Gives up on
    problem() (a reason, or None), on a sequencer state of REFUSED_STATES, or after `timeout_s`."""
    deadline = clock() + timeout_s
    while True:
        spin()
        client.manager.poll()
        reason = problem()
        if reason:
            return reason
        state = client.state
        if state is not None and state.state in REFUSED_STATES:
            return (f"sequencer is {name_of(SequencerState, state.state)}, not READY or ABORTED"
                    + (f": {state.reason}" if state.reason else ""))
        lacking = missing(client, actuator_ids, recorders)
        if not lacking:
            return None
        if clock() > deadline:
            return f"not ready after {timeout_s:g} s: waiting for {'; '.join(lacking)}"
