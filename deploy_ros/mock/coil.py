"""Mock coil mechanism: uncoils the star at a commanded drum rate under an acceleration limit,
holds on its brake when stopped, then tensions the diagonal cords; a jam can be injected.

Geometry: the four arms wrap a drum (hub) of radius drum_radius_m at constant radius (strip
thickness neglected), so uncoiling by drum angle theta pays out drum_radius_m * theta of each
arm and extension = theta / full_extension_angle_rad with
full_extension_angle_rad = arm_length_m / drum_radius_m. The default lengths are illustrative
(arm about half the diagonal of the 1.7 m prototype), not measured. Cord tension ramps at
tension_rate_n_s up to at most max_cord_tension_n: the prototype's spring retractor applied
under 4 N.

With a state file (`store`) the mechanism survives its own restart: the last accepted and
rejected command ids (no command from before the restart can be replayed), the state, drum
angle, brake and cord tension are saved on every command and state change and every
SAVE_PERIOD_S while moving, and restored on start. A mechanism that was moving comes back
STOPPED with its brake on (its drive stopped with its controller).

Time (deploy_ros.model.timebase): `now` is a `Now` of the node's two readings, or one float
used as both. Commands are judged (expired, future) and CoilState stamped on the stamp reading;
motion is integrated and the state saved on the steady one, so a step of this node's clock
moves the drum not a radian (a forward hour used to integrate an hour of motion at once).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from deploy_ros.model.durable import StateFile
from deploy_ros.model.messages import COIL_MOVING, CoilAction, CoilCommand, CoilState, CoilStatus
from deploy_ros.model.timebase import Now, readings
from deploy_ros.model.validation import is_finite_number, require_finite_fields
from deploy_ros.security.auth import MAX_COMMAND_LIFETIME_S, CommandGate

SAVE_PERIOD_S = 0.5
"""While moving, the drum angle and tension are saved at least this often."""


@dataclass(frozen=True)
class CoilConfig:
    """Drum geometry, motion limits, cord tension limits, command stamp tolerance and the
    longest validity a command may claim."""

    drum_radius_m: float = 0.1
    arm_length_m: float = 1.2
    max_rate_rad_s: float = 2.0
    max_accel_rad_s2: float = 1.0
    max_cord_tension_n: float = 4.0
    tension_rate_n_s: float = 2.0
    future_tolerance_s: float = 0.5
    max_command_lifetime_s: float = MAX_COMMAND_LIFETIME_S

    def __post_init__(self):
        require_finite_fields(self)

    @property
    def full_extension_angle_rad(self) -> float:
        """Drum angle from coiled (extension 0) to the fully extended star (extension 1)."""
        return self.arm_length_m / self.drum_radius_m


class CoilMechanismCore:
    """The mock mechanism. `handle` commands and `step` regularly; `step` returns the CoilState
    to publish. `jam_at_extension` (None or 0..1, settable at run time) jams the drum when
    uncoiling reaches that extension."""

    def __init__(self, config: CoilConfig = CoilConfig(), key: bytes | None = None,
                 jam_at_extension: float | None = None, store: StateFile | None = None):
        """`store`: where the state survives a restart (restored here; ValueError if unusable)."""
        self.config = config
        self.jam_at_extension = jam_at_extension
        self._gate = CommandGate(key, config.future_tolerance_s, config.max_command_lifetime_s)
        self._status = CoilStatus.IDLE
        self._angle = 0.0
        self._rate = 0.0
        self._commanded_rate = 0.0
        self._target_angle = 0.0
        self._brake = True
        self._tension = 0.0
        self._tension_setpoint = 0.0
        self._fault = ""
        self._last_rejected_command_id = 0
        self._time: float | None = None
        self._store = store
        self._saved: tuple | None = None
        self._saved_at = -math.inf
        self.restored = self._restore() if store is not None else ""
        """What was restored from the state file, for the log ("" = nothing)."""

    @property
    def jam_at_extension(self) -> float | None:
        return self._jam_at_extension

    @jam_at_extension.setter
    def jam_at_extension(self, extension: float | None) -> None:
        if extension is not None and not 0 <= extension <= 1:
            raise ValueError(f"jam_at_extension = {extension!r} must be None or within 0..1")
        self._jam_at_extension = extension

    @property
    def extension(self) -> float:
        return self._angle / self.config.full_extension_angle_rad

    def handle(self, command: CoilCommand, now: Now | float, auth_tag: bytes = b"") -> str | None:
        """Advance to `now`, then apply the command: None if accepted (or the last accepted one
        again, not applied twice), else why it was rejected (and nothing changed but
        last_rejected_command_id, which an unauthenticated command leaves alone)."""
        steady, stamp = readings(now)
        self._advance(steady)
        reason = self._gate.check(command, auth_tag, stamp)
        if reason is not None and self._gate.is_repeat(command, auth_tag):
            return None  # the command again: it was accepted, and is not applied twice
        if reason is not None and self._gate.authentication_problem(command, auth_tag):
            return reason  # not the sequencer's: its refusal is not reported as one of the sequencer's
        reason = reason or self._apply(command)
        if reason is not None:
            self._last_rejected_command_id = command.command_id
        else:
            self._gate.admit(command, auth_tag)
        self._save(steady)
        return reason

    def step(self, now: Now | float) -> CoilState:
        """Advance the mechanism to `now` and return its state (stamped with the stamp reading)."""
        steady, stamp = readings(now)
        self._advance(steady)
        self._save(steady)
        return CoilState(
            stamp_s=stamp, state=self._status, drum_angle_rad=self._angle, extension=self.extension,
            rate_rad_s=self._rate, brake_engaged=self._brake, cord_tension_n=self._tension,
            last_command_id=self._gate.last_command_id,
            last_rejected_command_id=self._last_rejected_command_id, fault=self._fault)

    def _restore(self) -> str:
        saved = self._store.load()
        if saved is None:
            return ""
        try:
            status = CoilStatus[saved["status"]]
            values = {name: float(saved[name]) for name in ("angle", "tension", "tension_setpoint")}
            ids = {name: int(saved[name]) for name in ("last_command_id", "last_rejected_command_id")}
            brake, fault = bool(saved["brake"]), str(saved["fault"])
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"state file {self._store.path} is malformed: {error!r}") from None
        if not all(is_finite_number(v) and v >= 0 for v in values.values()):
            raise ValueError(f"state file {self._store.path} holds a negative or non-finite value: {values}")
        self._angle, self._tension, self._tension_setpoint = values["angle"], values["tension"], \
            values["tension_setpoint"]
        self._gate.last_command_id, self._last_rejected_command_id = ids["last_command_id"], \
            ids["last_rejected_command_id"]
        self._status, self._brake, self._fault = status, brake, fault
        if status in COIL_MOVING:
            self._stop(CoilStatus.STOPPED)
        return (f"restored {status.name} -> {self._status.name} at extension {self.extension:.3f}, "
                f"last command id {ids['last_command_id']}")

    def _save(self, now: float) -> None:
        """Save the state if it changed, or SAVE_PERIOD_S after the last save while moving."""
        if self._store is None:
            return
        changed = (self._status, self._brake, self._fault, self._gate.last_command_id,
                   self._last_rejected_command_id, self._tension_setpoint)
        if changed == self._saved and not (self._status in COIL_MOVING and now - self._saved_at >= SAVE_PERIOD_S):
            return
        self._store.save({"status": self._status.name, "angle": self._angle, "tension": self._tension,
                          "tension_setpoint": self._tension_setpoint, "brake": self._brake, "fault": self._fault,
                          "last_command_id": self._gate.last_command_id,
                          "last_rejected_command_id": self._last_rejected_command_id})
        self._saved, self._saved_at = changed, now

    def _apply(self, command: CoilCommand) -> str | None:
        """Apply an admitted command; None, or why it is refused (then nothing changes)."""
        if command.action not in tuple(CoilAction):
            return f"unknown action {command.action}"
        if command.action == CoilAction.STOP:
            self._halt()
            return None
        if self._status is CoilStatus.JAMMED:
            return f"mechanism jammed: {self._fault}"
        if command.action == CoilAction.UNCOIL:
            return self._uncoil(command)
        if command.action == CoilAction.TENSION_CORDS:
            return self._tension_cords(command)
        if self._status in COIL_MOVING:
            return "cannot release the brake while the mechanism is moving"
        self._brake = False
        return None

    def _halt(self) -> None:
        """STOP: the drum decelerates to rest within the acceleration limit, then brakes;
        tensioning holds the tension reached. Always accepted, even when jammed."""
        if self._status is CoilStatus.UNCOILING:
            self._commanded_rate = 0.0
        elif self._status is CoilStatus.TENSIONING:
            self._stop(CoilStatus.STOPPED)
        else:
            self._brake = True

    def _uncoil(self, command: CoilCommand) -> str | None:
        rate, target = command.rate_rad_s, command.target_extension
        if self._status in (CoilStatus.TENSIONING, CoilStatus.TENSIONED):
            return "cords are tensioned: uncoiling is over"
        if not (is_finite_number(rate) and 0 < rate <= self.config.max_rate_rad_s):
            return f"rate_rad_s = {rate!r} must be within (0, {self.config.max_rate_rad_s}]"
        if not (is_finite_number(target) and 0 <= target <= 1):
            return f"target_extension = {target!r} must be within 0..1"
        if target < self.extension:
            return f"target_extension {target} is below the current {self.extension:.4f}: recoiling is not supported"
        self._status = CoilStatus.UNCOILING
        self._commanded_rate = rate
        self._target_angle = target * self.config.full_extension_angle_rad
        self._brake = False
        return None

    def _tension_cords(self, command: CoilCommand) -> str | None:
        tension = command.tension_n
        if self._angle < self.config.full_extension_angle_rad:
            return f"cords can be tensioned only once fully extended (extension {self.extension:.4f})"
        if not (is_finite_number(tension) and 0 < tension <= self.config.max_cord_tension_n):
            return f"tension_n = {tension!r} must be within (0, {self.config.max_cord_tension_n}] N"
        self._status = CoilStatus.TENSIONING
        self._tension_setpoint = tension
        self._brake = True
        return None

    def _advance(self, now: float) -> None:
        """Integrate motion and tension from the last call to `now` (no motion if time went back)."""
        dt = 0.0 if self._time is None else max(0.0, now - self._time)
        self._time = now
        if self._status is CoilStatus.UNCOILING:
            self._advance_drum(dt)
        elif self._status is CoilStatus.TENSIONING:
            self._advance_tension(dt)

    def _advance_drum(self, dt: float) -> None:
        """Rate follows the commanded rate within the acceleration limit, capped so that at the
        end of the step the drum can still brake to rest at the target: v_end**2 <= 2 a
        (remaining - (v + v_end) dt / 2). Stops there (or at zero commanded rate), brake on."""
        accel = self.config.max_accel_rad_s2
        remaining = self._target_angle - self._angle
        braking_term = max(0.0, 2 * accel * remaining - accel * self._rate * dt)
        stoppable_rate = 0.5 * (-accel * dt + math.sqrt((accel * dt) ** 2 + 4 * braking_term))
        wanted_rate = min(self._commanded_rate, stoppable_rate)
        new_rate = max(0.0, min(max(wanted_rate, self._rate - accel * dt), self._rate + accel * dt))
        travel = 0.5 * (self._rate + new_rate) * dt
        start_extension = self.extension
        if travel >= remaining:
            self._angle = self._target_angle
            self._stop(CoilStatus.EXTENDED if self._target_angle >= self.config.full_extension_angle_rad
                       else CoilStatus.STOPPED)
        else:
            self._angle += travel
            self._rate = new_rate
            if new_rate == 0.0 and self._commanded_rate == 0.0:
                self._stop(CoilStatus.STOPPED)
        jam = self._jam_at_extension
        if jam is not None and start_extension <= jam <= self.extension:
            self._angle = jam * self.config.full_extension_angle_rad
            self._fault = f"drum jammed at extension {jam:.3f} (injected)"
            self._stop(CoilStatus.JAMMED)

    def _stop(self, status: CoilStatus) -> None:
        self._status = status
        self._rate = 0.0
        self._brake = True

    def _advance_tension(self, dt: float) -> None:
        step = self.config.tension_rate_n_s * dt
        error = self._tension_setpoint - self._tension
        if abs(error) <= step:
            self._tension = self._tension_setpoint
            self._status = CoilStatus.TENSIONED
        else:
            self._tension += math.copysign(step, error)
