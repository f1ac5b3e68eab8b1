"""Kinematic predictor node: streams the expected configuration of every arm and square loop."""
from __future__ import annotations

import threading

from deploy_ros_msgs.msg import ActuatorStatus, SequenceState, StructureConfiguration

from deploy_ros.model import topics
from deploy_ros.model.structure import ARMS
from deploy_ros.model.validation import is_finite_number
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.common import InputRejections, ManagedNode, NodeClock, declare, declare_key_dir, load_keystore, value
from deploy_ros.nodes.configuration_msgs import ConfigurationEncoder, decode_configuration
from deploy_ros.nodes.node_main import run_node
from deploy_ros.nodes.pacing import PacedLoop
from deploy_ros.nodes.signing import SignedPublisher, SignedSubscription, actuator_principal
from deploy_ros.nodes.structure_params import declare_timeline, read_timeline
from deploy_ros.prediction.envelope import EnvelopeSettings
from deploy_ros.prediction.predictor import KinematicPredictor
from deploy_ros.security.keys import PREDICTOR, SENSOR, SEQUENCER


class PredictorNode(ManagedNode):
    """Expected configuration along the running sequence, from the kinematics core.

    Subscribes: /deploy/sequence_state (deploy_ros_msgs/SequenceState): step, stage, state;
        /deploy/actuator_status (deploy_ros_msgs/ActuatorStatus): when each arm's hairpin released;
        /deploy/measured_configuration (deploy_ros_msgs/StructureConfiguration, serialized):
        when each arm of a release latched, to learn from (learn = true).
    Publishes: /deploy/expected_configuration (deploy_ros_msgs/StructureConfiguration, signed) at rate_hz;
        step_progress = 1 once the step's nominal end configuration is reached; envelope: the
        release's timing envelope (deploy_ros.prediction.envelope) and what was learned;
        /deploy/input_rejections (deploy_ros_msgs/InputRejection): every state or measured
        configuration refused (of another sequence, a step out of range, a bad stamp, malformed).
    Parameters: rate_hz (float, 50.0); release_duration_s (float, 2.0: the nominal-path level's
        snap duration); environment (string, "flight" | "ground"); level and envelope_level
        (string, "": the levels config/scenes.yaml gives the stream and the envelope in that
        environment; a level name overrides: nominal-path, one-dof, reference), nominal
        material properties; the structure simulator's parameters of the same names describe
        the simulated structure, not this prediction);
        sequence_file (string); structure.<name> (see config/prototype_1p7m.yaml);
        envelope.fastest (float, 0.5), envelope.slowest (float, 2.0): a latch before (after)
        this factor of the predicted time is early (late); envelope.arm_spread (float, 0.05):
        an arm's own duration may differ from its set's by this fraction; envelope.allowance_s
        (float, 0.1): added to the latest start and latch; envelope.learned_ratio (float, 2.0):
        once a release was seen, the envelope is its time scale / and x this;
        envelope.latch_factors (empty): EnvelopeSettings' per-release (fastest, slowest), which
        a flat ROS parameter cannot carry; learn (bool, true):
        rescale the next releases' prediction and envelope by the releases seen. key_dir (string,
        ""): keystore; with it the stream is signed as the predictor and only signed states,
        statuses and measurements are used; "" = authentication off.
    The decisions are deploy_ros.prediction.predictor's KinematicPredictor (the step, each arm's
    release instant, learning from the releases seen, what each tick's message carries): this
    node translates and publishes. Its times are all stamps (ROS clock); only the pacing runs on
    the steady clock.
    Cost (docs/performance.md): the stream comes from deploy_ros.prediction.stream (a release
    from its table), serialized in place (ConfigurationEncoder), paced by a PacedLoop thread
    rather than an executor timer (a timer on /clock under use_sim_time); callbacks and the
    loop share the sequence state under a lock.
    """

    def __init__(self):
        super().__init__("predictor")
        self._time = NodeClock(self)
        declare(self, "rate_hz", 50.0, "expected configuration rate, Hz (up to 1000)")
        declare_timeline(self)
        for name, default in vars(EnvelopeSettings()).items():
            declare(self, f"envelope.{name}", default, "see EnvelopeSettings")
        declare(self, "learn", True, "learn the time scale from the releases seen")
        declare_key_dir(self)
        self._loop: PacedLoop | None = None

    def configure(self) -> None:
        rate = value(self, "rate_hz")
        if not (is_finite_number(rate) and 0 < rate <= 1000):
            raise ValueError(f"rate_hz must be in (0, 1000], got {rate}")
        self._rate_hz = rate
        timeline, sequence, envelope_timing = read_timeline(self)
        settings = EnvelopeSettings(**{name: value(self, f"envelope.{name}") for name in vars(EnvelopeSettings())})
        learn = value(self, "learn")
        self._core = KinematicPredictor(timeline, sequence.checksum, sequence.actuator_sets, envelope_timing,
                                        settings, learn)
        for doubt in self._core.doubts:
            self.get_logger().warning(doubt)
        self._n_squares = timeline.module.n
        self._rejections = InputRejections(self)
        self._lock = threading.Lock()
        self._encoders = {step_id: ConfigurationEncoder(ARMS, self._n_squares, step_id)
                          for step_id in {"", *(step.id for step in timeline.steps)}}
        keystore = load_keystore(self, (PREDICTOR,))
        self._pub = SignedPublisher(self, StructureConfiguration, topics.EXPECTED_CONFIGURATION, keystore,
                                    PREDICTOR)
        SignedSubscription(self, SequenceState, topics.SEQUENCE_STATE, self._on_state, keystore, SEQUENCER,
                           self._time.stamp, self._rejections)
        SignedSubscription(self, ActuatorStatus, topics.ACTUATOR_STATUS, self._on_status, keystore,
                           actuator_principal, self._time.stamp, self._rejections)
        if learn:
            SignedSubscription(self, StructureConfiguration, topics.MEASURED_CONFIGURATION, self._on_measured,
                               keystore, SENSOR, self._time.stamp, self._rejections, deliver_raw=True)
        if self._time.sim_time:
            self._time.create_timer(1.0 / rate, self._publish)

    def activate(self) -> None:
        if not self._time.sim_time:
            self._loop = PacedLoop(self, self._rate_hz, self._publish)

    def deactivate(self) -> None:
        if self._loop is not None:
            self._loop.stop()
            self.destroy_timer(self._loop.watchdog)
            self._loop = None

    def _on_state(self, msg: SequenceState) -> None:
        with self._lock:
            reason = self._core.add_state(sequencing_msgs.sequence_state_view(msg), self._time.stamp())
        if reason is not None:
            self._rejections.reject(topics.SEQUENCE_STATE.name, reason)

    def _on_status(self, msg: ActuatorStatus) -> None:
        with self._lock:
            reason = self._core.add_status(sequencing_msgs.actuator_status(msg), self._time.stamp())
        if reason is not None:
            self._rejections.reject(topics.ACTUATOR_STATUS.name, reason)

    def _on_measured(self, raw: bytes) -> None:
        with self._lock:
            if not self._core.learning:
                return  # decoded only when it can teach something
        try:
            sample = decode_configuration(raw, self._n_squares)[0]
        except ValueError as error:
            self._rejections.reject(topics.MEASURED_CONFIGURATION.name, str(error))
            return
        with self._lock:
            lesson = self._core.add_measured(sample)
        if lesson.refused is not None:
            self._rejections.reject(topics.MEASURED_CONFIGURATION.name, lesson.refused)
        elif lesson.learned is not None:
            self.get_logger().info(f"learned from release {lesson.release_index + 1}: time scale "
                                   f"{lesson.learned.time_scale:.3f} of the model, arm spread {lesson.learned.arm_spread:.1%}")

    def _publish(self) -> None:
        now = self._time.stamp()
        with self._lock:
            update = self._core.tick(now)
        encoder = self._encoders[update.step_id]
        if update.envelope is not None:
            encoder.fill_envelope(update.envelope)
        if update.sample is not None:
            encoder.fill(update.sample, update.step_progress)
        self._pub.publish_serialized(encoder.stamped(now))


def main(args=None):
    run_node(PredictorNode, args)


if __name__ == "__main__":
    main()
