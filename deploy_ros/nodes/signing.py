"""Signed topics: a message a node acts on carries its sender's signature, checked before the
message is even deserialized.

Wire format: every signed message type ends with `uint64 auth_counter` and `uint8[<=64]
auth_tag`. The signature covers the serialized message (CDR, encapsulation header included) up
to the tag's length word, counter included, under the label "deploy_ros/<Type>/v1"; the tag is
appended after that word. The sender signs exactly the bytes it publishes, so the alignment
padding a serializer leaves uninitialized is covered as sent. Every signed type starts with its
stamp (a builtin_interfaces/Time or a std_msgs/Header), which is read from bytes 4..12.
"""
from __future__ import annotations

import struct
import time
from typing import Callable

from rclpy.serialization import deserialize_message, serialize_message

from deploy_ros.model.cdr import CdrReader
from deploy_ros.model.timebase import from_sec_nanosec
from deploy_ros.nodes.qos import create_topic_publisher, topic_qos
from deploy_ros.security.keys import SIGNATURE_BYTES, Keystore
from deploy_ros.security.messages import CheckBudget, Signer, Verifier

READER_DEPTH = 1000
"""The history a signed topic's reader keeps (at least; the writers keep the topic table's depth):
a flood of forgeries that arrives while the node is busy must not push the genuine messages out
of it before they are taken (a reliable one would be sent again only after the writer's next
heartbeat, a best-effort one is lost)."""


def reader_qos(topic):
    """The QoS of a reader that a flood must not overrun: the topic's, with at least READER_DEPTH of history."""
    qos = topic_qos(topic)
    qos.depth = max(qos.depth, READER_DEPTH)
    return qos


_TAG_WORD = struct.pack("<I", SIGNATURE_BYTES)
_SIGNED_TAIL = 4 + SIGNATURE_BYTES


def label(message_type) -> bytes:
    return f"deploy_ros/{message_type.__name__}/v1".encode()


def _counter_end(unsigned: bytes) -> int:
    """Where the 8-byte auth_counter ends in a message serialized with an empty auth_tag: the
    tag's length word follows it, perhaps with padding after the word."""
    end = len(unsigned) - 4
    return end if (end - 4) % 8 == 0 else end - 4


def sign_serialized(unsigned: bytes, signer: Signer) -> bytes:
    """The bytes to publish for a message serialized with an empty auth_tag: next counter in,
    signature appended."""
    end = _counter_end(unsigned)
    body = unsigned[:end - 8] + struct.pack("<Q", signer.next_counter())
    return body + _TAG_WORD + signer.sign(body)


def split_signed(raw: bytes) -> tuple[bytes, int, bytes]:
    """(signed body, counter, signature) of a received message; an empty signature when it
    carries none (or is too short to)."""
    end = len(raw) - _SIGNED_TAIL
    if end < 16 or (end - 4) % 8 or raw[end:end + 4] != _TAG_WORD:
        return raw, 0, b""
    return raw[:end], struct.unpack_from("<Q", raw, end - 8)[0], raw[end + 4:]


def message_stamp(raw: bytes) -> float:
    """The stamp every signed type begins with, s; NaN if the bytes hold none."""
    try:
        return from_sec_nanosec(*CdrReader(raw).stamp())
    except ValueError:
        return float("nan")


def actuator_principal(raw: bytes) -> str:
    """The actuator_id right after the stamp (ActuatorAck, ActuatorStatus): who signed it; "" if none."""
    try:
        reader = CdrReader(raw)
        reader.stamp()
        return reader.string()
    except ValueError:
        return ""


class SignedPublisher:
    """A publisher whose messages are signed by one of `principals` (the first unless named;
    unsigned when the keystore is None)."""

    def __init__(self, node, message_type, topic, keystore: Keystore | None, *principals: str):
        self._publisher = create_topic_publisher(node, message_type, topic)
        self._signers = ({} if keystore is None else
                         {p: Signer(keystore.private_key(p), label(message_type)) for p in principals})
        self._default = principals[0]

    def publish(self, message, principal: str | None = None) -> None:
        self.publish_serialized(serialize_message(message), principal)

    def publish_serialized(self, unsigned: bytes, principal: str | None = None) -> None:
        """Publish a message already serialized with an empty auth_tag."""
        if not self._signers:
            self._publisher.publish(unsigned)
            return
        self._publisher.publish(sign_serialized(unsigned, self._signers[principal or self._default]))


class SignedSubscription:
    """Delivers a topic's messages to `callback` only once they are authentic, new and fresh;
    each refused one goes to `rejections` with the reason and is never deserialized.

    `principal`: the sender expected, or a function of the raw bytes naming it (the actuator
    id); `now`: the ROS clock, s; `steady`: the clock of the check budgets; `rejections.reject(topic,
    reason)` hears every refusal. `deliver_raw`: hand the checked bytes instead of a message (the
    monitor's decoders).
    Without a keystore every message is delivered as it comes. The checks that cost nothing come
    first (Verifier.precheck: sender, counter, stamp); then at most CheckBudget's rate of each
    sender's messages is verified per second, the rest of a flood under that sender's name
    refused unchecked."""

    def __init__(self, node, message_type, topic, callback: Callable, keystore: Keystore | None,
                 principal: str | Callable[[bytes], str], now: Callable[[], float], rejections, future_tolerance_s: float = 0.5,
                 deliver_raw: bool = False, steady: Callable[[], float] = time.monotonic):
        self._type, self._topic_name = message_type, topic.name
        self._callback, self._now, self._steady, self._rejections = callback, now, steady, rejections
        self._principal = principal if callable(principal) else (lambda raw: principal)
        self._verifier = None if keystore is None else Verifier(keystore, label(message_type), future_tolerance_s)
        self._budgets: dict[str, CheckBudget] = {}  # per sender the precheck knows
        self._deliver_raw = deliver_raw
        node.create_subscription(message_type, topic.name, self._on_raw, reader_qos(topic), raw=True)

    def _budget(self, principal: str) -> CheckBudget:
        budget = self._budgets.get(principal)
        if budget is None:
            budget = self._budgets[principal] = CheckBudget()
        return budget

    def _on_raw(self, raw: bytes) -> None:
        if self._verifier is not None:
            principal = self._principal(raw)
            body, counter, signature = split_signed(raw)
            reason = self._verifier.precheck(principal, counter, message_stamp(raw), self._now(), signature)
            if reason is None and not self._budget(principal).allow(self._steady()):
                reason = f"over {principal}'s check budget: refused unchecked (a flood)"
            if reason is None:
                reason = self._verifier.signature_problem(principal, body, signature)
            if reason is not None:
                self._rejections.reject(self._topic_name, reason)
                return
            self._verifier.accept(principal, counter)
        if self._deliver_raw:
            self._callback(raw)
            return
        try:
            message = deserialize_message(raw, self._type)
        except Exception as error:  # rclpy raises a bare RuntimeError/TypeError on malformed bytes
            self._rejections.reject(self._topic_name, f"malformed message: {error}")
            return
        self._callback(message)
