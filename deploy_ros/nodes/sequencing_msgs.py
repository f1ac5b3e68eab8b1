"""deploy_ros_msgs messages <-> the dataclasses of the sequencing and mock-hardware cores.

Field for field, no logic: values are copied as they are, so the cores see (and reject, with a
reason) whatever arrived. Times are exact: builtin_interfaces/Time <-> float seconds through
deploy_ros.model.timebase's nanosecond conversions, so a signature made on one side of DDS
verifies on the other. Structure configurations are deploy_ros.nodes.configuration_msgs.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from builtin_interfaces.msg import Time
from deploy_ros_msgs import action, msg, srv

from deploy_ros.model import messages
from deploy_ros.model.messages import ActuatorState, ActuatorStatus
from deploy_ros.model.sequence_state import SequenceStateView
from deploy_ros.model.timebase import from_sec_nanosec, sec_nanosec

if TYPE_CHECKING:  # the supervisor, with the planner it loads, is the sequencer's alone
    from deploy_ros.sequencing.supervisor import RunOutcome


def to_time(seconds: float) -> Time:
    """builtin_interfaces/Time of float seconds (exact nanoseconds; negative times clamp to 0)."""
    sec, nanosec = sec_nanosec(max(0.0, seconds))
    return Time(sec=sec, nanosec=nanosec)


def from_time(stamp: Time) -> float:
    """Float seconds of a builtin_interfaces/Time."""
    return from_sec_nanosec(stamp.sec, stamp.nanosec)


def _enum_or_int(enum, value: int):
    """The enum member of a known value, else the raw int (the core rejects it with a reason)."""
    try:
        return enum(value)
    except ValueError:
        return int(value)


# ------------------------------------------------------------------ release commands

def release_command_msg(command: messages.ReleaseCommand, auth_tag: bytes = b"") -> msg.ReleaseCommand:
    out = msg.ReleaseCommand()
    out.stamp, out.expires = to_time(command.stamp_s), to_time(command.expires_s)
    out.actuator_id, out.set_id = command.actuator_id, command.set_id
    out.step_index, out.action = int(command.step_index), int(command.action)
    out.command_id, out.arm_token = int(command.command_id), int(command.arm_token)
    out.auth_tag = list(auth_tag)
    return out


def release_command(message: msg.ReleaseCommand) -> tuple[messages.ReleaseCommand, bytes]:
    """The command and its auth_tag."""
    command = messages.ReleaseCommand(
        stamp_s=from_time(message.stamp), expires_s=from_time(message.expires),
        actuator_id=message.actuator_id, set_id=message.set_id, step_index=int(message.step_index),
        action=_enum_or_int(messages.ReleaseAction, message.action), command_id=int(message.command_id),
        arm_token=int(message.arm_token))
    return command, bytes(message.auth_tag)


# ------------------------------------------------------------------ coil commands

def coil_command_msg(command: messages.CoilCommand, auth_tag: bytes = b"") -> msg.CoilCommand:
    out = msg.CoilCommand()
    out.stamp, out.expires = to_time(command.stamp_s), to_time(command.expires_s)
    out.command_id, out.step_index, out.action = int(command.command_id), int(command.step_index), int(command.action)
    out.rate_rad_s, out.target_extension = float(command.rate_rad_s), float(command.target_extension)
    out.tension_n = float(command.tension_n)
    out.auth_tag = list(auth_tag)
    return out


def coil_command(message: msg.CoilCommand) -> tuple[messages.CoilCommand, bytes]:
    command = messages.CoilCommand(
        stamp_s=from_time(message.stamp), expires_s=from_time(message.expires),
        command_id=int(message.command_id), step_index=int(message.step_index),
        action=_enum_or_int(messages.CoilAction, message.action), rate_rad_s=message.rate_rad_s,
        target_extension=message.target_extension, tension_n=message.tension_n)
    return command, bytes(message.auth_tag)


# ------------------------------------------------------------------ acknowledgements, status

def ack_msg(ack: messages.ActuatorAck) -> msg.ActuatorAck:
    out = msg.ActuatorAck()
    out.stamp = to_time(ack.stamp_s)
    out.actuator_id, out.command_id = ack.actuator_id, int(ack.command_id)
    out.action, out.result, out.reason = int(ack.action), int(ack.result), ack.reason
    return out


def ack(message: msg.ActuatorAck) -> messages.ActuatorAck:
    return messages.ActuatorAck(stamp_s=from_time(message.stamp), actuator_id=message.actuator_id,
                            command_id=int(message.command_id), action=int(message.action),
                            result=int(message.result), reason=message.reason)


def actuator_status_msg(status: ActuatorStatus) -> msg.ActuatorStatus:
    out = msg.ActuatorStatus()
    out.stamp = to_time(status.stamp_s)
    out.actuator_id, out.set_id, out.state = status.actuator_id, status.set_id, int(status.state)
    out.last_command_id, out.fault = int(status.last_command_id), status.fault
    return out


def actuator_status(message: msg.ActuatorStatus) -> ActuatorStatus:
    return ActuatorStatus(stamp_s=from_time(message.stamp), actuator_id=message.actuator_id, set_id=message.set_id,
                          state=_enum_or_int(ActuatorState, message.state),
                          last_command_id=int(message.last_command_id), fault=message.fault)


# ------------------------------------------------------------------ coil state

def coil_state_msg(state: messages.CoilState) -> msg.CoilState:
    out = msg.CoilState()
    out.stamp = to_time(state.stamp_s)
    out.state = int(state.state)
    out.drum_angle_rad, out.extension = float(state.drum_angle_rad), float(state.extension)
    out.rate_rad_s, out.brake_engaged = float(state.rate_rad_s), bool(state.brake_engaged)
    out.cord_tension_n = float(state.cord_tension_n)
    out.last_command_id = int(state.last_command_id)
    out.last_rejected_command_id = int(state.last_rejected_command_id)
    out.fault = state.fault
    return out


def coil_state(message: msg.CoilState) -> messages.CoilState:
    return messages.CoilState(
        stamp_s=from_time(message.stamp), state=int(message.state), drum_angle_rad=message.drum_angle_rad,
        extension=message.extension, rate_rad_s=message.rate_rad_s, brake_engaged=bool(message.brake_engaged),
        cord_tension_n=message.cord_tension_n, last_command_id=int(message.last_command_id),
        last_rejected_command_id=int(message.last_rejected_command_id), fault=message.fault)


# ------------------------------------------------------------------ divergence

def divergence_report(message: msg.DivergenceReport) -> messages.DivergenceReport:
    """The verdict the sequencer reacts to (the per-channel detail stays in the message)."""
    return messages.DivergenceReport(
        stamp_s=from_time(message.header.stamp), level=int(message.level), step_index=int(message.step_index),
        step_settled=bool(message.step_settled), measurement_age_s=message.measurement_age_s,
        summary=message.summary)


def divergence_report_msg(verdict, frame_id: str = "structure") -> msg.DivergenceReport:
    """A monitor verdict (deploy_ros.monitoring.monitor.MonitorVerdict) with its channel results."""
    out = msg.DivergenceReport()
    out.header.stamp, out.header.frame_id = to_time(verdict.stamp_s), frame_id
    out.level, out.step_index = int(verdict.level), int(verdict.step_index)
    out.step_settled = bool(verdict.step_settled)
    out.measurement_age_s = float(min(verdict.measurement_age_s, 1e9))  # inf (never measured) as 1e9 s
    out.summary = verdict.summary
    out.fold_progress = [float(v) for v in verdict.fold_progress]
    out.time_scale, out.notes = float(verdict.time_scale), verdict.notes
    channels = []
    for result in verdict.channels:
        channel = msg.DivergenceChannel()
        channel.arm, channel.square = int(result.arm), int(result.square)
        channel.channel, channel.detector, channel.level = result.channel, result.detector, int(result.level)
        channel.residual, channel.statistic = float(result.residual), float(result.statistic)
        channel.threshold, channel.persistence = float(result.threshold), int(result.persistence)
        channels.append(channel)
    out.channels = channels
    return out


# ------------------------------------------------------------------ sequencer outputs

def event_msg(event: messages.SequenceEvent, frame_id: str = "") -> msg.SequenceEvent:
    out = msg.SequenceEvent()
    out.header.stamp, out.header.frame_id = to_time(event.stamp_s), frame_id
    out.severity, out.code = int(event.severity), str(event.code)
    out.step_index, out.step_id = int(event.step_index), event.step_id or ""
    out.actuator_id, out.detail = event.actuator_id, event.detail
    return out


def sequence_state_view(message: msg.SequenceState) -> SequenceStateView:
    return SequenceStateView(stamp_s=from_time(message.header.stamp), state=int(message.state),
                             stage=int(message.stage), step_index=int(message.step_index),
                             step_count=int(message.step_count), sequence_checksum=message.sequence_checksum)


def sequence_state_msg(snapshot: messages.SequencerSnapshot) -> msg.SequenceState:
    out = msg.SequenceState()
    out.header.stamp = to_time(snapshot.stamp_s)
    out.state, out.stage = int(snapshot.state), int(snapshot.stage)
    out.sequence_id, out.sequence_checksum = snapshot.sequence_id or "", snapshot.sequence_checksum
    out.step_index, out.step_count = int(snapshot.step_index), int(snapshot.step_count)
    out.step_id, out.step_kind = snapshot.step_id or "", snapshot.step_kind or ""
    out.step_mode = bool(snapshot.step_mode)
    out.released_sets = list(snapshot.released_sets)
    out.step_elapsed_s, out.reason = float(snapshot.step_elapsed_s), snapshot.reason
    return out


def idle_state_msg(stamp_s: float, reason: str) -> msg.SequenceState:
    """The state of a sequencer with no sequence loaded, and why."""
    out = msg.SequenceState(state=msg.SequenceState.IDLE, reason=reason)
    out.header.stamp = to_time(stamp_s)
    return out


def run_deployment_feedback(snapshot: messages.SequencerSnapshot) -> action.RunDeployment.Feedback:
    return action.RunDeployment.Feedback(
        step_index=snapshot.step_index, step_count=snapshot.step_count, step_id=snapshot.step_id or "",
        state=int(snapshot.state), stage=int(snapshot.stage), step_elapsed_s=float(snapshot.step_elapsed_s),
        elapsed_s=float(snapshot.elapsed_s))


def run_deployment_result(outcome: RunOutcome) -> action.RunDeployment.Result:
    return action.RunDeployment.Result(
        success=outcome.success, final_state=int(outcome.final_state), steps_completed=outcome.steps_completed,
        released_sets=list(outcome.released_sets), reason=outcome.reason)


# ------------------------------------------------------------------ operator requests

def operator_command_request_msg(request: messages.OperatorCommandRequest, auth_tag: bytes = b"") -> srv.OperatorCommand.Request:
    """The message of a hold, resume or abort request (`command` is the service it goes to, not a field)."""
    return srv.OperatorCommand.Request(reason=request.reason, stamp=to_time(request.stamp_s),
                                       auth_counter=int(request.auth_counter), auth_tag=list(auth_tag))


def operator_command_request(message: srv.OperatorCommand.Request, command: str) -> tuple[messages.OperatorCommandRequest, bytes]:
    """The request received by the `command` service, and its auth_tag."""
    return messages.OperatorCommandRequest(command, message.reason, from_time(message.stamp),
                                       int(message.auth_counter)), bytes(message.auth_tag)


def confirm_step_request_msg(request: messages.ConfirmStepRequest, auth_tag: bytes = b"") -> srv.ConfirmStep.Request:
    return srv.ConfirmStep.Request(step_index=int(request.step_index), stamp=to_time(request.stamp_s),
                                   auth_counter=int(request.auth_counter), auth_tag=list(auth_tag))


def confirm_step_request(message: srv.ConfirmStep.Request) -> tuple[messages.ConfirmStepRequest, bytes]:
    return messages.ConfirmStepRequest(int(message.step_index), from_time(message.stamp),
                                   int(message.auth_counter)), bytes(message.auth_tag)


def validate_sequence_request_msg(request: messages.ValidateSequenceRequest,
                                  auth_tag: bytes = b"") -> srv.ValidateSequence.Request:
    return srv.ValidateSequence.Request(sequence_yaml=request.sequence_yaml, load=bool(request.load),
                                        stamp=to_time(request.stamp_s), auth_counter=int(request.auth_counter),
                                        auth_tag=list(auth_tag))


def validate_sequence_request(message: srv.ValidateSequence.Request) -> tuple[messages.ValidateSequenceRequest, bytes]:
    return messages.ValidateSequenceRequest(message.sequence_yaml, bool(message.load), from_time(message.stamp),
                                        int(message.auth_counter)), bytes(message.auth_tag)


def run_deployment_goal_msg(goal: messages.RunDeploymentGoal, auth_tag: bytes = b"") -> action.RunDeployment.Goal:
    return action.RunDeployment.Goal(sequence_checksum=goal.sequence_checksum, step_mode=bool(goal.step_mode),
                                     stamp=to_time(goal.stamp_s), auth_counter=int(goal.auth_counter),
                                     auth_tag=list(auth_tag))


def run_deployment_goal(message: action.RunDeployment.Goal) -> tuple[messages.RunDeploymentGoal, bytes]:
    return messages.RunDeploymentGoal(message.sequence_checksum, bool(message.step_mode), from_time(message.stamp),
                                  int(message.auth_counter)), bytes(message.auth_tag)
