"""Which actuators and mechanisms the sequencer can still hear, and which status reports it refuses.

Pure: times are passed in, on the sequencer node's clocks (deploy_ros.model.timebase: a `Now`, or one
float used as both readings). A report's stamp is judged against the stamp reading (the ROS
clock it was stamped on, in another process). Silence is counted on the steady reading, so that a
step of this node's ROS clock neither makes every source look lost at once (forward) nor keeps a
dead one looking alive for the length of the step (backward): a source counts as heard at the
steady instant its newest accepted report was made, i.e. when it arrived less the age its stamp
showed then. So a late report (an actuator's transient_local history, delivered after it died)
counts as old as it is, and a replayed one is refused (not after the last).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from deploy_ros.model.messages import ActuatorState, ActuatorStatus
from deploy_ros.model.timebase import Now, readings, stamp_of
from deploy_ros.model.validation import is_finite_number

COIL = "coil_mechanism"
"""The source name of the coil mechanism (its CoilState is its status)."""

STATUS_MAX_AGE_S = 10.0
"""An ActuatorStatus stamped longer ago is refused as stale. More than the transient_local history
of one actuator node can hold (depth 50 at 2 Hz for 4 actuators: about 6 s), so a late joiner's
history is accepted and anything older is a replay."""


def status_problem(status: ActuatorStatus, actuator_sets: Mapping[str, Sequence[str]] | None, now: Now | float,
                   future_tolerance_s: float, last_stamp_s: float | None = None) -> str | None:
    """Why an ActuatorStatus must be refused, or None: a stamp that is not finite, in the future,
    stale or not after `last_stamp_s` (against the stamp reading of `now`); an unknown state; an
    actuator or set the loaded sequence (`actuator_sets`, None = none loaded) does not have."""
    now = stamp_of(now)
    stamp, actuator = status.stamp_s, status.actuator_id
    if not is_finite_number(stamp):
        return f"status of {actuator!r}: stamp {stamp!r} is not finite"
    if stamp > now + future_tolerance_s:
        return f"status of {actuator!r} stamped {stamp - now:.3f} s in the future (tolerance {future_tolerance_s:g} s)"
    if now - stamp > STATUS_MAX_AGE_S:
        return f"status of {actuator!r} is stale: stamped {now - stamp:.3f} s ago (at most {STATUS_MAX_AGE_S:g} s)"
    if status.state not in tuple(ActuatorState):
        return f"status of {actuator!r}: unknown state {status.state!r}"
    if actuator_sets is not None:
        set_of = {a: set_id for set_id, members in actuator_sets.items() for a in members}
        if actuator not in set_of:
            return f"status of unknown actuator {actuator!r} (not in the loaded sequence)"
        if status.set_id != set_of[actuator]:
            return f"status of {actuator!r} names set {status.set_id!r}, but it belongs to {set_of[actuator]!r}"
    if last_stamp_s is not None and stamp <= last_stamp_s:
        return (f"status of {actuator!r} stamped {stamp:.6f}, not after its last {last_stamp_s:.6f} "
                f"(repeated or out of order)")
    return None


@dataclass(frozen=True)
class Heard:
    """What the sequencer hears, at one instant, of the sources it must hear then: the silent ones
    (seconds since last heard, None = never), the timeout that makes them so, and when each
    source was last heard (steady)."""

    silent: Mapping[str, float | None]
    timeout_s: float
    last_heard: Mapping[str, float]


class LivenessWatch:
    """When each source was last heard (steady time its newest accepted report was made); which
    are silent (never heard, or not within timeout_s on the steady clock). timeout_s = 0 watches
    nothing."""

    def __init__(self, timeout_s: float, future_tolerance_s: float = 0.5):
        self.timeout_s = timeout_s
        self.future_tolerance_s = future_tolerance_s
        self._last_heard: dict[str, float] = {}  # steady
        self._last_stamp: dict[str, float] = {}  # stamp of the newest accepted report

    def check_status(self, status: ActuatorStatus, actuator_sets: Mapping[str, Sequence[str]] | None,
                     now: Now | float, fired: Callable[[str], bool] = lambda actuator: True) -> str | None:
        """None if the status may be taken, else why not (status_problem, after this actuator's last;
        RELEASED from an actuator that `fired` says was never FIREd is implausible)."""
        problem = status_problem(status, actuator_sets, now, self.future_tolerance_s,
                                 self._last_stamp.get(status.actuator_id))
        if problem is None and status.state == ActuatorState.RELEASED and not fired(status.actuator_id):
            return f"implausible: {status.actuator_id} reports RELEASED though it was never FIREd"
        return problem

    def seen(self, source: str, stamp_s: float, now: Now | float) -> None:
        """Record an accepted report of `source` stamped `stamp_s`, received at `now`: heard at
        the steady instant `now.steady - age`, its age (now.stamp - stamp_s, not below 0) as it
        arrived."""
        steady, stamp = readings(now)
        heard = steady - max(0.0, stamp - stamp_s)
        self._last_heard[source] = max(heard, self._last_heard.get(source, -math.inf))
        self._last_stamp[source] = max(stamp_s, self._last_stamp.get(source, -math.inf))

    def silent(self, sources: Iterable[str], now: Now | float) -> dict[str, float | None]:
        """The silent ones among `sources`: source -> seconds since last heard on the steady clock
        (None = never)."""
        if self.timeout_s <= 0:
            return {}
        steady, _ = readings(now)
        out = {}
        for source in sources:
            last = self._last_heard.get(source)
            if last is None or steady - last > self.timeout_s:
                out[source] = None if last is None else steady - last
        return out


    def heard(self, sources: Iterable[str], now: Now | float) -> Heard:
        """What is heard of `sources` at `now` (their silent ones; every source's last hearing)."""
        return Heard(self.silent(sources, now), self.timeout_s, dict(self._last_heard))


def describe_silent(silent: Mapping[str, float | None]) -> str:
    """'set2_arm1 (silent 2.3 s), set2_arm2 (never reported)'."""
    return ", ".join(f"{a} (never reported)" if age is None else f"{a} (silent {age:.1f} s)"
                     for a, age in sorted(silent.items()))


class ReleaseInstants:
    """When each hairpin released, from the accepted status reports of the loaded sequence's
    actuators: the stamp of the first RELEASED report (capped at `now`). The predictor and the
    mock plant both clock each arm from it, so the two agree on when the structure started."""

    def __init__(self, actuator_sets: Mapping[str, Sequence[str]], future_tolerance_s: float = 0.5):
        self._actuator_sets = actuator_sets
        self._future_tolerance_s = future_tolerance_s
        self._last_stamp: dict[str, float] = {}
        self._released: dict[str, float] = {}

    def update(self, status: ActuatorStatus, now: Now | float) -> tuple[str | None, bool]:
        """(why the report is refused or None, whether it is a new release). Stamps only: the
        release instant is a stamp, compared with the measured configuration's stamps."""
        now = stamp_of(now)
        reason = status_problem(status, self._actuator_sets, now, self._future_tolerance_s,
                                self._last_stamp.get(status.actuator_id))
        if reason is not None:
            return reason, False
        self._last_stamp[status.actuator_id] = status.stamp_s
        if status.state != ActuatorState.RELEASED or status.actuator_id in self._released:
            return None, False
        self._released[status.actuator_id] = min(status.stamp_s, now)
        return None, True

    def instant(self, actuator_id: str) -> float | None:
        """When that hairpin released, or None."""
        return self._released.get(actuator_id)
