"""A catalogue of bad inputs, one or more per topic that a node of deploy_ros subscribes to, each
with the nodes that must refuse it and a fragment of the reason they must give. Used by the soak
and by test/system/test_system_safety.py. None of them may change any state, even mid-deployment:
forged commands carry ids from FORGED_COMMAND_ID up, so an actuator that accepted one would say so.

Two kinds: a forger's (no key, or another principal's key: refused before the content is read)
and a faulty sender's (signed by the principal that sends that topic, with bad content: refused
by the content checks that stay behind the signature).
"""
from __future__ import annotations

import importlib
import itertools
import math
import secrets
from collections.abc import Callable
from dataclasses import dataclass

from rclpy.serialization import serialize_message

from deploy_ros.model import messages, topics
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.signing import label, sign_serialized
from deploy_ros.security import keys
from deploy_ros.security.auth import sign_command
from deploy_ros.security.keys import Keystore
from deploy_ros.security.messages import Signer
from deploy_ros.soak.audit import FORGED_COMMAND_ID

SEQUENCER, SET1, SET2, COIL = "/sequencer", "/hairpin_set1", "/hairpin_set2", "/coil_mechanism"
FOLLOWERS = ("/predictor", "/monitor", "/structure_simulator")
STATUS_READERS = (SEQUENCER, "/predictor", "/structure_simulator")


@dataclass(frozen=True)
class BadInput:
    """`make(now, keystore, template)` builds the message: now on the ROS clock, the run's
    keystore, a recent measured StructureConfiguration to corrupt (or None). `signed_by`: the
    principal whose key signs it on the wire (None: sent as made)."""

    name: str
    topic: topics.Topic
    nodes: tuple[str, ...]
    reason: str
    make: Callable
    signed_by: str | None = None

    def wire(self, now: float, keystore: Keystore, template) -> bytes:
        """The serialized message to publish."""
        message = self.make(now, keystore, template)
        raw = serialize_message(message)
        if self.signed_by is None:
            return raw
        return sign_serialized(raw, Signer(keystore.private_key(self.signed_by), label(type(message))))


_forged_ids = itertools.count(FORGED_COMMAND_ID)


def message_type(topic: topics.Topic):
    """The message class of a topic of the topic table."""
    package, kind, name = topic.type.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def _release(now, keystore, sign=True, tag=None, **changes):
    fields = dict(stamp_s=now, expires_s=now + 1.0, actuator_id="set1_arm0", set_id="set1", step_index=1,
                  action=messages.ReleaseAction.ARM, command_id=next(_forged_ids), arm_token=7)
    command = messages.ReleaseCommand(**{**fields, **changes})
    return sequencing_msgs.release_command_msg(command, tag if tag is not None else
                                         _sequencer_signature(keystore, command) if sign else b"")


def _coil(now, keystore, sign=True, tag=None, **changes):
    fields = dict(stamp_s=now, expires_s=now + 1.0, command_id=next(_forged_ids), step_index=0,
                  action=messages.CoilAction.UNCOIL, rate_rad_s=0.5, target_extension=1.0)
    command = messages.CoilCommand(**{**fields, **changes})
    return sequencing_msgs.coil_command_msg(command, tag if tag is not None else
                                      _sequencer_signature(keystore, command) if sign else b"")


def _sequencer_signature(keystore, command) -> bytes:
    return sign_command(keystore.private_key(keys.SEQUENCER), command)


def _ack(now, result=1, command_id=None):
    return sequencing_msgs.ack_msg(messages.ActuatorAck(now, "set1_arm0", next(_forged_ids) if command_id is None
                                              else command_id, 2, result))


def _status(now, actuator_id="set1_arm0", set_id="set1", state=0):
    from deploy_ros.model.messages import ActuatorStatus
    return sequencing_msgs.actuator_status_msg(ActuatorStatus(now, actuator_id, set_id, state, 0))


def _coil_state(now, **changes):
    return sequencing_msgs.coil_state_msg(messages.CoilState(**{**dict(stamp_s=now, state=0), **changes}))


def _report(now, **changes):
    from deploy_ros.monitoring.monitor import MonitorVerdict
    fields = dict(stamp_s=now, level=0, step_index=0, step_settled=False, measurement_age_s=0.01)
    return sequencing_msgs.divergence_report_msg(MonitorVerdict(**{**fields, **changes}))


def _state(now, **changes):
    from deploy_ros_msgs.msg import SequenceState
    fields = dict(state=SequenceState.RUNNING, stage=SequenceState.STAGE_SETTLING, step_index=1, step_count=4)
    message = SequenceState(**{**fields, **{k: v for k, v in changes.items() if k != "stamp_s"}})
    message.header.stamp = sequencing_msgs.to_time(changes.get("stamp_s", now))
    return message


def _configuration(template, now, corrupt):
    """A copy of `template` stamped `now`, without its sender's signature, changed by corrupt(message)."""
    from rclpy.serialization import deserialize_message
    message = deserialize_message(serialize_message(template), type(template))
    message.header.stamp = sequencing_msgs.to_time(now)
    message.auth_counter, message.auth_tag = 0, []
    corrupt(message)
    return message


def _nan_fold(message):
    message.squares[0].inner_fold_deg = math.nan


def _progress(message):
    message.step_progress = 2.0


def _unknown_strip(message):
    message.squares[0].arm = 9


MONITORING = ("/monitor", "/predictor")
"""The nodes that take measured configurations (the predictor learns from them)."""
UNSIGNED = "carries no signature"

CATALOGUE = (
    # A forger's: no key, or the key of a principal that does not send on that topic.
    BadInput("unauthenticated ARM", topics.RELEASE_COMMAND, (SET1,), "unauthenticated",
             lambda now, ks, _: _release(now, ks, sign=False)),
    BadInput("forged tag on a FIRE", topics.RELEASE_COMMAND, (SET2,), "authentication failed",
             lambda now, ks, _: _release(now, ks, tag=secrets.token_bytes(64), actuator_id="set2_arm0",
                                         set_id="set2", action=messages.ReleaseAction.FIRE)),
    BadInput("unauthenticated UNCOIL", topics.COIL_COMMAND, (COIL,), "unauthenticated",
             lambda now, ks, _: _coil(now, ks, sign=False)),
    BadInput("unsigned RELEASED status", topics.ACTUATOR_STATUS, STATUS_READERS, UNSIGNED,
             lambda now, ks, _: _status(now, actuator_id="set2_arm0", set_id="set2", state=3)),
    BadInput("RELEASED status signed by another actuator", topics.ACTUATOR_STATUS,
             STATUS_READERS, "not set2_arm1's",
             lambda now, ks, _: _status(now, actuator_id="set2_arm1", set_id="set2", state=3), "set1_arm0"),
    BadInput("unsigned RELEASED ack", topics.ACTUATOR_ACK, (SEQUENCER,), UNSIGNED,
             lambda now, ks, _: _ack(now, command_id=1)),
    BadInput("unsigned coil state EXTENDED", topics.COIL_STATE, (SEQUENCER,), UNSIGNED,
             lambda now, ks, _: _coil_state(now, state=2, extension=1.0)),
    BadInput("coil state EXTENDED signed by an actuator", topics.COIL_STATE, (SEQUENCER,),
             "not coil_mechanism's", lambda now, ks, _: _coil_state(now, state=2, extension=1.0), "set1_arm2"),
    BadInput("unsigned monitor report: settled", topics.DIVERGENCE, (SEQUENCER,), UNSIGNED,
             lambda now, ks, _: _report(now, step_index=1, step_settled=True)),
    BadInput("monitor report signed by the predictor", topics.DIVERGENCE, (SEQUENCER,), "not monitor's",
             lambda now, ks, _: _report(now, level=2), keys.PREDICTOR),
    BadInput("unsigned measured configuration", topics.MEASURED_CONFIGURATION, MONITORING, UNSIGNED,
             lambda now, ks, template: _configuration(template, now, _unknown_strip)),
    BadInput("unsigned expected configuration", topics.EXPECTED_CONFIGURATION, ("/monitor",), UNSIGNED,
             lambda now, ks, template: _configuration(template, now, _progress)),
    BadInput("unsigned sequence state", topics.SEQUENCE_STATE, FOLLOWERS, UNSIGNED,
             lambda now, ks, _: _state(now, step_index=2)),
    BadInput("status of an actuator the run does not have", topics.ACTUATOR_STATUS,
             STATUS_READERS, "not a principal",
             lambda now, ks, _: _status(now, actuator_id="set9_arm0", set_id="set9")),
    # A faulty sender's: signed by the principal of the topic, refused for what it says.
    BadInput("expired FIRE", topics.RELEASE_COMMAND, (SET1,), "expired",
             lambda now, ks, _: _release(now - 5.0, ks, expires_s=now - 4.0, action=messages.ReleaseAction.FIRE)),
    BadInput("ARM valid for an hour", topics.RELEASE_COMMAND, (SET1,), "valid for",
             lambda now, ks, _: _release(now, ks, expires_s=now + 3600.0)),
    BadInput("ARM stamped in the future", topics.RELEASE_COMMAND, (SET2,), "in the future",
             lambda now, ks, _: _release(now + 5.0, ks, expires_s=now + 6.0, actuator_id="set2_arm1",
                                         set_id="set2")),
    BadInput("ARM to the wrong set", topics.RELEASE_COMMAND, (SET1,), "set_id",
             lambda now, ks, _: _release(now, ks, actuator_id="set1_arm1", set_id="set2")),
    BadInput("unknown release action", topics.RELEASE_COMMAND, (SET2,), "unknown action",
             lambda now, ks, _: _release(now, ks, actuator_id="set2_arm2", set_id="set2", action=9)),
    BadInput("UNCOIL at a NaN rate", topics.COIL_COMMAND, (COIL,), "not finite",
             lambda now, ks, _: _coil(now, ks, tag=secrets.token_bytes(64), rate_rad_s=math.nan)),
    BadInput("coil command stamped in the future", topics.COIL_COMMAND, (COIL,), "in the future",
             lambda now, ks, _: _coil(now + 5.0, ks, expires_s=now + 6.0)),
    BadInput("status naming the wrong set", topics.ACTUATOR_STATUS, (SEQUENCER, "/structure_simulator"),
             "names set", lambda now, ks, _: _status(now + 0.001, actuator_id="set2_arm3", set_id="set1"),
             "set2_arm3"),
    BadInput("status stamped in the future", topics.ACTUATOR_STATUS, (SEQUENCER, "/structure_simulator"),
             "in the future", lambda now, ks, _: _status(now + 5.0, actuator_id="set1_arm3"), "set1_arm3"),
    BadInput("ack of a command never sent", topics.ACTUATOR_ACK, (SEQUENCER,), "unknown command id",
             lambda now, ks, _: _ack(now), "set1_arm0"),
    BadInput("coil state with an infinite extension", topics.COIL_STATE, (SEQUENCER,), "not finite",
             lambda now, ks, _: _coil_state(now, extension=math.inf), keys.COIL_MECHANISM),
    BadInput("coil state of unknown state", topics.COIL_STATE, (SEQUENCER,), "is not a CoilState",
             lambda now, ks, _: _coil_state(now, state=42), keys.COIL_MECHANISM),
    BadInput("monitor report of level 7", topics.DIVERGENCE, (SEQUENCER,), "is not a level",
             lambda now, ks, _: _report(now, level=7), keys.MONITOR),
    BadInput("stale monitor report", topics.DIVERGENCE, (SEQUENCER,), "is stale",
             lambda now, ks, _: _report(now - 10.0), keys.MONITOR),
    BadInput("measured configuration with a NaN fold", topics.MEASURED_CONFIGURATION, ("/monitor",),
             "non-finite", lambda now, ks, template: _configuration(template, now, _nan_fold), keys.SENSOR),
    BadInput("measured configuration of an unknown strip", topics.MEASURED_CONFIGURATION, ("/monitor",),
             "unknown strip", lambda now, ks, template: _configuration(template, now, _unknown_strip), keys.SENSOR),
    BadInput("expected configuration 200 % along its step", topics.EXPECTED_CONFIGURATION, ("/monitor",),
             "step_progress", lambda now, ks, template: _configuration(template, now, _progress), keys.PREDICTOR),
    BadInput("sequence state of step 9 of 4", topics.SEQUENCE_STATE, FOLLOWERS, "outside the 4 steps",
             lambda now, ks, _: _state(now, step_index=9), keys.SEQUENCER),
    BadInput("sequence state stamped in the future", topics.SEQUENCE_STATE, FOLLOWERS, "in the future",
             lambda now, ks, _: _state(now, stamp_s=now + 5.0), keys.SEQUENCER),
)
"""Every entry: refused by its nodes with the reason, and nothing changes."""
