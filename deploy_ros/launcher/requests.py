"""The operator's requests as deploy_ros_msgs messages: stamped on the client node's ROS clock,
counted and signed with the operator key (deploy_ros.security.operator); unsigned without a key.
The OperatorClient's (deploy_ros.launcher.client) requests; tests that call a service themselves
sign with it too."""
from __future__ import annotations

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from deploy_ros.model import messages
from deploy_ros.model.timebase import nanoseconds_to_seconds
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.security.operator import OperatorSigner


class OperatorRequests:
    def __init__(self, node, key: Ed25519PrivateKey | None):
        self._node = node
        self._signer = OperatorSigner(key)

    def _signed(self, request_type, to_msg, *fields):
        stamp_s = nanoseconds_to_seconds(self._node.get_clock().now().nanoseconds)
        request = request_type(*fields, stamp_s, self._signer.next_counter())
        return to_msg(request, self._signer.tag(request))

    def goal(self, step_mode: bool = False, sequence_checksum: str = ""):
        """A RunDeployment goal for the loaded sequence (the one of `sequence_checksum`, if given)."""
        return self._signed(messages.RunDeploymentGoal, sequencing_msgs.run_deployment_goal_msg, sequence_checksum, step_mode)

    def command(self, command: str, reason: str):
        """An OperatorCommand request for the `command` service: "hold", "resume" or "abort"."""
        return self._signed(messages.OperatorCommandRequest, sequencing_msgs.operator_command_request_msg, command, reason)

    def confirm_step(self, step_index: int):
        return self._signed(messages.ConfirmStepRequest, sequencing_msgs.confirm_step_request_msg, step_index)

    def validate(self, sequence_yaml: str = "", load: bool = False):
        """A ValidateSequence request: check `sequence_yaml` (empty: the loaded sequence), and load it."""
        return self._signed(messages.ValidateSequenceRequest, sequencing_msgs.validate_sequence_request_msg, sequence_yaml, load)
