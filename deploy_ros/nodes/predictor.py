"""Kinematic predictor node: streams the expected configuration of every arm and square loop."""
from __future__ import annotations

import math

import rclpy
import numpy as np
from deploy_ros_msgs.msg import ActuatorStatus, SequenceState, StructureConfiguration
from rclpy.node import Node

from deploy_ros import interfaces
from deploy_ros.nodes import translate
from deploy_ros.nodes.common import InputRejections, NodeClock
from deploy_ros.nodes.convert import time_msg, to_message
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.nodes.runner import run_node
from deploy_ros.nodes.structure_params import declare_plan
from deploy_ros.sequencing.follower import SequenceStateFilter
from deploy_ros.sequencing.liveness import ReleaseInstants


class PredictorNode(Node):
    """Expected configuration along the running sequence, from the kinematics core.

    Subscribes: /deploy/sequence_state (deploy_ros_msgs/SequenceState): step, stage, state;
        /deploy/actuator_status (deploy_ros_msgs/ActuatorStatus): when each arm's hairpin released.
    Publishes: /deploy/expected_configuration (deploy_ros_msgs/StructureConfiguration) at rate_hz;
        step_progress = 1 once the step's nominal end configuration is reached;
        /deploy/input_rejections (deploy_ros_msgs/InputRejection): every state refused (of
        another sequence, a step out of range, a bad stamp).
    Parameters: rate_hz (float, 50.0); release_duration_s (float, 2.0: nominal snap duration);
        timing (string, "nominal": smoothstep over release_duration_s, as the mock plant moves;
        "dynamics": the reduced-order dynamics of deploy_ros.dynamics, nominal material properties);
        sequence_file (string); structure.* (see config/prototype_1p7m.yaml).
    Each arm's clock in a release step starts at the stamp of its hairpin's RELEASED status (the
    instant the structure starts to move), or, for an arm whose status has not arrived, when the
    step's stage becomes SETTLING (every hairpin acknowledged released); the fold progress then
    follows deploy_ros.prediction.plan's timing profile. Its times are all stamps (ROS clock):
    the prediction is matched with measurements by stamp, from release instants that are stamps;
    only the timer runs on the steady clock (NodeClock).
    """

    def __init__(self):
        super().__init__("predictor")
        self._time = NodeClock(self)
        rate = self.declare_parameter("rate_hz", 50.0).value
        if not (math.isfinite(rate) and 0 < rate <= 1000):
            raise ValueError(f"rate_hz must be in (0, 1000], got {rate}")
        self.plan, self.sequence = declare_plan(self)
        timing = self.declare_parameter("timing", "nominal").value
        if timing != "nominal":
            self.plan = self.plan.with_timing(timing)
        self._states = SequenceStateFilter(self.sequence.checksum)
        self._rejections = InputRejections(self)
        self._step_index = 0
        self._released_at: float | None = None
        self._releases = ReleaseInstants(self.sequence.actuator_sets)
        self._complete = False
        self._last_key, self._last_msg = None, None
        self._pub = self.create_publisher(StructureConfiguration, interfaces.EXPECTED_CONFIGURATION.name,
                                          topic_qos(interfaces.EXPECTED_CONFIGURATION))
        self.create_subscription(SequenceState, interfaces.SEQUENCE_STATE.name, self._on_state,
                                 topic_qos(interfaces.SEQUENCE_STATE))
        self.create_subscription(ActuatorStatus, interfaces.ACTUATOR_STATUS.name, self._on_status,
                                 topic_qos(interfaces.ACTUATOR_STATUS))
        self._time.create_timer(1.0 / rate, self._publish)

    def _on_status(self, msg: ActuatorStatus) -> None:
        reason, _ = self._releases.update(translate.actuator_status(msg), self._time.stamp())
        if reason is not None:
            self._rejections.reject(interfaces.ACTUATOR_STATUS.name, reason)

    def _arm_release_times(self):
        """Per arm, when the current release step's hairpin released (NaN: not yet), or None."""
        step = self.plan.steps[self._step_index] if self._step_index < len(self.plan.steps) else None
        if step is None or step.kind != "release":
            return None
        fallback = np.nan if self._released_at is None else self._released_at
        instants = (self._releases.instant(actuator) for actuator in self.sequence.actuator_sets[step.set_id])
        return np.array([fallback if t is None else t for t in instants])

    def _on_state(self, msg: SequenceState) -> None:
        view = translate.sequence_state_view(msg)
        reason = self._states.check(view, self._time.stamp())
        if reason is not None:
            self._rejections.reject(interfaces.SEQUENCE_STATE.name, reason)
            return
        self._states.accept(view)
        if view.step_index != self._step_index:
            self._step_index = view.step_index
            self._released_at = None
        if view.stage == SequenceState.STAGE_SETTLING and self._released_at is None:
            self._released_at = self._time.stamp()
        self._complete = view.state == SequenceState.COMPLETE

    def _publish(self) -> None:
        now = self._time.stamp()
        released = self._arm_release_times()
        elapsed = None if released is None else now - released
        progress = self.plan.progress(self._step_index, elapsed, complete=self._complete)
        key = (self._step_index, progress.step_progress, progress.partial.tobytes(), progress.full.tobytes())
        if key != self._last_key:  # an unchanged configuration is only restamped
            sample = self.plan.sample(now, self._step_index, progress.partial, progress.full)
            steps = self.plan.steps
            step_id = steps[self._step_index].id if self._step_index < len(steps) else ""
            self._last_key, self._last_msg = key, to_message(sample, step_id or "", progress.step_progress)
        self._last_msg.header.stamp = time_msg(now)
        self._pub.publish(self._last_msg)


def main(args=None):
    run_node(PredictorNode, args)


if __name__ == "__main__":
    main()
