"""The two time bases of a node, as the pure cores take them, and the one exact conversion between
float seconds and the messages' integer nanoseconds.

A node reads two clocks, and every time it uses is one or the other:

- **steady**: seconds on a clock that never steps (CLOCK_MONOTONIC: NTP slews it, a
  settimeofday or an NTP step does not move it). Everything a node measures as a duration of its
  own counts on it: ack and settle timeouts, deadlines, the ARM window, release latency, how long
  ago a source was last heard, how long since a measurement arrived. A wall-clock step then
  neither expires every timeout at once (forward) nor freezes them all for the step's length
  (backward).
- **stamp**: seconds of the ROS clock (system time, or /clock with use_sim_time). What outgoing
  messages are stamped with, and what a received stamp is compared to (future, stale, expired).
  Stamps cross processes, each made on its sender's clock, so only this base can judge them; a
  node whose clock stepped then stamps what the others refuse (future or stale), and refuses
  theirs: the receivers see STALE or lose the sender and hold or abort, and nothing fires.

Rule of thumb: a difference of two readings of one node's own clock is steady; anything compared
with a stamp, or sent as one, is stamp. The cores take `now` as either a `Now` (both readings,
from the node shell) or one float used as both (one clock: tests, offline evaluation).

Times are float seconds in the cores, integer nanoseconds on the wire (builtin_interfaces/Time,
rclpy Time, signed canonical bytes). Every crossing goes through the functions below: for any
finite float s, sec_nanosec(s) read back by from_sec_nanosec gives a float with the same
nanoseconds, so a stamp that is signed, sent and received is the stamp that was signed
(rclpy's float helpers may be off by one nanosecond).
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from deploy_ros.model.validation import is_finite_number


@dataclass(frozen=True)
class Now:
    """One reading of a node's two clocks, in float seconds (see the module docstring)."""

    steady: float
    stamp: float


def readings(now: Now | float) -> tuple[float, float]:
    """(steady, stamp) of `now`: a Now, or one float that is both (a single clock)."""
    if isinstance(now, Now):
        return now.steady, now.stamp
    return now, now


def stamp_of(now: Now | float) -> float:
    """The stamp (ROS clock) reading of `now`."""
    return readings(now)[1]


def steady_of(now: Now | float) -> float:
    """The steady reading of `now`."""
    return readings(now)[0]


NANOSECONDS_PER_SECOND = 1_000_000_000


def seconds_to_nanoseconds(seconds: float) -> int:
    """Exact nanoseconds nearest to `seconds` (no float rounding on the way)."""
    if not is_finite_number(seconds):
        raise ValueError(f"time {seconds!r} is not finite")
    return round(Fraction(seconds) * NANOSECONDS_PER_SECOND)


def nanoseconds_to_seconds(nanoseconds: int) -> float:
    """Float seconds nearest to `nanoseconds` (correctly rounded integer division)."""
    return nanoseconds / NANOSECONDS_PER_SECOND


def sec_nanosec(seconds: float) -> tuple[int, int]:
    """(sec, nanosec) of a builtin_interfaces/Time for float seconds, exact to the nanosecond."""
    return divmod(seconds_to_nanoseconds(seconds), NANOSECONDS_PER_SECOND)


def from_sec_nanosec(sec: int, nanosec: int) -> float:
    """Float seconds of a builtin_interfaces/Time's (sec, nanosec)."""
    return nanoseconds_to_seconds(sec * NANOSECONDS_PER_SECOND + nanosec)
