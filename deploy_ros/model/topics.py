"""The topic table of deploy_ros as plain data: every topic, service and action, with its
type, QoS, rate, publishers and subscribers.

No rclpy here, so pure code and tests can use it; deploy_ros.nodes.qos turns a QosSpec into an
rclpy QoSProfile. docs/interfaces.md documents the same table, and test/interfaces/test_icd.py checks that
the two agree.

Node names used in publishers/subscribers: the nodes of this package (sequencer,
hairpin_actuator, coil_mechanism, predictor, monitor, structure_simulator, and recorder, which
subscribes to every topic to record the run), ``launcher`` (``deploy-ros launch``: starts the
nodes, runs the deployment, shows live progress) and ``flight_software`` (an external
integrator). test/interfaces/test_icd.py starts the package's nodes and the launcher's session and checks
that they publish and subscribe to exactly what is listed here.
"""

from dataclasses import dataclass

RELIABILITIES = ("reliable", "best_effort")
DURABILITIES = ("volatile", "transient_local")

NAMESPACE = "/deploy"
SEQUENCER = "/sequencer"


@dataclass(frozen=True)
class QosSpec:
    """History is always keep_last with this depth."""

    reliability: str
    durability: str
    depth: int

    def __post_init__(self):
        if self.reliability not in RELIABILITIES:
            raise ValueError(f"reliability: {self.reliability!r} is not one of {RELIABILITIES}")
        if self.durability not in DURABILITIES:
            raise ValueError(f"durability: {self.durability!r} is not one of {DURABILITIES}")
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 1:
            raise ValueError(f"depth: {self.depth!r} is not an integer >= 1")


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  # "package/msg/Name"
    qos: QosSpec
    rate: str  # when it is published, for people
    publishers: tuple
    subscribers: tuple


@dataclass(frozen=True)
class Service:
    name: str
    type: str  # "package/srv/Name"
    server: str
    clients: tuple


@dataclass(frozen=True)
class Action:
    name: str
    type: str  # "package/action/Name"
    server: str
    clients: tuple


# rclpy's defaults for services and for the services and feedback topic of an action.
SERVICES_DEFAULT_QOS = QosSpec("reliable", "volatile", 10)


def _msg(name: str) -> str:
    return f"deploy_ros_msgs/msg/{name}"


RELEASE_COMMAND = Topic(
    f"{NAMESPACE}/release_command", _msg("ReleaseCommand"),
    QosSpec("reliable", "volatile", 50), "on command (ARM/FIRE bursts per release step)",
    ("sequencer",), ("hairpin_actuator", "recorder"))
ACTUATOR_ACK = Topic(
    f"{NAMESPACE}/actuator_ack", _msg("ActuatorAck"),
    QosSpec("reliable", "volatile", 100), "one per command received",
    ("hairpin_actuator",), ("sequencer", "recorder"))
ACTUATOR_STATUS = Topic(
    f"{NAMESPACE}/actuator_status", _msg("ActuatorStatus"),
    QosSpec("reliable", "transient_local", 50), "2 Hz per actuator + on change",
    ("hairpin_actuator",), ("sequencer", "predictor", "structure_simulator", "launcher", "recorder"))
COIL_COMMAND = Topic(
    f"{NAMESPACE}/coil_command", _msg("CoilCommand"),
    QosSpec("reliable", "volatile", 10), "on command",
    ("sequencer",), ("coil_mechanism", "recorder"))
COIL_STATE = Topic(
    f"{NAMESPACE}/coil_state", _msg("CoilState"),
    QosSpec("reliable", "volatile", 10), "20 Hz",
    ("coil_mechanism",), ("sequencer", "launcher", "recorder"))
EXPECTED_CONFIGURATION = Topic(
    f"{NAMESPACE}/expected_configuration", _msg("StructureConfiguration"),
    QosSpec("best_effort", "volatile", 10), "50 Hz (parameter)",
    ("predictor",), ("monitor", "launcher", "recorder"))
MEASURED_CONFIGURATION = Topic(
    f"{NAMESPACE}/measured_configuration", _msg("StructureConfiguration"),
    QosSpec("best_effort", "volatile", 10), "50 Hz",
    ("structure_simulator", "flight_software"), ("monitor", "predictor", "recorder"))
DIVERGENCE = Topic(
    f"{NAMESPACE}/divergence", _msg("DivergenceReport"),
    QosSpec("reliable", "volatile", 20), "10 Hz (heartbeat)",
    ("monitor",), ("sequencer", "launcher", "recorder"))
DIAGNOSTICS = Topic(
    "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
    QosSpec("reliable", "volatile", 10), "1 Hz",
    ("monitor", "lifecycle_manager"), ("launcher", "flight_software", "recorder"))
SEQUENCE_STATE = Topic(
    f"{NAMESPACE}/sequence_state", _msg("SequenceState"),
    QosSpec("reliable", "transient_local", 1), "on change + 2 Hz",
    ("sequencer",), ("predictor", "monitor", "structure_simulator", "launcher", "flight_software", "recorder"))
SEQUENCE_EVENTS = Topic(
    f"{NAMESPACE}/sequence_events", _msg("SequenceEvent"),
    QosSpec("reliable", "transient_local", 100), "on event",
    ("sequencer",), ("launcher", "flight_software", "recorder"))

INPUT_REJECTIONS = Topic(
    f"{NAMESPACE}/input_rejections", _msg("InputRejection"),
    QosSpec("reliable", "volatile", 100), "on every refused input",
    ("sequencer", "hairpin_actuator", "coil_mechanism", "predictor", "monitor", "structure_simulator"),
    ("flight_software", "recorder"))

TOPICS = (
    RELEASE_COMMAND, ACTUATOR_ACK, ACTUATOR_STATUS, COIL_COMMAND, COIL_STATE,
    EXPECTED_CONFIGURATION, MEASURED_CONFIGURATION, DIVERGENCE, DIAGNOSTICS,
    SEQUENCE_STATE, SEQUENCE_EVENTS, INPUT_REJECTIONS,
)

_OPERATORS = ("flight_software", "launcher")
"""Who runs a deployment and answers its holds: the launcher resumes and aborts; the rest is flight software's."""

VALIDATE = Service(f"{SEQUENCER}/validate", "deploy_ros_msgs/srv/ValidateSequence",
                   "sequencer", ("flight_software",))
HOLD = Service(f"{SEQUENCER}/hold", "deploy_ros_msgs/srv/OperatorCommand",
               "sequencer", ("flight_software",))
RESUME = Service(f"{SEQUENCER}/resume", "deploy_ros_msgs/srv/OperatorCommand",
                 "sequencer", _OPERATORS)
ABORT = Service(f"{SEQUENCER}/abort", "deploy_ros_msgs/srv/OperatorCommand",
                "sequencer", _OPERATORS)
CONFIRM_STEP = Service(f"{SEQUENCER}/confirm_step", "deploy_ros_msgs/srv/ConfirmStep",
                       "sequencer", ("flight_software",))

SERVICES = (VALIDATE, HOLD, RESUME, ABORT, CONFIRM_STEP)

RUN_DEPLOYMENT = Action(f"{SEQUENCER}/run_deployment", "deploy_ros_msgs/action/RunDeployment",
                        "sequencer", _OPERATORS)

ACTIONS = (RUN_DEPLOYMENT,)


def _check_unique():
    names = [item.name for item in TOPICS + SERVICES + ACTIONS]
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise ValueError(f"interface names used twice: {duplicates}")


_check_unique()
