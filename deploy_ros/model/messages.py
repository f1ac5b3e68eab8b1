"""Plain-Python mirrors of the deploy_ros_msgs messages the cores consume and produce.

Field for field the same as msg_defs/ (same names, same constants, test_model checks them) so
that the ROS node shells translate with no logic. Times (stamp_s, expires_s) are float seconds
of the sender's ROS clock, the stamp reading of deploy_ros.model.timebase
(builtin_interfaces/Time and std_msgs/Header stamps in the messages). Left to the node shell:
`auth_tag` (signed by the security layer after the core decides the command, or by the
operator's client for the requests) and the
DivergenceReport `channels` (the sequencer reacts only to the verdict).
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, StrEnum


class SequencerState(IntEnum):
    """deploy_ros_msgs/SequenceState state constants."""

    IDLE = 0
    READY = 1
    RUNNING = 2
    AWAITING_CONFIRM = 3
    HOLD = 4
    COMPLETE = 5
    ABORTED = 6
    SAFE_HOLD = 7


class Stage(IntEnum):
    """deploy_ros_msgs/SequenceState STAGE_* constants: where the current step is."""

    NONE = 0
    COMMANDING = 1
    SETTLING = 2
    DONE = 3


class ReleaseAction(IntEnum):
    """deploy_ros_msgs/ReleaseCommand action constants."""

    ARM = 1
    FIRE = 2
    DISARM = 3


class AckResult(IntEnum):
    """deploy_ros_msgs/ActuatorAck result constants."""

    ACCEPTED = 0
    RELEASED = 1
    ALREADY_RELEASED = 2
    REJECTED = 3
    FAILED = 4


RELEASED_RESULTS = (AckResult.RELEASED, AckResult.ALREADY_RELEASED)
"""Acknowledgements that mean the hairpin is out."""


class ActuatorState(IntEnum):
    """deploy_ros_msgs/ActuatorStatus state constants."""

    SAFE = 0
    ARMED = 1
    FIRING = 2
    RELEASED = 3
    FAULT = 4


class CoilAction(IntEnum):
    """deploy_ros_msgs/CoilCommand action constants."""

    UNCOIL = 1
    STOP = 2
    TENSION_CORDS = 3
    RELEASE_BRAKE = 4


class CoilStatus(IntEnum):
    """deploy_ros_msgs/CoilState state constants."""

    IDLE = 0
    UNCOILING = 1
    EXTENDED = 2
    TENSIONING = 3
    TENSIONED = 4
    STOPPED = 5
    JAMMED = 6


COIL_MOVING = (CoilStatus.UNCOILING, CoilStatus.TENSIONING)
"""The coil states in which the drum turns or the cords are being pulled: a STOP has work to do."""


class DivergenceLevel(IntEnum):
    """deploy_ros_msgs/DivergenceReport level constants."""

    OK = 0
    WARN = 1
    FATAL = 2
    STALE = 3


class Severity(IntEnum):
    """deploy_ros_msgs/SequenceEvent severity constants."""

    INFO = 0
    WARN = 1
    ERROR = 2


class EventCode(StrEnum):
    """Values of SequenceEvent.code emitted by the sequencer."""

    STEP_STARTED = "STEP_STARTED"
    AWAITING_CONFIRM = "AWAITING_CONFIRM"
    CONFIRMED = "CONFIRMED"
    ARM_SENT = "ARM_SENT"
    FIRE_SENT = "FIRE_SENT"
    DISARM_SENT = "DISARM_SENT"
    COIL_COMMAND_SENT = "COIL_COMMAND_SENT"
    ACK = "ACK"
    NACK = "NACK"
    UNEXPECTED_RELEASE = "UNEXPECTED_RELEASE"
    ACK_TIMEOUT = "ACK_TIMEOUT"
    SET_RELEASED = "SET_RELEASED"
    COIL_JAMMED = "COIL_JAMMED"
    SETTLED = "SETTLED"
    SETTLE_TIMEOUT = "SETTLE_TIMEOUT"
    DIVERGENCE = "DIVERGENCE"
    MONITOR_STALE = "MONITOR_STALE"
    HOLD = "HOLD"
    RESUMED = "RESUMED"
    ABORTED = "ABORTED"
    COMPLETE = "COMPLETE"
    SAFE_HOLD = "SAFE_HOLD"
    JOURNAL_RESTORED = "JOURNAL_RESTORED"
    JOURNAL_TORN_TAIL = "JOURNAL_TORN_TAIL"
    JOURNAL_FAILED = "JOURNAL_FAILED"
    INPUT_REJECTED = "INPUT_REJECTED"


@dataclass(frozen=True)
class ReleaseCommand:
    """deploy_ros_msgs/ReleaseCommand without auth_tag."""

    stamp_s: float
    expires_s: float
    actuator_id: str
    set_id: str
    step_index: int
    action: ReleaseAction
    command_id: int
    arm_token: int


@dataclass(frozen=True)
class CoilCommand:
    """deploy_ros_msgs/CoilCommand without auth_tag."""

    stamp_s: float
    expires_s: float
    command_id: int
    step_index: int
    action: CoilAction
    rate_rad_s: float = 0.0
    target_extension: float = 0.0
    tension_n: float = 0.0


@dataclass(frozen=True)
class ActuatorAck:
    """deploy_ros_msgs/ActuatorAck."""

    stamp_s: float
    actuator_id: str
    command_id: int
    action: int
    result: int
    reason: str = ""


@dataclass(frozen=True)
class ActuatorStatus:
    """deploy_ros_msgs/ActuatorStatus (stamp in float seconds)."""

    stamp_s: float
    actuator_id: str
    set_id: str
    state: ActuatorState
    last_command_id: int
    fault: str = ""


@dataclass(frozen=True)
class CoilState:
    """deploy_ros_msgs/CoilState."""

    stamp_s: float
    state: int
    drum_angle_rad: float = 0.0
    extension: float = 0.0
    rate_rad_s: float = 0.0
    brake_engaged: bool = True
    cord_tension_n: float = 0.0
    last_command_id: int = 0
    last_rejected_command_id: int = 0
    fault: str = ""


@dataclass(frozen=True)
class DivergenceReport:
    """deploy_ros_msgs/DivergenceReport without the per-channel detail."""

    stamp_s: float
    level: int
    step_index: int
    step_settled: bool
    measurement_age_s: float
    summary: str = ""


@dataclass(frozen=True)
class SequenceEvent:
    """deploy_ros_msgs/SequenceEvent."""

    stamp_s: float
    severity: Severity
    code: EventCode
    step_index: int
    step_id: str
    actuator_id: str = ""
    detail: str = ""


@dataclass(frozen=True)
class OperatorCommandRequest:
    """deploy_ros_msgs/OperatorCommand request without auth_tag, plus `command`: the service it
    was sent to ("hold", "resume" or "abort"), so a signature binds what it asks for."""

    command: str
    reason: str
    stamp_s: float
    auth_counter: int


@dataclass(frozen=True)
class ConfirmStepRequest:
    """deploy_ros_msgs/ConfirmStep request without auth_tag."""

    step_index: int
    stamp_s: float
    auth_counter: int


@dataclass(frozen=True)
class ValidateSequenceRequest:
    """deploy_ros_msgs/ValidateSequence request without auth_tag."""

    sequence_yaml: str
    load: bool
    stamp_s: float
    auth_counter: int


@dataclass(frozen=True)
class RunDeploymentGoal:
    """deploy_ros_msgs/RunDeployment goal without auth_tag."""

    sequence_checksum: str
    step_mode: bool
    stamp_s: float
    auth_counter: int


@dataclass(frozen=True)
class SequencerSnapshot:
    """deploy_ros_msgs/SequenceState, plus what RunDeployment feedback and result also need."""

    stamp_s: float
    state: SequencerState
    stage: Stage
    sequence_id: str
    sequence_checksum: str
    step_index: int
    step_count: int
    step_id: str
    step_kind: str
    step_mode: bool
    released_sets: tuple[str, ...]
    step_elapsed_s: float
    reason: str
    elapsed_s: float
    steps_completed: int
