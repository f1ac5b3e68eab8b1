"""Signing and checking the messages nodes act on, apart from commands: who sent it (a
signature by the principal's key), that it is not a replay (a per-sender counter that only
grows) and that it is fresh (its stamp near the receiver's clock).

What is signed is opaque bytes here (the node shells pass the serialized message, see
deploy_ros.nodes.signing); `label` names the message type, so a signature over one type never
verifies as another. A message is checked in two parts, `precheck` (what costs nothing) then
`signature_problem`; checking changes nothing; `accept` records the counter.
"""
from __future__ import annotations

import time
from typing import Callable

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from deploy_ros.model.validation import is_finite_number
from deploy_ros.security.keys import Keystore, sign, verify

MAX_MESSAGE_AGE_S = 30.0
"""Default oldest stamp a signed message may carry: replay protection after the receiver
restarts (its counters start empty), not a liveness timeout; the cores judge staleness."""


class Signer:
    """Signs the messages one principal sends on one topic, each with the next counter.

    The counter follows `clock_ns` (the wall clock in ns) and never repeats: it keeps growing
    across a restart of the sender, so a receiver that saw the old run accepts the new, and
    after another holder of the key has published it catches up at once."""

    def __init__(self, key: Ed25519PrivateKey, label: bytes, clock_ns: Callable[[], int] = time.time_ns):
        self._key = key
        self.label = label
        self._clock_ns = clock_ns
        self._counter = 0

    def next_counter(self) -> int:
        self._counter = max(self._counter + 1, self._clock_ns())
        return self._counter

    def sign(self, body: bytes) -> bytes:
        return sign(self._key, self.label, body)


class Verifier:
    """Checks one topic's signed messages against the keystore's public keys and remembers, per
    principal, the last counter accepted."""

    def __init__(self, keystore: Keystore, label: bytes, future_tolerance_s: float = 0.5,
                 max_age_s: float = MAX_MESSAGE_AGE_S):
        self._keystore = keystore
        self.label = label
        self._future_tolerance_s = future_tolerance_s
        self._max_age_s = max_age_s
        self._last: dict[str, int] = {}

    def precheck(self, principal: str, counter: int, stamp_s: float, now_s: float, signature: bytes) -> str | None:
        """Why the message is refused before its signature is verified (a sender the run does not
        have, no signature, a counter not after the sender's last, a stamp stale or in the
        future), or None: a replay, an old message or a stranger's costs no verification."""
        if self._keystore.public_key(principal) is None:
            return f"unknown sender {principal!r}: not a principal of this run"
        if len(signature) == 0:
            return f"unauthenticated: {principal} message carries no signature"
        last = self._last.get(principal, 0)
        if counter <= last:
            return f"replayed or out of order: {principal} counter {counter} is not after {last}"
        if not is_finite_number(stamp_s) or stamp_s < now_s - self._max_age_s:
            return f"stale: {principal} message stamped {now_s - stamp_s:.3f} s ago (at most {self._max_age_s:g} s)"
        if stamp_s > now_s + self._future_tolerance_s:
            return (f"{principal} message stamped {stamp_s - now_s:.3f} s in the future "
                    f"(tolerance {self._future_tolerance_s:g} s)")
        return None

    def signature_problem(self, principal: str, body: bytes, signature: bytes) -> str | None:
        """Why the signature is not `principal`'s over `body` (a known principal), or None."""
        if not verify(self._keystore.public_key(principal), self.label, body, signature):
            return f"authentication failed: signature is not {principal}'s"
        return None

    def accept(self, principal: str, counter: int) -> None:
        self._last[principal] = counter


class CheckBudget:
    """How many messages of one sender a topic may have verified per second (a token bucket; the
    default is the predictor's highest rate, 1 kHz, well above every sender's nominal): beyond it
    the sender's messages are refused unchecked, so that verifying forgeries cannot take the
    node's whole CPU from its timers and its other topics. One per sender, charged only after the
    checks that cost nothing (Verifier.precheck): a forger naming one sender uses up that sender's
    share only, never another's, and replays or stale copies use up none."""

    def __init__(self, rate_hz: float = 1000.0, burst: float = 200.0):
        self._rate_hz, self._burst = rate_hz, burst
        self._tokens, self._at = burst, None

    def allow(self, now_s: float) -> bool:
        """Whether one more message may be checked at `now_s` (a steady clock)."""
        if self._at is not None:
            self._tokens = min(self._burst, self._tokens + (now_s - self._at) * self._rate_hz)
        self._at = now_s
        if self._tokens < 1.0:
            return False
        self._tokens -= 1.0
        return True
