"""The launcher's ROS side: follows the system's topics, waits until every node reports, runs
the deployment through /sequencer/run_deployment and collects what the summary shows.

Node name `launcher` (docs/interfaces.md). The caller owns the rclpy context and the processes;
`supervise()` (passed in) reports child exits and returns a reason to give up, or None.
"""
from __future__ import annotations

import math
import time
from collections import Counter

import rclpy
from deploy_ros_msgs.action import RunDeployment
from deploy_ros_msgs.msg import (
    ActuatorStatus, CoilState, DivergenceReport, SequenceEvent, SequenceState, StructureConfiguration)
from deploy_ros_msgs.srv import OperatorCommand
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor

from deploy_ros.launcher.operator import StaleHoldResumer
from deploy_ros.launcher.progress import (
    SHOWN_EVENTS, Display, Outcome, Progress, event_line, mean_folds, name_of, worse_level)
from deploy_ros.launcher.requests import OperatorRequests
from deploy_ros.model import topics
from deploy_ros.model.messages import COIL_MOVING, CoilStatus, SequencerState
from deploy_ros.model.timebase import nanoseconds_to_seconds
from deploy_ros.nodes import translate
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.nodes.signing import SignedSubscription, actuator_principal
from deploy_ros.security.keys import COIL_MECHANISM, MONITOR, PREDICTOR, SEQUENCER, Keystore
from deploy_ros.sequencing.follower import SequenceStateFilter

READY, COMPLETE = SequenceState.READY, SequenceState.COMPLETE
REFUSED_STATES = (SequenceState.IDLE, SequenceState.SAFE_HOLD, SequenceState.COMPLETE, SequenceState.ABORTED)


class DeploymentSession:
    def __init__(self, context, display: Display, sequence_checksum: str | None = None, clock=time.monotonic,
                 keystore: Keystore | None = None, operator_key=None):
        """`sequence_checksum`: the sequence the sequencer runs; a state of another is refused
        (counted in `states_refused`, not shown), as is one out of order, stamped ahead or malformed,
        and the goal names it. `keystore`: the run's; with it only messages signed by their senders
        are shown, and the others counted in `refused` by topic. `operator_key`: signs the goal,
        resume and abort (None: unsigned)."""
        self.context = context
        self.display = display
        self.clock = clock
        self.started = clock()
        self.node = rclpy.create_node("launcher", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.progress = Progress()
        self.sequence_id = ""
        self.step_names: dict[int, str] = {}
        self.actuators_seen: set[str] = set()
        self.coil_seen = False
        self.divergence_seen = False
        self._state_msg: SequenceState | None = None
        self._states = SequenceStateFilter(sequence_checksum)
        self._sequence_checksum = sequence_checksum or ""
        self.states_refused = 0
        self._held_since: float | None = None
        self.refused: Counter = Counter()
        node = self.node
        node.create_subscription(SequenceEvent, topics.SEQUENCE_EVENTS.name, self._on_event,
                                 topic_qos(topics.SEQUENCE_EVENTS))
        for message_type, topic, callback, sender in (
                (SequenceState, topics.SEQUENCE_STATE, self._on_state, SEQUENCER),
                (ActuatorStatus, topics.ACTUATOR_STATUS, self._on_actuator, actuator_principal),
                (CoilState, topics.COIL_STATE, self._on_coil, COIL_MECHANISM),
                (StructureConfiguration, topics.EXPECTED_CONFIGURATION, self._on_expected, PREDICTOR),
                (DivergenceReport, topics.DIVERGENCE, self._on_divergence, MONITOR)):
            SignedSubscription(node, message_type, topic, callback, keystore, sender, self._ros_now, self)
        self.action = ActionClient(node, RunDeployment, topics.RUN_DEPLOYMENT.name)
        self.abort_client = node.create_client(OperatorCommand, topics.ABORT.name)
        self.resume_client = node.create_client(OperatorCommand, topics.RESUME.name)
        self.requests = OperatorRequests(node, operator_key)
        self._report_at: float | None = None

    def _ros_now(self) -> float:
        return nanoseconds_to_seconds(self.node.get_clock().now().nanoseconds)

    def reject(self, topic: str, reason: str) -> None:
        """A message not shown: not its sender's, replayed, stale or malformed."""
        self.refused[topic] += 1

    def elapsed(self) -> float:
        return self.clock() - self.started

    def close(self) -> None:
        self.executor.shutdown()
        self.action.destroy()
        self.node.destroy_node()

    # ------------------------------------------------------------ subscriptions

    def _on_state(self, message: SequenceState) -> None:
        if self._states.admit(translate.sequence_state_view(message),
                              self._ros_now()) is not None:
            self.states_refused += 1
            return
        p = self.progress
        self._state_msg = message
        self.sequence_id = message.sequence_id or self.sequence_id
        p.state, p.stage, p.step_index, p.step_count = message.state, message.stage, message.step_index, message.step_count
        p.step_id, p.step_kind, p.reason = message.step_id, message.step_kind, message.reason
        p.released_sets = tuple(message.released_sets)
        if message.step_id:
            self.step_names[message.step_index] = message.step_id
        p.note_step(self.elapsed())
        if message.state == SequenceState.HOLD:
            self._held_since = self._held_since if self._held_since is not None else self.clock()
        else:
            self._held_since = None

    def _on_event(self, message: SequenceEvent) -> None:
        if message.code == "FIRE_SENT":
            self.progress.fires_sent += 1
        if message.code in SHOWN_EVENTS:
            self.display.line(event_line(self.elapsed(), message.severity, message.code, message.step_index,
                                         self.progress.step_count, message.step_id, message.actuator_id,
                                         message.detail))

    def _on_actuator(self, message: ActuatorStatus) -> None:
        self.actuators_seen.add(message.actuator_id)
        self.progress.actuators[message.actuator_id] = (message.set_id, message.state)

    def _on_coil(self, message: CoilState) -> None:
        self.coil_seen = True
        p = self.progress
        p.coil_state, p.extension, p.cord_tension_n = message.state, message.extension, message.cord_tension_n

    def _on_expected(self, message: StructureConfiguration) -> None:
        self.progress.folds = mean_folds((sq.square, sq.inner_fold_deg, sq.outer_fold_deg) for sq in message.squares)
        same_step = message.step_index == self.progress.step_index
        self.progress.step_progress = message.step_progress if same_step else math.nan

    def _on_divergence(self, message: DivergenceReport) -> None:
        self.divergence_seen = True
        self._report_at = self.clock()
        p = self.progress
        p.divergence_level, p.divergence_summary = message.level, message.summary
        if p.state is not None and p.state not in (SequenceState.IDLE, SequenceState.READY):
            p.worst_level = worse_level(p.worst_level, message.level)

    # ------------------------------------------------------------ phases

    def spin(self, seconds: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=seconds)
        self.display.update(self.progress, self.elapsed())

    def wait_ready(self, actuator_ids, timeout_s: float, supervise, stop_requested, recorders=()) -> str | None:
        """Spin until the sequencer is READY with its action server, every actuator has reported,
        the coil reports, the monitor gives a verdict other than STALE and every node named in
        `recorders` subscribes to the events (so the record misses none); the problem, or None."""
        deadline = self.clock() + timeout_s
        while True:
            self.spin()
            problem = supervise()
            if problem:
                return problem
            if stop_requested():
                return "interrupted before the deployment started"
            state = self._state_msg
            if state is not None and state.state in REFUSED_STATES:
                return (f"sequencer is {name_of(SequencerState, state.state)}, not READY"
                        + (f": {state.reason}" if state.reason else ""))
            missing = self._missing(actuator_ids, recorders)
            if not missing:
                return None
            if self.clock() > deadline:
                return f"not ready after {timeout_s:g} s: waiting for {'; '.join(missing)}"

    def _missing(self, actuator_ids, recorders) -> list[str]:
        missing = []
        subscribed = {info.node_name for info in self.node.get_subscriptions_info_by_topic(topics.SEQUENCE_EVENTS.name)}
        if set(recorders) - subscribed:
            missing.append("recorder " + ", ".join(sorted(set(recorders) - subscribed)) + " subscribed")
        if self._state_msg is None or self._state_msg.state != READY:
            missing.append("sequencer state READY")
        if not self.action.server_is_ready():
            missing.append("the run_deployment action server")
        absent = sorted(set(actuator_ids) - self.actuators_seen)
        if absent:
            missing.append("status of actuators " + ", ".join(absent))
        if not self.coil_seen:
            missing.append("coil mechanism state")
        if not self.divergence_seen:
            missing.append("a monitor report")
        elif self.progress.divergence_level == DivergenceReport.STALE:
            missing.append(f"a monitor verdict other than STALE ({self.progress.divergence_summary})")
        return missing

    def run(self, step_mode: bool, run_timeout_s: float, hold_timeout_s: float, resume_stale_after_s: float,
            supervise, stop_requested) -> Outcome:
        """Send the goal and follow it to its result (or give up); the Outcome."""
        send = self.action.send_goal_async(self.requests.goal(step_mode, self._sequence_checksum))
        deadline = self.clock() + 10.0
        while not send.done():
            self.spin()
            if self.clock() > deadline:
                return self._outcome(False, "the run_deployment goal was not answered within 10 s")
        goal = send.result()
        if not goal.accepted:
            return self._outcome(False, "the sequencer rejected the run_deployment goal")
        self.display.line(f"[{self.elapsed():6.1f} s] deployment started"
                          f"{' in step mode (confirm each step with /sequencer/confirm_step)' if step_mode else ''}")
        result_future = goal.get_result_async()
        run_deadline = self.clock() + run_timeout_s
        give_up = ""
        cancel_sent_at = None
        aborted_hold = False
        resumer = StaleHoldResumer(resume_stale_after_s)
        while not result_future.done():
            self.spin()
            if not give_up:
                problem = supervise()
                if problem:
                    return self._outcome(False, problem)
                if stop_requested():
                    give_up = "interrupted (signal): deployment aborted"
                elif self.clock() > run_deadline:
                    give_up = f"not deployed within launcher.run_timeout_s = {run_timeout_s:g} s"
                if give_up:
                    goal.cancel_goal_async()
                    cancel_sent_at = self.clock()
                held = self._held_since
                age = self.clock() - self._report_at if self._report_at is not None else float("inf")
                if resumer.update(self.clock(), held is not None, self.progress.reason,
                                  self.progress.divergence_level, age) and not give_up and not aborted_hold:
                    self.display.line(f"[{self.elapsed():6.1f} s] launcher: the monitor is OK again for "
                                      f"{resume_stale_after_s:g} s after a STALE hold: resuming")
                    self.resume_client.call_async(self.requests.command("resume", "launcher: monitor OK again"))
                if (not give_up and not aborted_hold and hold_timeout_s > 0 and held is not None
                        and self.clock() - held > hold_timeout_s):
                    reason = (f"launcher: held for more than launcher.hold_timeout_s = {hold_timeout_s:g} s"
                              f" ({self.progress.reason})")
                    self.display.line(f"[{self.elapsed():6.1f} s] {reason}: aborting")
                    self.abort_client.call_async(self.requests.command("abort", reason))
                    aborted_hold = True
            elif self.clock() - cancel_sent_at > 5.0:
                return self._outcome(False, give_up + " (no result from the sequencer after the cancel)")
        result = result_future.result().result
        self.spin(0.0)
        return self._outcome(result.success and not give_up, give_up or result.reason, result)

    def wait_coil_at_rest(self, timeout_s: float, stop_requested) -> None:
        """After a run that did not deploy: spin until the coil reports it is not moving (its STOP
        carried out), so that nodes and recording are stopped on the safe state; at most `timeout_s`."""
        if self.progress.coil_state not in COIL_MOVING or timeout_s <= 0:
            return
        self.display.line(f"[{self.elapsed():6.1f} s] waiting up to {timeout_s:g} s for the coil to come to rest")
        deadline = self.clock() + timeout_s
        while self.progress.coil_state in COIL_MOVING and self.clock() < deadline and not stop_requested():
            self.spin()
        state = name_of(CoilStatus, self.progress.coil_state)
        self.display.line(f"[{self.elapsed():6.1f} s] coil {state}"
                          + (f": still moving after {timeout_s:g} s" if self.progress.coil_state in COIL_MOVING else ""))

    def _outcome(self, deployed: bool, reason: str, result=None) -> Outcome:
        self.display.update(self.progress, self.elapsed())
        self.display.finish()
        p = self.progress
        return Outcome(
            deployed=deployed, reason=reason, elapsed_s=self.elapsed(), sequence_id=self.sequence_id,
            final_state=name_of(SequencerState, result.final_state if result is not None else (p.state or 0)),
            released_sets=tuple(result.released_sets) if result is not None else p.released_sets,
            steps_completed=result.steps_completed if result is not None else 0, step_count=p.step_count)
