"""The operator's authority: requests that move a deployment forward (a goal, resume,
confirm_step, loading a sequence) are signed with the operator's Ed25519 key, and the sequencer
admits them through an OperatorGate. Hold and abort are anyone's; they are checked only to report
whether the operator sent them.

Services and actions give rclpy only deserialized requests (re-serializing does not reproduce the
sender's bytes), so the signature covers a field-wise canonical encoding, as commands do
(deploy_ros.security.auth): the request type's label, then REQUEST_LAYOUTS' fields in order,
encoded by `encode_fields`. An OperatorCommand request also carries `command`, the service it is
sent to, so that a signed resume cannot be presented as anything else.
"""
from __future__ import annotations

import time
from typing import Union

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from deploy_ros.model.messages import (
    ConfirmStepRequest, OperatorCommandRequest, RunDeploymentGoal, ValidateSequenceRequest)
from deploy_ros.security.auth import encode_fields
from deploy_ros.security.keys import sign, verify

Request = Union[OperatorCommandRequest, ConfirmStepRequest, ValidateSequenceRequest, RunDeploymentGoal]

REQUEST_LAYOUTS = {
    OperatorCommandRequest: (b"deploy_ros/OperatorCommand/v1", (
        ("command", "string"), ("reason", "string"), ("stamp_s", "time"), ("auth_counter", "uint64"))),
    ConfirmStepRequest: (b"deploy_ros/ConfirmStep/v1", (
        ("step_index", "uint32"), ("stamp_s", "time"), ("auth_counter", "uint64"))),
    ValidateSequenceRequest: (b"deploy_ros/ValidateSequence/v1", (
        ("sequence_yaml", "string"), ("load", "bool"), ("stamp_s", "time"), ("auth_counter", "uint64"))),
    RunDeploymentGoal: (b"deploy_ros/RunDeployment/v1", (
        ("sequence_checksum", "string"), ("step_mode", "bool"), ("stamp_s", "time"), ("auth_counter", "uint64"))),
}
"""Per request type: signature label and (field, wire type) in order, auth_tag excluded."""

MAX_REQUEST_AGE_S = 10.0
"""Oldest stamp a signed request may carry: a request captured on its way, and held back, is
worthless after this; the counter refuses any request seen before."""


def _layout(request: Request):
    try:
        return REQUEST_LAYOUTS[type(request)]
    except KeyError:
        raise TypeError(f"no canonical layout for {type(request).__name__}") from None


def sign_request(key: Ed25519PrivateKey, request: Request) -> bytes:
    """The operator's signature of the request: what the client puts in auth_tag."""
    label, layout = _layout(request)
    return sign(key, label, encode_fields(request, layout))


class OperatorSigner:
    """The operator client's side: the next auth_counter and the tag of each request (unsigned,
    counter 0 and an empty tag, without a key).

    Counters follow the wall clock in ns (at least one more than the last), so they keep growing
    across a restart of the client and between clients that share the operator key."""

    def __init__(self, key: Ed25519PrivateKey | None, wall_ns=time.time_ns):
        self._key = key
        self._wall_ns = wall_ns
        self._last = 0

    def next_counter(self) -> int:
        if self._key is None:
            return 0
        self._last = max(self._last + 1, self._wall_ns())
        return self._last

    def tag(self, request: Request) -> bytes:
        return b"" if self._key is None else sign_request(self._key, request)


class OperatorGate:
    """Admits a request only if it carries the operator's signature (when a key is set), a counter
    above the last admitted one and a stamp no older than max_age_s nor more than
    future_tolerance_s ahead of `now` (the sequencer's ROS clock). Checking changes nothing;
    `admit` records the counter (in memory: after a restart of the sequencer, only max_age_s
    stands between a captured request and its replay)."""

    def __init__(self, public_key: Ed25519PublicKey | None, future_tolerance_s: float = 0.5,
                 max_age_s: float = MAX_REQUEST_AGE_S):
        self._key = public_key
        self._future_tolerance_s = future_tolerance_s
        self._max_age_s = max_age_s
        self.last_counter = 0

    @property
    def enabled(self) -> bool:
        """Whether requests must be signed (a key is set)."""
        return self._key is not None

    def check(self, request: Request, auth_tag, now_s: float) -> str | None:
        """None if the request is the operator's, new and fresh at `now_s` (or no key is set), else why not."""
        if self._key is None:
            return None
        if len(auth_tag) == 0:
            return "unauthenticated: auth_tag is empty and the operator's signature is required"
        label, layout = _layout(request)
        try:
            body = encode_fields(request, layout)
        except ValueError as error:
            return f"malformed request: {error}"
        if not verify(self._key, label, body, bytes(auth_tag)):
            return "authentication failed: auth_tag is not the operator's signature of this request"
        if request.auth_counter <= self.last_counter:
            return (f"replayed or out of order: auth_counter {request.auth_counter} is not after "
                    f"the last accepted {self.last_counter}")
        if request.stamp_s < now_s - self._max_age_s:
            return f"stale: stamped {now_s - request.stamp_s:.3f} s ago (at most {self._max_age_s:g} s)"
        if request.stamp_s > now_s + self._future_tolerance_s:
            return (f"stamped {request.stamp_s - now_s:.3f} s in the future "
                    f"(tolerance {self._future_tolerance_s:g} s)")
        return None

    def admit(self, request: Request) -> None:
        """Record a request acted on: later ones must carry a larger auth_counter than any so far."""
        if self._key is not None:
            self.last_counter = max(self.last_counter, request.auth_counter)
