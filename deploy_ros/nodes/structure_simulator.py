"""Mock structure node: publishes the measured configuration a real structure would show."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from deploy_ros_msgs.msg import ActuatorStatus, SequenceState, StructureConfiguration
from rcl_interfaces.msg import SetParametersResult

from deploy_ros.kinematics.strip import GeometryError
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.mock.structure import PlantSpec, StructureFaults, StructureSimulator
from deploy_ros.model import topics
from deploy_ros.model.sequence_state import SequenceStateFilter
from deploy_ros.model.validation import is_finite_number
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.common import InputRejections, ManagedNode, NodeClock, declare, declare_key_dir, load_keystore, value
from deploy_ros.nodes.configuration_msgs import to_message
from deploy_ros.nodes.node_main import run_node
from deploy_ros.nodes.signing import SignedPublisher, SignedSubscription, actuator_principal
from deploy_ros.nodes.structure_params import declare_structure, read_structure
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.security.keys import SENSOR, SEQUENCER
from deploy_ros.sequencing.liveness import ReleaseInstants

PLANT_PARAMETERS = {
    "release_duration_s": "each release's duration along smoothstep, s (timing nominal)",
    "timing": "nominal or dynamics",
    "environment": "flight or ground: where the simulated structure deploys (timing dynamics)",
    "level": "the dynamics timing's level; empty: config/scenes.yaml's for the structure simulator",
    "arm_spread": "each arm's release duration within +-this fraction of its set's",
    "bias_fraction": "constant sensor bias within +-this fraction of SENSOR_BIAS_SPEC",
}
"""The simulated structure's own truth (PlantSpec fields): parameter and description."""
FAULT_PARAMETERS = {
    "fault_inner_square_incomplete": ("inner_square_incomplete", False),
    "fault_lagging_arm": ("lagging_arm", -1),
    "fault_lag_s": ("lag_s", 0.0),
    "fault_stuck_hairpin": ("stuck_hairpin", ""),
    "fault_snag_arm": ("snag_arm", -1),
    "fault_snag_at_s": ("snag_at_s", math.inf),
    "fault_dropout": ("dropout", False),
}


class StructureSimulatorNode(ManagedNode):
    """The mock plant: per-arm deployment driven by hairpin releases, with sensor bias and noise.

    Subscribes: /deploy/actuator_status (deploy_ros_msgs/ActuatorStatus): RELEASED starts that
        arm's squares of the set; /deploy/sequence_state (deploy_ros_msgs/SequenceState): step index
        stamped on measurements.
    Publishes: /deploy/measured_configuration (deploy_ros_msgs/StructureConfiguration) at rate_hz;
        /deploy/input_rejections (deploy_ros_msgs/InputRejection): every status, state or fault
        parameter refused (an unknown actuator, another sequence, a bad stamp or value).
    Parameters: rate_hz (float, 50.0); noise_fold_deg (float, 0.2); noise_size (float, 0.002);
        seed (int, 0: draws the simulated structure and its sensor noise); sequence_file
        (string) and structure.<name> (the model's geometry and the sequence, as the predictor's);
        the simulated structure's own truth, independent of the predictor's parameters of the
        same names: plant_structure_file (string, "": the model's structure.<name>; else a
        structure file whose geometry is the simulated one's, as built, measured and stopping
        where it jams; a file that cannot lie flat fails configure), and
        (deploy_ros.mock.structure.PlantSpec) release_duration_s (float, 2.0);
        timing (string, "nominal" | "dynamics": smoothstep over release_duration_s, or the
        release dynamics of material properties drawn within PROPERTY_RANGES); environment
        (string, "flight" | "ground") and level (string, "": the level config/scenes.yaml gives
        the structure simulator in that environment; a level name overrides) of the dynamics
        timing, whose squares move along the path of one shared progress (AlongPath);
        arm_spread (float, 0.02: each arm's release duration within ±that fraction of its
        set's); bias_fraction (float, 1.0: constant sensor bias per channel, arm and square
        within ±that fraction of SENSOR_BIAS_SPEC);
        faults, settable at run time: fault_inner_square_incomplete (bool),
        fault_lagging_arm (int, -1 = none), fault_lag_s (float), fault_stuck_hairpin (string
        actuator id, "" = none), fault_snag_arm (int, -1 = none) and fault_snag_at_s (float,
        time on this node's clock from which that arm stops), fault_dropout (bool: publish
        nothing while true). key_dir (string, ""): keystore; with it measurements are signed as
        the sensor and only signed statuses move the structure (a real one does not move on a
        message); "" = authentication off.
    The plant's time is its stamp clock (ROS clock: release instants are stamps, and so are the
    measurements it makes); only the timer runs on the steady clock (NodeClock).
    """

    def __init__(self):
        super().__init__("structure_simulator")
        self._time = NodeClock(self)
        declare(self, "rate_hz", 50.0, "measured configuration rate, Hz (up to 1000)")
        declare_structure(self)
        declare(self, "plant_structure_file", "", "the simulated structure's own geometry (\"\": the model's)")
        for name, text in PLANT_PARAMETERS.items():
            declare(self, name, getattr(PlantSpec, name), text)
        for name, (_, default) in FAULT_PARAMETERS.items():
            declare(self, name, default, "fault, settable at run time")
        declare(self, "seed", 0, "draws the simulated structure and its sensor noise")
        declare(self, "noise_fold_deg", 0.2, "sensor noise of the fold angles, deg")
        declare(self, "noise_size", 0.002, "sensor noise of the sizes, m")
        declare_key_dir(self)

    def configure(self) -> None:
        rate = value(self, "rate_hz")
        if not (is_finite_number(rate) and 0 < rate <= 1000):
            raise ValueError(f"rate_hz must be in (0, 1000], got {rate}")
        module, sequence = read_structure(self)
        plant_file = value(self, "plant_structure_file")
        try:
            as_built = load_structure(plant_file)[0] if plant_file else module
        except GeometryError as error:
            raise GeometryError(f"plant_structure_file {plant_file}: {error}") from None
        spec = PlantSpec(**{name: value(self, name) for name in PLANT_PARAMETERS})
        faults = StructureFaults(**{field: value(self, name) for name, (field, _) in FAULT_PARAMETERS.items()})
        timeline = DeploymentTimeline(module, sequence.steps, spec.release_duration_s)  # geometry and steps only
        plant_seed, noise_seed = np.random.SeedSequence(value(self, "seed")).spawn(2)
        plant = spec.draw(as_built, timeline.scheme, np.random.default_rng(plant_seed))
        self.sim = StructureSimulator(
            timeline, sequence.actuator_sets, plant, noise_fold_deg=value(self, "noise_fold_deg"),
            noise_size=value(self, "noise_size"), seed=noise_seed, faults=faults)
        stops = "".join(f"; release {j} stops at {stop:.3f} against it" for j, stop in enumerate(self.sim.stops)
                        if stop < 1)
        self.get_logger().info(f"simulated structure ({spec.timing}): {plant.describe()}; "
                               f"geometry {plant_file or 'the model'}{stops}")
        self._actuator_sets = sequence.actuator_sets
        self._step_index = 0
        self._releases = ReleaseInstants(sequence.actuator_sets)
        self._states = SequenceStateFilter(sequence.checksum)
        self._rejections = InputRejections(self)
        self.watch_parameters(self._on_parameters)
        keystore = load_keystore(self, (SENSOR,))
        self._pub = SignedPublisher(self, StructureConfiguration, topics.MEASURED_CONFIGURATION, keystore, SENSOR)
        SignedSubscription(self, ActuatorStatus, topics.ACTUATOR_STATUS, self._on_status, keystore,
                           actuator_principal, self._time.stamp, self._rejections)
        SignedSubscription(self, SequenceState, topics.SEQUENCE_STATE, self._on_state, keystore, SEQUENCER,
                           self._time.stamp, self._rejections)
        self._time.create_timer(1.0 / rate, self._publish)

    def _on_parameters(self, params) -> SetParametersResult:
        changes = {FAULT_PARAMETERS[p.name][0]: p.value for p in params if p.name in FAULT_PARAMETERS}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            faults = dataclasses.replace(self.sim.faults, **changes)
            if faults.stuck_hairpin and all(faults.stuck_hairpin not in m for m in self._actuator_sets.values()):
                raise ValueError(f"stuck_hairpin {faults.stuck_hairpin!r} is not an actuator of the sequence")
        except (TypeError, ValueError) as error:
            self._rejections.reject(f"{self.get_name()}/set_parameters", str(error))
            return SetParametersResult(successful=False, reason=str(error))
        self.sim.faults = faults
        self.get_logger().warn(f"fault injected: {changes}")
        return SetParametersResult(successful=True)

    def _on_status(self, msg: ActuatorStatus) -> None:
        status = sequencing_msgs.actuator_status(msg)
        reason, released = self._releases.update(status, self._time.stamp())
        if reason is not None:
            self._rejections.reject(topics.ACTUATOR_STATUS.name, reason)
        elif released:  # the structure moves from the release instant
            self.sim.on_released(status.actuator_id, self._releases.instant(status.actuator_id))

    def _on_state(self, msg: SequenceState) -> None:
        view = sequencing_msgs.sequence_state_view(msg)
        reason = self._states.admit(view, self._time.stamp())
        if reason is not None:
            self._rejections.reject(topics.SEQUENCE_STATE.name, reason)
            return
        self._step_index = view.step_index

    def _publish(self) -> None:
        sample = self.sim.sample(self._time.stamp(), self._step_index)
        if sample is not None:
            self._pub.publish(to_message(sample))


def main(args=None):
    run_node(StructureSimulatorNode, args)


if __name__ == "__main__":
    main()
