"""The operator's client of a run over DDS: sends the signed run_deployment goal and the operator's
hold, resume and abort (OperatorRequests builds every request), follows the sequence state and events, and
hears actuators, coil and monitor, taking only messages signed by their senders (with a keystore).

One for every program that acts as the operator: `deploy-ros launch` (DeploymentSession shows
what it follows), `python -m deploy_ros.launcher.goal`, the soak and the system tests. Others add
their own handling of a followed topic with `follow`. The caller owns the rclpy context.
"""
from __future__ import annotations

import time
from collections import Counter
from typing import Callable

import rclpy
from deploy_ros_msgs.action import RunDeployment
from deploy_ros_msgs.msg import ActuatorStatus, CoilState, DivergenceReport, SequenceEvent, SequenceState
from deploy_ros_msgs.srv import OperatorCommand
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor

from deploy_ros.launcher.attempts import GOAL_ANSWER_S
from deploy_ros.launcher.readiness import ManagerState
from deploy_ros.launcher.requests import OperatorRequests
from deploy_ros.model import topics
from deploy_ros.model.sequence_state import SequenceStateFilter
from deploy_ros.model.timebase import nanoseconds_to_seconds
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.nodes.signing import SignedSubscription, actuator_principal
from deploy_ros.security.keys import COIL_MECHANISM, MONITOR, SEQUENCER, Keystore

COMMANDS = {"hold": topics.HOLD, "resume": topics.RESUME, "abort": topics.ABORT}
"""The OperatorCommand services by the command they carry."""


class OperatorClient:
    def __init__(self, context, name: str, keystore: Keystore | None = None, operator_key=None,
                 sequence_checksum: str | None = None):
        """Node `name` in `context`. `keystore`: the run's; with it only messages signed by their
        senders are taken, the others counted in `refused` by topic. `operator_key` signs the
        requests (None: unsigned). `sequence_checksum`: the sequence the sequencer runs; a state
        of another is refused (counted in `states_refused`), as is one out of order, stamped
        ahead or malformed, and the goal names it."""
        self.node = rclpy.create_node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.keystore = keystore
        self.requests = OperatorRequests(self.node, operator_key)
        self.sequence_checksum = sequence_checksum or ""
        self.state: SequenceState | None = None
        self.states_refused = 0
        self.refused: Counter = Counter()
        self.actuators: dict[str, ActuatorStatus] = {}
        self.coil: CoilState | None = None
        self.report: DivergenceReport | None = None
        self._states = SequenceStateFilter(sequence_checksum)
        self._followers: dict[str, list[Callable]] = {}
        self.node.create_subscription(SequenceEvent, topics.SEQUENCE_EVENTS.name,
                                      self._handler(topics.SEQUENCE_EVENTS, None), topic_qos(topics.SEQUENCE_EVENTS))
        for message_type, topic, note, sender in (
                (SequenceState, topics.SEQUENCE_STATE, self._note_state, SEQUENCER),
                (ActuatorStatus, topics.ACTUATOR_STATUS, self._note_actuator, actuator_principal),
                (CoilState, topics.COIL_STATE, self._note_coil, COIL_MECHANISM),
                (DivergenceReport, topics.DIVERGENCE, self._note_report, MONITOR)):
            self.signed_subscription(message_type, topic, sender, self._handler(topic, note))
        self.action = ActionClient(self.node, RunDeployment, topics.RUN_DEPLOYMENT.name)
        self._services = {verb: self.node.create_client(OperatorCommand, topic.name) for verb, topic in COMMANDS.items()}
        self.manager = ManagerState(self.node)
        self.goal_response = self._goal_result = None
        self.goal_sent_at = 0.0

    def now(self) -> float:
        """The client node's ROS clock, s."""
        return nanoseconds_to_seconds(self.node.get_clock().now().nanoseconds)

    def signed_subscription(self, message_type, topic, sender, callback) -> None:
        """Hand `callback` the messages of `topic` that `sender` signed (all of them without a keystore)."""
        SignedSubscription(self.node, message_type, topic, callback, self.keystore, sender, self.now, self)

    def reject(self, topic: str, reason: str) -> None:
        """A message not taken: not its sender's, replayed, stale or malformed."""
        self.refused[topic] += 1

    def follow(self, topic: topics.Topic, callback: Callable) -> None:
        """Also hand `callback` every message of a followed topic that this client takes."""
        self._followers.setdefault(topic.name, []).append(callback)

    def _handler(self, topic: topics.Topic, note):
        def handle(message) -> None:
            if note is not None and note(message) is False:
                return
            for callback in self._followers.get(topic.name, ()):
                callback(message)
        return handle

    def _note_state(self, message: SequenceState) -> bool:
        if self._states.admit(sequencing_msgs.sequence_state_view(message), self.now()) is not None:
            self.states_refused += 1
            return False
        self.state = message
        return True

    def _note_actuator(self, message: ActuatorStatus) -> None:
        self.actuators[message.actuator_id] = message

    def _note_coil(self, message: CoilState) -> None:
        self.coil = message

    def _note_report(self, message: DivergenceReport) -> None:
        self.report = message

    def forget_state(self) -> None:
        """The sequencer died: wait for the state of the next one."""
        self.state = None

    def spin(self, seconds: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    # ------------------------------------------------------------ requests

    def send_goal(self, step_mode: bool = False, feedback_callback=None):
        """Send a signed run_deployment goal for the followed sequence; the future of its answer."""
        self.goal_response = self.action.send_goal_async(self.requests.goal(step_mode, self.sequence_checksum),
                                                         feedback_callback=feedback_callback)
        self._goal_result = None
        self.goal_sent_at = time.monotonic()
        return self.goal_response

    def goal_result(self):
        """The future of the last goal's result once the goal was accepted, else None."""
        response = self.goal_response
        if response is None or not response.done() or not response.result().accepted:
            return None
        if self._goal_result is None:
            self._goal_result = response.result().get_result_async()
        return self._goal_result

    def goal_over(self) -> bool:
        """No goal of this client is waiting for its answer or running."""
        if self.goal_response is None or not self.goal_response.done():
            return self.goal_response is None
        result = self.goal_result()
        return result is None or result.done()

    def goal_lost(self) -> bool:
        """The last goal has had no answer for GOAL_ANSWER_S."""
        return (self.goal_response is not None and not self.goal_response.done()
                and time.monotonic() - self.goal_sent_at > GOAL_ANSWER_S)

    def forget_goal(self) -> None:
        """The sequencer died, or the goal was lost on the way: it will never answer."""
        self.goal_response = self._goal_result = None

    def command(self, verb: str, reason: str):
        """Request "hold", "resume" or "abort" (signed); the future of the answer (one sent before
        DDS matched the service is lost: ask again)."""
        return self._services[verb].call_async(self.requests.command(verb, reason))

    def close(self) -> None:
        self.executor.shutdown()
        self.action.destroy()
        self.node.destroy_node()
