"""The launch display on the operator's client: what `deploy-ros launch` shows while it waits for
the system and runs the deployment through /sequencer/run_deployment, and what the summary shows.

Node name `launcher` (docs/interfaces.md). The caller owns the rclpy context and the processes;
`supervise()` (passed in) reports child exits and returns a reason to give up, or None.
"""
from __future__ import annotations

import math
import time

from deploy_ros_msgs.msg import DivergenceReport, SequenceState, StructureConfiguration

from deploy_ros.launcher.client import OperatorClient
from deploy_ros.launcher.display import (
    SHOWN_EVENTS, Display, Outcome, Progress, event_line, mean_folds, name_of, worse_level)
from deploy_ros.launcher.readiness import wait_ready
from deploy_ros.model import topics
from deploy_ros.model.messages import COIL_MOVING, CoilStatus, SequencerState
from deploy_ros.security.keys import PREDICTOR, Keystore


class DeploymentSession:
    def __init__(self, context, display: Display, sequence_checksum: str | None = None, clock=time.monotonic,
                 keystore: Keystore | None = None, operator_key=None):
        """The launcher's OperatorClient (`sequence_checksum`, `keystore`, `operator_key`: its
        arguments) and what `display` shows of it: only messages the client takes are shown."""
        self.display = display
        self.clock = clock
        self.started = clock()
        self.client = OperatorClient(context, "launcher", keystore, operator_key, sequence_checksum)
        self.progress = Progress()
        self.sequence_id = ""
        self.step_names: dict[int, str] = {}
        self._held_since: float | None = None
        client = self.client
        for topic, callback in ((topics.SEQUENCE_STATE, self._on_state), (topics.SEQUENCE_EVENTS, self._on_event),
                                (topics.ACTUATOR_STATUS, self._on_actuator), (topics.COIL_STATE, self._on_coil),
                                (topics.DIVERGENCE, self._on_divergence)):
            client.follow(topic, callback)
        client.signed_subscription(StructureConfiguration, topics.EXPECTED_CONFIGURATION, PREDICTOR, self._on_expected)

    def elapsed(self) -> float:
        return self.clock() - self.started

    def close(self) -> None:
        self.client.close()

    # ------------------------------------------------------------ subscriptions

    def _on_state(self, message: SequenceState) -> None:
        p = self.progress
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

    def _on_event(self, message) -> None:
        if message.code == "FIRE_SENT":
            self.progress.fires_sent += 1
        if message.code in SHOWN_EVENTS:
            self.display.line(event_line(self.elapsed(), message.severity, message.code, message.step_index,
                                         self.progress.step_count, message.step_id, message.actuator_id,
                                         message.detail))

    def _on_actuator(self, message) -> None:
        self.progress.actuators[message.actuator_id] = (message.set_id, message.state)

    def _on_coil(self, message) -> None:
        p = self.progress
        p.coil_state, p.extension, p.cord_tension_n = message.state, message.extension, message.cord_tension_n

    def _on_expected(self, message: StructureConfiguration) -> None:
        self.progress.folds = mean_folds((sq.square, sq.inner_fold_deg, sq.outer_fold_deg) for sq in message.squares)
        same_step = message.step_index == self.progress.step_index
        self.progress.step_progress = message.step_progress if same_step else math.nan

    def _on_divergence(self, message: DivergenceReport) -> None:
        p = self.progress
        p.divergence_level, p.divergence_summary = message.level, message.summary
        if p.state is not None and p.state not in (SequenceState.IDLE, SequenceState.READY):
            p.worst_level = worse_level(p.worst_level, message.level)

    # ------------------------------------------------------------ phases

    def spin(self, seconds: float = 0.05) -> None:
        self.client.spin(seconds)
        self.display.update(self.progress, self.elapsed())

    def wait_ready(self, actuator_ids, timeout_s: float, supervise, stop_requested, recorders=()) -> str | None:
        """Show the wait for the run to be ready (launcher.readiness.wait_ready); the problem, or None."""
        def problem() -> str | None:
            return supervise() or ("interrupted before the deployment started" if stop_requested() else None)
        return wait_ready(self.client, actuator_ids, timeout_s, self.spin, problem, recorders, self.clock)

    def run(self, step_mode: bool, run_timeout_s: float, hold_timeout_s: float, supervise,
            stop_requested) -> Outcome:
        """Send the goal and follow it to its result (or give up); the Outcome."""
        send = self.client.send_goal(step_mode)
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
        result_future = self.client.goal_result()
        run_deadline = self.clock() + run_timeout_s
        give_up = ""
        cancel_sent_at = None
        aborted_hold = False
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
                if (not give_up and not aborted_hold and hold_timeout_s > 0 and held is not None
                        and self.clock() - held > hold_timeout_s):
                    reason = (f"launcher: held for more than launcher.hold_timeout_s = {hold_timeout_s:g} s"
                              f" ({self.progress.reason})")
                    self.display.line(f"[{self.elapsed():6.1f} s] {reason}: aborting")
                    self.client.command("abort", reason)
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
