"""The two time bases of a node, as the pure cores take them (issue 8: clock jumps).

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
"""
from __future__ import annotations

from dataclasses import dataclass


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
