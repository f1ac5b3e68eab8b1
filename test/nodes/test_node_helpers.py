"""The node shells' own logic, without DDS: message translation (exact times, signatures that
survive the round trip), parameter helpers, hairpin fault parsing, the coil jam parameter, the
sequencer's actuator watch, the monitor's parameters; and that every node's
docstring lists every parameter it declares and every topic and service it uses."""
import math
import pathlib
import re

import pytest
import rclpy
from rclpy.signals import SignalHandlerOptions

from deploy_ros.model import messages
from deploy_ros.model.messages import AckResult, CoilAction, ReleaseAction
from deploy_ros.monitoring.monitor import MonitorConfig, MonitorVerdict
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.coil_mechanism import jam_extension
from deploy_ros.nodes.common import CLOCK_OFFSET_PARAMETER, finite_positive, string_list
from deploy_ros.nodes.hairpin_actuator import faults_by_actuator
from deploy_ros.nodes.monitor import config_parameters, nest
from deploy_ros.security.auth import sign_command, verify_command
from deploy_ros.security.keys import SEQUENCER, derive_private_key


def test_time_round_trip_is_exact_to_the_nanosecond():
    for seconds in (0.0, 1.5, 1797170173.677532700, 12345.000000001, 0.1 + 0.2):
        stamp = sequencing_msgs.to_time(seconds)
        assert 0 <= stamp.nanosec < 10**9
        assert sequencing_msgs.to_time(sequencing_msgs.from_time(stamp)) == stamp
    assert sequencing_msgs.to_time(-3.0).sec == 0


def test_release_command_round_trip_keeps_its_signature_valid():
    key = derive_private_key(bytes(range(32)), SEQUENCER)
    command = messages.ReleaseCommand(stamp_s=1797170173.6775327, expires_s=1797170174.6775327, actuator_id="set1_arm0",
                                  set_id="set1", step_index=1, action=ReleaseAction.FIRE, command_id=42,
                                  arm_token=2**63 + 5)
    message = sequencing_msgs.release_command_msg(command, sign_command(key, command))
    back, tag = sequencing_msgs.release_command(message)
    assert back == command and isinstance(back.action, ReleaseAction)
    assert verify_command(key.public_key(), back, tag)
    message.action = 9  # unknown actions reach the core as ints, to be rejected there
    assert sequencing_msgs.release_command(message)[0].action == 9


def test_coil_command_ack_and_coil_state_round_trips():
    key = derive_private_key(bytes(range(32, 64)), SEQUENCER)
    command = messages.CoilCommand(stamp_s=10.25, expires_s=12.25, command_id=3, step_index=0, action=CoilAction.UNCOIL,
                               rate_rad_s=0.5, target_extension=1.0)
    back, tag = sequencing_msgs.coil_command(sequencing_msgs.coil_command_msg(command, sign_command(key, command)))
    assert back == command and verify_command(key.public_key(), back, tag)
    ack = messages.ActuatorAck(stamp_s=3.5, actuator_id="a", command_id=7, action=2, result=int(AckResult.FAILED),
                           reason="jammed")
    assert sequencing_msgs.ack(sequencing_msgs.ack_msg(ack)) == ack
    state = messages.CoilState(stamp_s=4.0, state=2, drum_angle_rad=12.0, extension=1.0, rate_rad_s=0.0,
                           brake_engaged=True, cord_tension_n=0.5, last_command_id=3, last_rejected_command_id=1,
                           fault="")
    assert sequencing_msgs.coil_state(sequencing_msgs.coil_state_msg(state)) == state


def test_divergence_report_and_sequence_messages():
    verdict = MonitorVerdict(stamp_s=5.0, level=2, step_index=1, step_settled=False, measurement_age_s=math.inf,
                             summary="FATAL: x")
    message = sequencing_msgs.divergence_report_msg(verdict)
    assert message.measurement_age_s == 1e9  # never measured: a finite, huge age
    report = sequencing_msgs.divergence_report(message)
    assert (report.level, report.step_index, report.summary) == (2, 1, "FATAL: x")
    event = messages.SequenceEvent(1.0, messages.Severity.WARN, messages.EventCode.HOLD, 2, "release_set2", "", "why")
    out = sequencing_msgs.event_msg(event)
    assert (out.code, out.severity, out.step_id, out.detail) == ("HOLD", 1, "release_set2", "why")


def test_parameter_helpers():
    assert string_list(" a, b ,,c") == ["a", "b", "c"] and string_list("") == [] and string_list(None) == []
    assert string_list(["x", " y "]) == ["x", "y"]
    assert finite_positive("p", 2) == 2.0 and finite_positive("p", 0.0, allow_zero=True) == 0.0
    for bad in (0.0, -1.0, math.inf, math.nan, True, "1"):
        with pytest.raises(ValueError, match="parameter p"):
            finite_positive("p", bad)


def test_hairpin_faults_by_actuator():
    ids = ["set1_arm0", "set1_arm1", "set1_arm2"]
    faults = faults_by_actuator(ids, stuck="set1_arm1", late="set1_arm0,set1_arm2", late_s=0.7,
                                nack="set1_arm2", nack_result="REJECTED")
    assert faults["set1_arm1"].stuck and not faults["set1_arm0"].stuck
    assert faults["set1_arm0"].late_s == 0.7 and faults["set1_arm1"].late_s == 0.0
    assert faults["set1_arm2"].nack is AckResult.REJECTED and faults["set1_arm0"].nack is None
    with pytest.raises(ValueError, match="fault_stuck: set2_arm0 not hosted"):
        faults_by_actuator(ids, "set2_arm0", "", 1.0, "", "FAILED")
    with pytest.raises(ValueError, match="fault_nack_result"):
        faults_by_actuator(ids, "", "", 1.0, "", "MAYBE")
    with pytest.raises(ValueError, match="fault_late_s"):
        faults_by_actuator(ids, "", "", -1.0, "", "FAILED")


def test_coil_jam_parameter():
    assert jam_extension(-1.0) is None and jam_extension(0.4) == 0.4
    for bad in (1.5, math.nan):
        with pytest.raises(ValueError, match="fault_jam_at_extension"):
            jam_extension(bad)


def test_monitor_parameters_round_trip_to_the_default_config():
    flat = config_parameters(MonitorConfig())
    assert flat["thresholds.inner_fold.warn"] == MonitorConfig().thresholds["inner_fold"].warn
    assert flat["progress.stall_s"] == MonitorConfig().progress.stall_s
    assert all(not isinstance(v, (dict, set, frozenset, tuple)) for v in flat.values())
    assert MonitorConfig.from_mapping(nest(flat)) == MonitorConfig()
    assert nest({"a.b.c": 1, "a.d": 2, "e": 3}) == {"a": {"b": {"c": 1}, "d": 2}, "e": 3}


# ------------------------------------------------------------------ docstrings list what each node has

NODE_CLASSES = (
    ("deploy_ros.nodes.sequencer", "SequencerNode"),
    ("deploy_ros.nodes.hairpin_actuator", "HairpinActuatorNode"),
    ("deploy_ros.nodes.coil_mechanism", "CoilMechanismNode"),
    ("deploy_ros.nodes.monitor", "MonitorNode"),
    ("deploy_ros.nodes.predictor", "PredictorNode"),
    ("deploy_ros.nodes.structure_simulator", "StructureSimulatorNode"),
    ("deploy_ros.nodes.recorder", "RecorderNode"),
    ("deploy_ros.nodes.lifecycle_manager", "LifecycleManagerNode"),
)


def test_the_list_is_every_node_executable():
    """A node executable is a module of deploy_ros/nodes with a main() (setup.py's console scripts)."""
    nodes = pathlib.Path(__file__).resolve().parents[2] / "deploy_ros" / "nodes"
    executables = [path.stem for path in nodes.glob("*.py") if re.search(r"^def main\(", path.read_text(), re.M)]
    assert sorted(module.rsplit(".", 1)[1] for module, _ in NODE_CLASSES) == sorted(executables)


@pytest.fixture
def rclpy_default_context(ros_domain_id, tmp_path):
    rclpy.init(args=["--ros-args", "-p", f"journal_dir:={tmp_path}", "-p", f"output_path:={tmp_path / 'run.mcap'}",
                     "-p", "niceness:=0", "-p", "node_names:=[sequencer]"], domain_id=ros_domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    yield
    rclpy.try_shutdown()


@pytest.fixture(params=NODE_CLASSES, ids=lambda entry: entry[1])
def configured_node(request, rclpy_default_context):
    """(class, node) of a node class, configured with its defaults: every entity it uses is made."""
    import importlib

    from rclpy.lifecycle import TransitionCallbackReturn

    module_name, class_name = request.param
    node_class = getattr(importlib.import_module(module_name), class_name)
    node = node_class()
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        yield node_class, node
    finally:
        node.destroy_node()


def test_every_declared_parameter_is_in_the_class_docstring(configured_node):
    node_class, node = configured_node
    undocumented = [name for name in node._parameters
                    if name not in BUILT_IN + SHARED and not _documented(name, node_class.__doc__)]
    assert not undocumented, f"{node_class.__name__} docstring misses {undocumented}"


def test_every_topic_and_service_the_node_uses_is_in_the_class_docstring(configured_node):
    from deploy_ros.model import topics

    node_class, node = configured_node
    own = f"/{node.get_name()}/"
    names = {("topic", p.topic_name) for p in node.publishers} | {("topic", s.topic_name) for s in node.subscriptions}
    names |= {("service", "/" + s.srv_name.lstrip("/")) for s in node.services}
    every_topic = "every topic of deploy_ros.model.topics.TOPICS" in " ".join(node_class.__doc__.split())
    undocumented = sorted(name for kind, name in names if name not in BUILT_IN_ENDPOINTS
                          and name.removeprefix(own) not in BUILT_IN_SERVICES
                          and name not in node_class.__doc__
                          and not (every_topic and name in {t.name for t in topics.TOPICS}))
    assert not undocumented, f"{node_class.__name__} docstring misses {undocumented}"


BUILT_IN = ("use_sim_time", "start_type_description_service")
"""Parameters every rclpy node declares."""
SHARED = (CLOCK_OFFSET_PARAMETER,)
"""Parameters every deploy_ros node declares through a helper of nodes/common.py, documented there."""
BUILT_IN_ENDPOINTS = ("/rosout", "/parameter_events")
"""Topics every rclpy node publishes."""
BUILT_IN_SERVICES = ("describe_parameters", "get_parameter_types", "get_parameters", "list_parameters",
                     "set_parameters", "set_parameters_atomically", "get_type_description", "change_state",
                     "get_state", "get_available_states", "get_available_transitions", "get_transition_graph",
                     "transition_event")
"""Services (and the transition_event topic) every rclpy lifecycle node has under its name."""


def _documented(name: str, doc: str) -> bool:
    """A parameter is documented when its name appears, or its family does: a docstring line with
    "first.<...>" and, for three-part names, the last part as a word (thresholds.<channel>.warn,
    "cusum.<strip channel>.drift / .warn / .fatal")."""
    if re.search(rf"(?<![\w.]){re.escape(name)}(?![\w])", doc):
        return True
    parts = name.split(".")
    if len(parts) < 2:
        return False
    for line in doc.splitlines():
        if f"{parts[0]}.<" in line and (len(parts) == 2 or re.search(rf"\b{re.escape(parts[-1])}\b", line)):
            return True
    return False


# ------------------------------------------------------------------ the managed-node pattern

def test_a_managed_node_makes_its_entities_in_configure_runs_them_only_while_active_and_releases_them(
        rclpy_default_context):
    from rcl_interfaces.msg import Log
    from rclpy.lifecycle import TransitionCallbackReturn

    from deploy_ros.model import topics
    from deploy_ros.nodes.common import ManagedNode, declare, finite_positive, value
    from deploy_ros.nodes.qos import create_topic_publisher

    calls = []

    class Probe(ManagedNode):
        def __init__(self):
            super().__init__("probe")
            declare(self, "rate_hz", 10.0, "probe rate")

        def configure(self):
            calls.append("configure")
            rate = finite_positive("rate_hz", value(self, "rate_hz"))
            self.publisher = create_topic_publisher(self, Log, topics.DIAGNOSTICS)
            self.messages = []
            self.subscription = self.create_subscription(Log, "/probe_in", self.messages.append, 10)
            self.timer = self.create_timer(1.0 / rate, lambda: None)

        def release(self):
            calls.append("release")

    node = Probe()
    try:
        baseline = (len(list(node.publishers)), len(list(node.subscriptions)), len(list(node.timers)))
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.timer.is_canceled() and not node.publisher.is_activated
        node.subscription.callback(Log())
        assert node.messages == []  # not ACTIVE: dropped
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert not node.timer.is_canceled() and node.publisher.is_activated
        node.subscription.callback(Log())
        assert len(node.messages) == 1
        assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        assert node.timer.is_canceled() and not node.publisher.is_activated
        assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert calls == ["configure", "release"]
        assert (len(list(node.publishers)), len(list(node.subscriptions)), len(list(node.timers))) == baseline
        # a bad parameter: FAILURE, UNCONFIGURED, nothing left made; fixed, it configures again
        node.set_parameters([rclpy.parameter.Parameter("rate_hz", value=-1.0)])
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert (len(list(node.publishers)), len(list(node.subscriptions)), len(list(node.timers))) == baseline
        node.set_parameters([rclpy.parameter.Parameter("rate_hz", value=5.0)])
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    finally:
        node.destroy_node()
    assert calls == ["configure", "release", "configure", "configure", "release"]
