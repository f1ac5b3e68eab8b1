"""Monitor node: measured configurations judged against the admissible paths through DivergenceMonitor, over ROS."""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from deploy_ros_msgs.msg import DivergenceReport, SequenceState, StructureConfiguration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from deploy_ros.model import topics
from deploy_ros.monitoring.alignment import ExpectedPoint
from deploy_ros.monitoring.diagnostics import diagnostic_statuses
from deploy_ros.monitoring.monitor import DivergenceMonitor, MonitorConfig
from deploy_ros.monitoring.step_gate import StepGate
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.common import (
    InputRejections, ManagedNode, NodeClock, declare, declare_key_dir, finite_positive, load_keystore, value)
from deploy_ros.nodes.configuration_msgs import decode_configuration, decode_stream_head
from deploy_ros.nodes.node_main import run_node
from deploy_ros.nodes.qos import create_topic_publisher
from deploy_ros.nodes.signing import SignedPublisher, SignedSubscription
from deploy_ros.nodes.structure_params import declare_structure, read_structure
from deploy_ros.prediction.path import AdmissiblePaths
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.security.keys import MONITOR, PREDICTOR, SENSOR, SEQUENCER

def config_parameters(defaults: MonitorConfig) -> dict[str, object]:
    """Every MonitorConfig field as flat ROS parameters: nested mappings and
    limit dataclasses become dotted names (thresholds.inner_fold.warn), sets and tuples lists.
    Derived from the dataclass so that the node follows the core as it grows."""
    flat: dict[str, object] = {}

    def add(name: str, value) -> None:
        if dataclasses.is_dataclass(value):
            value = vars(value)
        if isinstance(value, Mapping):
            for key, item in value.items():
                add(f"{name}.{key}", item)
        elif isinstance(value, (set, frozenset)):
            flat[name] = sorted(value)
        elif isinstance(value, (tuple, list)):
            flat[name] = list(value)
        else:
            flat[name] = value

    for item in dataclasses.fields(MonitorConfig):
        add(item.name, getattr(defaults, item.name))
    return flat


def nest(flat: Mapping[str, object]) -> dict:
    """Dotted names back into the nested plain data MonitorConfig.from_mapping takes."""
    nested: dict = {}
    for name, item in flat.items():
        *path, leaf = name.split(".")
        level = nested
        for key in path:
            level = level.setdefault(key, {})
        level[leaf] = item
    return nested


def declare_monitor_config(node) -> None:
    """Declare every monitor parameter (defaults: MonitorConfig's)."""
    for name, default in config_parameters(MonitorConfig()).items():
        declare(node, name, default, "see deploy_ros.monitoring.monitor.MonitorConfig")


def read_monitor_config(node) -> MonitorConfig:
    """The MonitorConfig of the node's parameters; ValueError with the reason."""
    values = {name: value(node, name) for name in config_parameters(MonitorConfig())}
    try:
        return MonitorConfig.from_mapping(nest(values))
    except (TypeError, ValueError) as error:
        raise ValueError(f"monitor parameters: {error}") from None


class MonitorNode(ManagedNode):
    """Judges each measured configuration against the admissible paths of the step the predictor
    streams: shape, arm symmetry, stalls and the predictor's timing envelope; STALE when data
    stops; step settling when every arm is seen latched.

    Subscribes (serialized, decoded without building message objects: decode_configuration):
        /deploy/expected_configuration (deploy_ros_msgs/StructureConfiguration, signed by the
            predictor): the predictor's step, step progress and release envelope.
        /deploy/measured_configuration (deploy_ros_msgs/StructureConfiguration, signed by the
            sensor): sensors, structure_simulator or flight software (best effort; reliable
            publishers match too).
        /deploy/sequence_state (deploy_ros_msgs/SequenceState, signed by the sequencer): the
            sequencer's step; a measurement is judged only against a prediction of the step the
            sequencer was in at its stamp, step_settled reported only for that step (StepGate).
    Publishes:
        /deploy/divergence (deploy_ros_msgs/DivergenceReport, signed) at rate_hz: the verdict and heartbeat.
        /diagnostics (diagnostic_msgs/DiagnosticArray) at diagnostics_rate_hz: overall and per arm.
        /deploy/input_rejections (deploy_ros_msgs/InputRejection): every configuration or state refused.
    Parameters:
        rate_hz (double, 10.0); diagnostics_rate_hz (double, 1.0); hardware_id (string, "").
        key_dir (string, ""): keystore; with it only signed input is judged and verdicts are
            signed as the monitor; "" = authentication off.
        structure.<name> (config/prototype_1p7m.yaml) and sequence_file (string): the paths judged.
        Every field of deploy_ros.monitoring.monitor.MonitorConfig, with its defaults, nested
        fields as dotted names (config_parameters() derives them from the dataclass):
        stale_timeout_s, align_tolerance_s, history_s, future_tolerance_s (double);
        settle_samples (int); verbose (bool); detectors (string[]);
        thresholds.<channel>.warn / .fatal (double), .persistence (int);
        channel_phases.<channel> (int[]: strip phases 0..3 in which it is judged);
        settle_tolerances.<strip channel> (double); noise_sigma.<strip channel> (double);
        chi2.<field> (Chi2Limits: window, warn, fatal, ...);
        cusum.<strip channel>.drift / .warn / .fatal (double);
        progress.lag_s, progress.lag_fraction, progress.stall_s, progress.stall_progress,
        progress.overdue_fatal_s (double), progress.persistence (int).
    Time (NodeClock): stamps judged and sent on the ROS clock; how long since the newest sample
    arrived, and the timers, on the steady clock (DivergenceMonitor).
    """

    def __init__(self):
        super().__init__("monitor")
        self._time = NodeClock(self)
        declare_structure(self)
        declare_monitor_config(self)
        declare(self, "rate_hz", 10.0, "DivergenceReport rate, Hz")
        declare(self, "diagnostics_rate_hz", 1.0, "/diagnostics rate, Hz")
        declare(self, "hardware_id", "", "hardware_id of the diagnostic statuses")
        declare_key_dir(self)

    def configure(self) -> None:
        module, sequence = read_structure(self)
        self._n_squares = module.n
        self._core = DivergenceMonitor(AdmissiblePaths(DeploymentTimeline(module, sequence.steps, 1.0)),
                                       read_monitor_config(self))
        rate = finite_positive("rate_hz", value(self, "rate_hz"))
        diagnostics_rate = finite_positive("diagnostics_rate_hz", value(self, "diagnostics_rate_hz"))
        self._hardware_id = value(self, "hardware_id")
        self._gate = StepGate(self._core.config.future_tolerance_s, self._core.config.history_s)
        self._rejections = InputRejections(self)
        keystore = load_keystore(self, (MONITOR,))
        self._report_pub = SignedPublisher(self, DivergenceReport, topics.DIVERGENCE, keystore, MONITOR)
        self._diagnostics_pub = create_topic_publisher(self, DiagnosticArray, topics.DIAGNOSTICS)
        future = self._core.config.future_tolerance_s
        for message_type, topic, callback, sender, raw in (
                (StructureConfiguration, topics.EXPECTED_CONFIGURATION, self._on_expected, PREDICTOR, True),
                (StructureConfiguration, topics.MEASURED_CONFIGURATION, self._on_measured, SENSOR, True),
                (SequenceState, topics.SEQUENCE_STATE, self._on_state, SEQUENCER, False)):
            SignedSubscription(self, message_type, topic, callback, keystore, sender, self._time.stamp, self._rejections,
                               future, deliver_raw=raw)
        self._time.create_timer(1.0 / rate, self._publish_report)
        self._time.create_timer(1.0 / diagnostics_rate, self._publish_diagnostics)

    def _on_expected(self, raw: bytes) -> None:
        topic = topics.EXPECTED_CONFIGURATION.name
        try:
            point = ExpectedPoint(*decode_stream_head(raw))
        except ValueError as error:
            self._rejections.reject(topic, str(error))
            return
        reason = self._core.add_expected(point, self._time.now())
        if reason:
            self._rejections.reject(topic, reason)

    def _on_measured(self, raw: bytes) -> None:
        topic = topics.MEASURED_CONFIGURATION.name
        try:
            sample = decode_configuration(raw, self._n_squares)[0]
        except ValueError as error:
            self._rejections.reject(topic, str(error))
            return
        reason = self._core.add_measured(sample, self._time.now(), self._gate.step_at(sample.stamp_s))
        if reason:
            self._rejections.reject(topic, reason)

    def _on_state(self, message: SequenceState) -> None:
        reason = self._gate.add_state(sequencing_msgs.sequence_state_view(message), self._time.stamp())
        if reason is not None:
            self._rejections.reject(topics.SEQUENCE_STATE.name, reason)

    def _publish_report(self) -> None:
        verdict, changed = self._gate.report(self._core.verdict(self._time.now()))
        if changed:
            self.get_logger().info(f"verdict {verdict.summary}")
        self._report_pub.publish(sequencing_msgs.divergence_report_msg(verdict))

    def _publish_diagnostics(self) -> None:
        verdict = self._gate.reported or self._core.verdict(self._time.now())
        array = DiagnosticArray()
        array.header.stamp = sequencing_msgs.to_time(self._time.stamp())
        array.status = [DiagnosticStatus(level=bytes([int(entry.level)]), name=entry.name, message=entry.message,
                                         hardware_id=entry.hardware_id or self._hardware_id,
                                         values=[KeyValue(key=k, value=v) for k, v in entry.values])
                        for entry in diagnostic_statuses(verdict, self._core.stats, hardware_id=self._hardware_id)]
        self._diagnostics_pub.publish(array)


def main(args=None):
    run_node(MonitorNode, args)


if __name__ == "__main__":
    main()
