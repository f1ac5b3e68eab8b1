"""The launch display on the operator's client: what `deploy-ros launch` shows while it waits for
the system and runs the deployment through /sequencer/run_deployment, and what the summary shows.

Node name `launcher` (docs/interfaces.md). The caller owns the rclpy context and the processes;
`supervise()` (passed in) reports child exits and returns a reason to give up, or None.
"""
from __future__ import annotations

import math
import time

from deploy_ros_msgs.msg import DivergenceReport, SequenceState, StructureConfiguration

from deploy_ros.launcher.attempts import END_STATES, GoalAttempts
from deploy_ros.launcher.client import OperatorClient
from deploy_ros.launcher.display import (
    SHOWN_EVENTS, Display, Outcome, Progress, event_line, mean_folds, name_of, worse_level)
from deploy_ros.launcher.readiness import wait_ready
from deploy_ros.launcher.silence import SequencerSilence
from deploy_ros.model import topics
from deploy_ros.model.messages import COIL_MOVING, CoilStatus, SequencerState
from deploy_ros.model.timebase import from_sec_nanosec
from deploy_ros.security.keys import PREDICTOR, Keystore


CATCH_UP_S = 6.0
"""After the sequencer was unheard during a run, how long past the result the launcher waits for
it to be heard again and for the run's last event: a reliable writer sends again what a reader
missed on its heartbeat (every 3 s in Fast DDS), and a result may come before the states and
events published while the link was down."""
RECORDER_MARGIN_S = 1.0
"""And then this long, for the recorder, before the nodes are stopped."""
WRITER_HEARTBEAT_S = 3.0
"""Fast DDS's heartbeat period of a reliable writer: within it of a link's return, every writer (not
only the sequencer's) has offered again what the recorder missed, so a run with a silence keeps the
recorder this long past the last one's end, and RECORDER_MARGIN_S more."""
END_EVENTS = ("COMPLETE", "ABORTED")
LATE_EVENT_S = 1.0
"""An event shown this much later than its stamp says so (one sent again after a link came back,
or a late joiner's history): its line's time is when it arrived."""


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
        self.attempts = GoalAttempts()
        self.silence = SequencerSilence()
        self._end_event_seen = False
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
        now = self.clock()
        self.attempts.on_state(SequencerState(message.state), from_sec_nanosec(message.header.stamp.sec,
                                                                               message.header.stamp.nanosec),
                               message.reason, now)
        p = self.progress
        self.sequence_id = message.sequence_id or self.sequence_id
        p.state, p.stage, p.step_index, p.step_count = message.state, message.stage, message.step_index, message.step_count
        p.step_id, p.step_kind, p.reason = message.step_id, message.step_kind, message.reason
        p.released_sets = tuple(message.released_sets)
        if message.step_id:
            self.step_names[message.step_index] = message.step_id
        p.note_step(self.elapsed())
        if message.state == SequenceState.HOLD:
            self._held_since = self._held_since if self._held_since is not None else now
        else:
            self._held_since = None
        silent_s = self.silence.heard(now)
        if silent_s is not None:
            self.display.line(f"[{self.elapsed():6.1f} s] sequencer heard again after {silent_s:.1f} s; now:")
            self.display.update(p, self.elapsed(), force=True)

    def _on_event(self, message) -> None:
        if message.code == "FIRE_SENT":
            self.progress.fires_sent += 1
        self._end_event_seen = self._end_event_seen or message.code in END_EVENTS
        if message.code in SHOWN_EVENTS:
            late_s = self.client.now() - from_sec_nanosec(message.header.stamp.sec, message.header.stamp.nanosec)
            self.display.line(event_line(self.elapsed(), message.severity, message.code, message.step_index,
                                         self.progress.step_count, message.step_id, message.actuator_id,
                                         message.detail)
                              + (f" [published {late_s:.1f} s before it arrived]" if late_s > LATE_EVENT_S else ""))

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
        silent_s = self.silence.went_silent(self.clock())
        if silent_s is not None:
            self.display.line(f"[{self.elapsed():6.1f} s] sequencer not heard for {silent_s:.1f} s: the link to it "
                              f"or the sequencer is lost; a running sequence goes on without the ground")
        self.display.update(self.progress, self.elapsed())

    def wait_ready(self, actuator_ids, timeout_s: float, supervise, stop_requested, recorders=()) -> str | None:
        """Show the wait for the run to be ready (launcher.readiness.wait_ready); the problem, or None."""
        def problem() -> str | None:
            return supervise() or ("interrupted before the deployment started" if stop_requested() else None)
        return wait_ready(self.client, actuator_ids, timeout_s, self.spin, problem, recorders, self.clock)

    def run(self, step_mode: bool, run_timeout_s: float, hold_timeout_s: float, supervise,
            stop_requested) -> Outcome:
        """Send the goal and follow it to its result, sending it again when it is lost
        (GoalAttempts), or give up; the Outcome."""
        attempts = self.attempts
        answers, results, accepted = {}, {}, {}  # by goal number: futures of the answer, of the result; handles

        def send(why: str) -> None:
            if why:
                self.display.line(f"[{self.elapsed():6.1f} s] {why}: sending the run_deployment goal again")
            answers[attempts.sent(self.clock())] = self.client.send_goal(step_mode)
            self._end_event_seen = False

        send("")
        run_deadline = None
        give_up = ""
        cancel_sent_at = None
        aborted_hold = False
        while True:
            self.spin()
            for number, future in [(n, f) for n, f in answers.items() if f.done()]:
                del answers[number]
                handle = future.result()
                attempts.answered(number, handle.accepted, from_sec_nanosec(handle.stamp.sec, handle.stamp.nanosec))
                if handle.accepted:
                    accepted[number], results[number] = handle, handle.get_result_async()
                    if run_deadline is None:
                        run_deadline = self.clock() + run_timeout_s
                        self.display.line(f"[{self.elapsed():6.1f} s] deployment started" + (
                            " in step mode (confirm each step with /sequencer/confirm_step)" if step_mode else ""))
            for number, future in [(n, f) for n, f in results.items() if f.done()]:
                del results[number]
                result = future.result().result
                if give_up or attempts.ends_run(result.final_state):
                    self.spin(0.0)
                    self._catch_up(result.final_state)
                    return self._outcome(result.success and not give_up, give_up or result.reason, result)
            if give_up:
                if self.clock() - cancel_sent_at > 5.0:
                    return self._outcome(False, give_up + " (no result from the sequencer after the cancel)")
                continue
            verdict = attempts.check(self.clock())
            if verdict.end:
                return self._outcome(verdict.deployed, verdict.end)
            if verdict.send:
                send(verdict.send)
            problem = supervise()
            if problem:
                return self._outcome(False, problem)
            if stop_requested():
                give_up = "interrupted (signal): deployment aborted"
            elif run_deadline is not None and self.clock() > run_deadline:
                give_up = f"not deployed within launcher.run_timeout_s = {run_timeout_s:g} s"
            if give_up:
                if not accepted:
                    return self._outcome(False, give_up)
                for handle in accepted.values():
                    handle.cancel_goal_async()
                cancel_sent_at = self.clock()
                continue
            held = self._held_since
            if (not aborted_hold and hold_timeout_s > 0 and held is not None
                    and self.clock() - held > hold_timeout_s):
                reason = (f"launcher: held for more than launcher.hold_timeout_s = {hold_timeout_s:g} s"
                          f" ({self.progress.reason})")
                self.display.line(f"[{self.elapsed():6.1f} s] {reason}: aborting")
                self.client.command("abort", reason)
                aborted_hold = True

    def _catch_up(self, final_state: int) -> None:
        """A result that came before what the sequencer published while it was unheard (it is still
        unheard, or the run's end event has not come): spin until they come, at most CATCH_UP_S.
        After that, or after any silence in the run, spin RECORDER_MARGIN_S more, and at least until
        WRITER_HEARTBEAT_S past the last silence's end, so that the display, the summary and the
        recording show what every writer sends again."""
        def behind() -> bool:
            return self.silence.silent or (final_state in END_STATES and not self._end_event_seen)
        if not behind() and not self.silence.silences:
            return
        if behind() and (self.silence.silences or self.silence.silent):
            self.display.line(f"[{self.elapsed():6.1f} s] the result came first: waiting up to {CATCH_UP_S:g} s for "
                              f"what the sequencer published while it was not heard")
        began = self.clock()
        while self.clock() - began < CATCH_UP_S and behind():
            self.spin()
        margin_end = self.clock() + RECORDER_MARGIN_S
        if self.silence.silences:
            margin_end = max(margin_end, self.silence.silences[-1][1] + WRITER_HEARTBEAT_S + RECORDER_MARGIN_S)
        while self.clock() < margin_end:
            self.spin()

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
            steps_completed=result.steps_completed if result is not None else 0, step_count=p.step_count,
            unheard=tuple((start - self.started, end - self.started) for start, end in self.silence.silences))
