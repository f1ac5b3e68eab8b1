"""The coil steps of the sequencer: the command of an UNCOIL or TENSION step, and the coil
mechanism's newest state with the checks that refuse a state the drum cannot be in."""
from __future__ import annotations


from deploy_ros.model.messages import COIL_MOVING, CoilAction, CoilCommand, CoilState, CoilStatus
from deploy_ros.model.validation import is_finite_number
from deploy_ros.sequencing.checks import check_stamp, is_integer, require
from deploy_ros.sequencing.sequence import TENSION, UNCOIL, Step

FULL_EXTENSION = 1.0
"""UNCOIL target: the whole star uncoiled."""

COIL_TARGET = {UNCOIL: CoilStatus.EXTENDED, TENSION: CoilStatus.TENSIONED}
"""The coil state that completes a coil step."""

DRUM_RATE_MARGIN = 1.5
"""A drum seen turning faster than this factor of the fastest uncoil rate of the sequence is
refused: no drum commanded at that rate can, so the state is not the drum's."""
DRUM_ANGLE_SLACK_RAD = 0.05
"""Drum angle change allowed on top of the rate limit (stamps are the sender's, not the drum's)."""
EXTENSION_SLACK = 0.02
"""How far a coil state's extension may stray from its drum angle times the ratio seen so far."""


def coil_command(step: Step, action: CoilAction, command_id: int, stamp: float) -> CoilCommand:
    """The coil command `action` of `step`: UNCOIL at the step's rate to full extension, TENSION
    to the step's tension, STOP."""
    return CoilCommand(
        stamp_s=stamp, expires_s=stamp + step.ack_timeout_s, command_id=command_id, step_index=step.index,
        action=action, rate_rad_s=step.rate_rad_s if action is CoilAction.UNCOIL else 0.0,
        target_extension=FULL_EXTENSION if action is CoilAction.UNCOIL else 0.0,
        tension_n=step.tension_n if action is CoilAction.TENSION_CORDS else 0.0)


class CoilTracker:
    """The coil mechanism's newest accepted state; a next one is plausible if the drum turned no
    faster than DRUM_RATE_MARGIN x `max_drum_rate` and its extension goes with its angle."""

    def __init__(self, max_drum_rate: float):
        self.state: CoilState | None = None
        self._max_drum_rate = max_drum_rate
        self._extension_per_rad: float | None = None  # seen once the drum has turned a radian

    @property
    def moving(self) -> bool:
        return self.state is not None and self.state.state in COIL_MOVING

    def check(self, coil: CoilState, now_stamp: float, future_tolerance_s: float, max_age_s: float) -> None:
        """Refuse (Rejected) a malformed coil state, one stamped in the future, older than
        `max_age_s` or not after the last, or one the drum cannot be in."""
        require(isinstance(coil, CoilState), f"not a CoilState: {coil!r}")
        require(is_integer(coil.state) and coil.state in tuple(CoilStatus),
                f"coil state {coil.state!r} is not a CoilState state")
        for name in ("stamp_s", "drum_angle_rad", "extension", "rate_rad_s", "cord_tension_n"):
            value = getattr(coil, name)
            require(is_finite_number(value), f"coil {name} {value!r} is not finite")
        for name in ("last_command_id", "last_rejected_command_id"):
            value = getattr(coil, name)
            require(is_integer(value) and value >= 0, f"coil {name} {value!r} is not a non-negative integer")
        require(isinstance(coil.brake_engaged, bool) and isinstance(coil.fault, str), "coil brake/fault mistyped")
        check_stamp("coil state", coil.stamp_s, now_stamp, future_tolerance_s, oldest=now_stamp - max_age_s,
                    previous=None if self.state is None else self.state.stamp_s)
        self._check_drum_motion(coil)

    def _check_drum_motion(self, coil: CoilState) -> None:
        """Refuse a coil state the drum cannot be in: turned faster than any uncoil rate allows
        since the last state, or an extension that does not go with its drum angle."""
        if self.state is not None:
            elapsed, turned = coil.stamp_s - self.state.stamp_s, abs(coil.drum_angle_rad - self.state.drum_angle_rad)
            limit = DRUM_RATE_MARGIN * self._max_drum_rate * elapsed + DRUM_ANGLE_SLACK_RAD
            require(turned <= limit, f"implausible coil state: drum turned {turned:.3f} rad in {elapsed:.3f} s "
                                     f"(at most {limit:.3f} rad at {DRUM_RATE_MARGIN:g} x {self._max_drum_rate:g} rad/s)")
        if self._extension_per_rad is not None:
            expected = self._extension_per_rad * coil.drum_angle_rad
            require(abs(coil.extension - expected) <= EXTENSION_SLACK,
                    f"implausible coil state: extension {coil.extension:.3f} at drum angle "
                    f"{coil.drum_angle_rad:.3f} rad, where the drum has shown {expected:.3f}")

    def accept(self, coil: CoilState) -> None:
        self.state = coil
        if self._extension_per_rad is None and coil.drum_angle_rad >= 1.0:
            self._extension_per_rad = coil.extension / coil.drum_angle_rad
