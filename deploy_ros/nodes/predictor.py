"""Kinematic predictor node: streams the expected configuration of every arm and square loop."""
from __future__ import annotations

import threading

import numpy as np
from deploy_ros_msgs.msg import ActuatorStatus, SequenceState, StructureConfiguration

from deploy_ros.model import topics
from deploy_ros.model.sequence_state import SequenceStateFilter
from deploy_ros.model.structure import ARMS, SENSOR_BIAS_SPEC, SENSOR_NOISE_SPEC
from deploy_ros.model.validation import is_finite_number
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.common import InputRejections, ManagedNode, NodeClock, declare, declare_key_dir, load_keystore, value
from deploy_ros.nodes.configuration_msgs import ConfigurationEncoder, decode_configuration
from deploy_ros.nodes.node_main import run_node
from deploy_ros.nodes.pacing import PacedLoop
from deploy_ros.nodes.signing import SignedPublisher, SignedSubscription, actuator_principal
from deploy_ros.nodes.structure_params import declare_timeline, read_timeline
from deploy_ros.prediction.envelope import EnvelopeModel, EnvelopeSettings, ReleaseObserver, ScaledTiming
from deploy_ros.prediction.path import AdmissiblePaths
from deploy_ros.prediction.stream import PredictionStream
from deploy_ros.security.keys import PREDICTOR, SENSOR, SEQUENCER
from deploy_ros.sequencing.liveness import ReleaseInstants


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
    Each arm's clock in a release step starts at the stamp of its hairpin's RELEASED status (the
    instant the structure starts to move), or, for an arm whose status has not arrived, when the
    step's stage becomes SETTLING (every hairpin acknowledged released); the fold progress then
    follows deploy_ros.prediction.timeline's timing profile. Its times are all stamps (ROS clock):
    the prediction is matched with measurements by stamp, from release instants that are stamps;
    only the pacing runs on the steady clock.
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
        self.timeline, self.sequence, envelope_timing = read_timeline(self)
        self._model_timing = self.timeline.timing
        for release, prediction in enumerate(getattr(self._model_timing, "predictions", ())):
            if not prediction.credible:
                self.get_logger().warning(
                    f"release {release + 1}: the retractor's pull invalidates the path the model assumes "
                    f"({prediction.pull.worst_ratio:.1f} x the longerons' peak fold moment): its timing is not a prediction")
        settings = EnvelopeSettings(**{name: value(self, f"envelope.{name}") for name in vars(EnvelopeSettings())})
        self._envelopes = EnvelopeModel(envelope_timing, len(self.timeline.scheme), settings)
        self._learn = value(self, "learn")
        self._paths = AdmissiblePaths(self.timeline)
        self._observer = ReleaseObserver(np.hypot(SENSOR_NOISE_SPEC, SENSOR_BIAS_SPEC))
        self._states = SequenceStateFilter(self.sequence.checksum)
        self._rejections = InputRejections(self)
        self._step_index = 0
        self._released_at: float | None = None
        self._releases = ReleaseInstants(self.sequence.actuator_sets)
        self._complete = False
        self._lock = threading.Lock()
        self._filled = None  # what the configuration in the encoders was computed from
        self._enveloped = None  # what the envelope in the encoders was computed from
        self._latched = None  # what a configuration that no longer changes depends on: only restamped
        self._stream = PredictionStream(self.timeline)
        self._encoders = {step_id: ConfigurationEncoder(ARMS, self.timeline.module.n, step_id)
                          for step_id in {"", *(step.id for step in self.timeline.steps)}}
        keystore = load_keystore(self, (PREDICTOR,))
        self._pub = SignedPublisher(self, StructureConfiguration, topics.EXPECTED_CONFIGURATION, keystore,
                                    PREDICTOR)
        SignedSubscription(self, SequenceState, topics.SEQUENCE_STATE, self._on_state, keystore, SEQUENCER,
                           self._time.stamp, self._rejections)
        SignedSubscription(self, ActuatorStatus, topics.ACTUATOR_STATUS, self._on_status, keystore,
                           actuator_principal, self._time.stamp, self._rejections)
        if self._learn:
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

    def _on_status(self, msg: ActuatorStatus) -> None:
        with self._lock:
            reason, _ = self._releases.update(sequencing_msgs.actuator_status(msg), self._time.stamp())
        if reason is not None:
            self._rejections.reject(topics.ACTUATOR_STATUS.name, reason)

    def _arm_release_times(self):
        """Per arm, when the current release step's hairpin released (NaN: not yet), or None."""
        step = self.timeline.steps[self._step_index] if self._step_index < len(self.timeline.steps) else None
        if step is None or step.kind != "release":
            return None
        fallback = np.nan if self._released_at is None else self._released_at
        instants = (self._releases.instant(actuator) for actuator in self.sequence.actuator_sets[step.set_id])
        return np.array([fallback if t is None else t for t in instants])

    def _on_measured(self, raw: bytes) -> None:
        """Learn from a release once every arm is seen latched: its time scale rescales the rest."""
        with self._lock:
            released, step_index = self._arm_release_times(), self._step_index
        if released is None or not np.isfinite(released).all() or self._observer.done:
            return  # nothing to learn from: not a release with every arm released, or learned
        try:
            sample = decode_configuration(raw, self.timeline.module.n)[0]
        except ValueError as error:
            self._rejections.reject(topics.MEASURED_CONFIGURATION.name, str(error))
            return
        with self._lock:
            release = self.timeline.release_of_step[step_index]
            if step_index != self._step_index or sample.stamp_s < released.max():
                return
            latched = self._observer.observe(self._paths.step(step_index), sample.stamp_s, sample.values)
            if latched is None:
                return
            try:
                learned = self._envelopes.learn(release, latched - released)
            except ValueError as error:
                self._rejections.reject(topics.MEASURED_CONFIGURATION.name, f"not learned from: {error}")
                return
            self.timeline = self.timeline.with_timing(ScaledTiming(self._model_timing, learned.time_scale))
            self._latched = None
        self.get_logger().info(f"learned from release {release + 1}: time scale {learned.time_scale:.3f} "
                               f"of the model, arm spread {learned.arm_spread:.1%}")

    def _on_state(self, msg: SequenceState) -> None:
        view = sequencing_msgs.sequence_state_view(msg)
        with self._lock:
            reason = self._states.admit(view, self._time.stamp())
            if reason is None:
                if view.step_index != self._step_index:
                    self._step_index = view.step_index
                    self._released_at = None
                    self._observer.reset()
                if view.stage == SequenceState.STAGE_SETTLING and self._released_at is None:
                    self._released_at = self._time.stamp()
                self._complete = view.state == SequenceState.COMPLETE
        if reason is not None:
            self._rejections.reject(topics.SEQUENCE_STATE.name, reason)

    def _publish(self) -> None:
        with self._lock:
            now = self._time.stamp()
            step_index, complete, released = self._step_index, self._complete, self._arm_release_times()
            timeline = self.timeline
            release = None if complete else timeline.release_of_step.get(step_index)
            enveloped = (step_index, release, None if released is None else released.tobytes(),
                         self._envelopes.learned)
            if enveloped != self._enveloped:  # the envelope changes only with these: not every tick
                envelope = self._envelopes.envelope(release, np.full(ARMS, np.nan) if released is None else released)
        steps = timeline.steps
        encoder = self._encoders[steps[step_index].id if step_index < len(steps) else ""]
        if enveloped != self._enveloped:
            encoder.fill_envelope(envelope)
            self._enveloped = enveloped
        # What the configuration depends on: a held step's is fixed; a release's moves with time
        # from its arms' release instants until every arm has latched (tau = 1), then is fixed.
        depends_on = (step_index, complete, None if released is None else released.tobytes())
        if depends_on != self._latched:
            progress = timeline.progress(step_index, None if released is None else now - released, complete=complete)
            filled = (depends_on, None if progress.tau is None else progress.tau.tobytes())
            if filled != self._filled:  # also unchanged while no arm has released (tau = 0)
                encoder.fill(self._stream.sample(now, step_index, progress), progress.step_progress)
                self._filled = filled
            if progress.tau is None or np.all(progress.tau >= 1.0):
                self._latched = depends_on
        self._pub.publish_serialized(encoder.stamped(now))


def main(args=None):
    run_node(PredictorNode, args)


if __name__ == "__main__":
    main()
