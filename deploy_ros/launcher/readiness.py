"""When a run is ready for its goal, judged from what an OperatorClient hears: the one readiness
wait of `deploy-ros launch`, the soak and the system tests."""
from __future__ import annotations

import time

from deploy_ros_msgs.msg import DivergenceReport, SequenceState

from deploy_ros.launcher.progress import name_of
from deploy_ros.model import topics
from deploy_ros.model.messages import SequencerState

REFUSED_STATES = (SequenceState.IDLE, SequenceState.SAFE_HOLD, SequenceState.COMPLETE, SequenceState.ABORTED)
"""Sequencer states in which a run will not become ready by waiting."""


def missing(client, actuator_ids, recorders=()) -> list[str]:
    """What the run still lacks: the sequencer READY with its action server, a status of every
    actuator of `actuator_ids`, the coil's state, a monitor verdict other than STALE, and every
    node of `recorders` subscribed to the events (so the record misses none)."""
    out = []
    subscribed = {info.node_name for info in client.node.get_subscriptions_info_by_topic(topics.SEQUENCE_EVENTS.name)}
    if set(recorders) - subscribed:
        out.append("recorder " + ", ".join(sorted(set(recorders) - subscribed)) + " subscribed")
    if client.state is None or client.state.state != SequenceState.READY:
        out.append("sequencer state READY")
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
        reason = problem()
        if reason:
            return reason
        state = client.state
        if state is not None and state.state in REFUSED_STATES:
            return (f"sequencer is {name_of(SequencerState, state.state)}, not READY"
                    + (f": {state.reason}" if state.reason else ""))
        lacking = missing(client, actuator_ids, recorders)
        if not lacking:
            return None
        if clock() > deadline:
            return f"not ready after {timeout_s:g} s: waiting for {'; '.join(lacking)}"
