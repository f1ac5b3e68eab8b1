"""Mock hairpin release actuator: releases only on an authentic ARM followed by a FIRE with the
same arm_token inside the arm window, after a release latency; faults can be injected.

State machine (ActuatorStatus states): SAFE -ARM-> ARMED -FIRE-> FIRING -latency-> RELEASED;
ARMED -DISARM or arm window over-> SAFE; a second ARM re-arms with its own token and window;
an injected FAILED nack -> FAULT, which rejects
everything (a failed mechanism is not cleared by command). Any command to a RELEASED hairpin
is answered ALREADY_RELEASED and does nothing, so a repeated FIRE after a restart is harmless.

With a state file (`store`) the actuator survives its own restart: the last accepted command_id
(so that no command from before the restart can be replayed) and the state are saved before the
acknowledgement goes out, and restored on start. A released hairpin stays RELEASED and a FAULT
stays; an ARM does not survive (SAFE); a FIRE in progress completes (the release, once
triggered, finishes without its controller), unless the hairpin is stuck.

Time (deploy_ros.model.timebase): `now` is a `Now` of the node's two readings, or one float
used as both. A command's stamp and expiry were made on the sequencer's clock, so the gate judges
them against the stamp reading (expired, future); acks and statuses are stamped with it. The ARM
window and the release latency are this actuator's own durations: steady. So after a step of
this actuator's clock every command is refused (expired, or stamped in the future) and its
reports are refused by the sequencer, while an ARM still lapses after arm_window_s and a FIRE
in progress still completes after its latency.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from deploy_ros.model.messages import (
    AckResult, ActuatorAck, ActuatorState, ActuatorStatus, ReleaseAction, ReleaseCommand)
from deploy_ros.model.durable import StateFile
from deploy_ros.model.timebase import Now, readings
from deploy_ros.model.validation import require_finite_fields
from deploy_ros.security.auth import MAX_COMMAND_LIFETIME_S, CommandGate, ForgedCommand

DEFAULT_ACTUATORS = [f"set{s}_arm{a}" for s in (1, 2) for a in range(4)]
"""The actuators of config/sequence_default.yaml: what a hairpin node hosts unless told."""


@dataclass(frozen=True)
class HairpinFaults:
    """Injectable faults, taking effect at the next FIRE: `stuck` accepts FIRE but never
    releases; `late_s` adds release latency; `nack` (FAILED or REJECTED) refuses FIRE with
    `nack_reason`, FAILED also putting the actuator in FAULT."""

    stuck: bool = False
    late_s: float = 0.0
    nack: AckResult | None = None
    nack_reason: str = "injected negative acknowledgement"

    def __post_init__(self):
        require_finite_fields(self, ("late_s",), allow_zero=True)
        if self.nack not in (None, AckResult.FAILED, AckResult.REJECTED):
            raise ValueError(f"nack = {self.nack!r} must be None, FAILED or REJECTED")


@dataclass(frozen=True)
class HairpinConfig:
    """One actuator: its id and hairpin set, how long an ARM stays valid, how long a release
    takes, how far ahead of the actuator's clock a command stamp may be, and the longest
    validity a command may claim."""

    actuator_id: str
    set_id: str
    arm_window_s: float = 2.0
    release_latency_s: float = 0.1
    future_tolerance_s: float = 0.5
    max_command_lifetime_s: float = MAX_COMMAND_LIFETIME_S

    def __post_init__(self):
        if not self.actuator_id or not self.set_id:
            raise ValueError("actuator_id and set_id must not be empty")
        require_finite_fields(self, ("arm_window_s", "release_latency_s", "future_tolerance_s",
                                     "max_command_lifetime_s"), allow_zero=True)


class HairpinActuatorCore:
    """One mock hairpin actuator. `handle` a command and `tick` regularly; both return the
    acknowledgements to publish. Commands naming another actuator are ignored."""

    def __init__(self, config: HairpinConfig, key: bytes | None = None,
                 faults: HairpinFaults = HairpinFaults(), store: StateFile | None = None):
        """`store`: where the state survives a restart (restored here; ValueError if unusable)."""
        self.config = config
        self.faults = faults
        self._gate = CommandGate(key, config.future_tolerance_s, config.max_command_lifetime_s)
        self._state = ActuatorState.SAFE
        self._why_safe = "never armed"
        self._arm_token = 0
        self._armed_at = 0.0
        self._fire_command_id = 0
        self._last_result: tuple[AckResult | None, str] = (None, "")
        self._release_due: float | None = None
        self._fault = ""
        self._store = store
        self.restored = self._restore() if store is not None else ""
        """What was restored from the state file, for the log ("" = nothing)."""

    @property
    def state(self) -> ActuatorState:
        return self._state

    def _restore(self) -> str:
        saved = self._store.load()
        if saved is None:
            return ""
        where = f"state file {self._store.path}"
        if (saved.get("actuator_id"), saved.get("set_id")) != (self.config.actuator_id, self.config.set_id):
            raise ValueError(f"{where} is of actuator {saved.get('actuator_id')!r} in {saved.get('set_id')!r}, "
                             f"not {self.config.actuator_id!r} in {self.config.set_id!r}")
        try:
            state = ActuatorState[saved["state"]]
            last_id, fire_id, fault = int(saved["last_command_id"]), int(saved["fire_command_id"]), str(saved["fault"])
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{where} is malformed: {error!r}") from None
        self._gate.last_command_id, self._fire_command_id, self._fault = last_id, fire_id, fault
        if state is ActuatorState.ARMED:
            state, self._why_safe = ActuatorState.SAFE, "an ARM does not survive a restart"
        elif state is ActuatorState.FIRING:
            self._release_due = None if self.faults.stuck else -math.inf
        self._state = state
        return f"restored {saved['state']} -> {state.name}, last command id {last_id}"

    def _save(self) -> None:
        """Write the state durably (before any acknowledgement of it goes out)."""
        if self._store is not None:
            self._store.save({"actuator_id": self.config.actuator_id, "set_id": self.config.set_id,
                              "state": self._state.name, "last_command_id": self._gate.last_command_id,
                              "fire_command_id": self._fire_command_id, "fault": self._fault})

    def handle(self, command: ReleaseCommand, now: Now | float, auth_tag: bytes = b"") -> list[ActuatorAck]:
        """Acknowledgements due at `now`: releases that matured, then this command's own ack
        (none for an accepted FIRE, which is acknowledged RELEASED when the hairpin is out).
        ForgedCommand, and nothing changed, for a command the sequencer did not sign."""
        if command.actuator_id != self.config.actuator_id:
            return []
        forged = self._gate.authentication_problem(command, auth_tag)
        if forged is not None:
            raise ForgedCommand(forged)
        acks = self.tick(now)
        steady, stamp = readings(now)
        reason = self._gate.check(command, auth_tag, stamp)
        if reason is not None and self._gate.is_repeat(command, auth_tag):
            return acks + self._answer_again(command, stamp)
        if reason is None and command.set_id != self.config.set_id:
            reason = f"set_id {command.set_id!r} is not this actuator's set {self.config.set_id!r}"
        if reason is not None:
            return acks + [self._ack(command, stamp, AckResult.REJECTED, reason)]
        result, reason = self._apply(command, steady)
        if result is not AckResult.REJECTED:
            self._gate.admit(command, auth_tag)
            self._last_result = (result, reason)
            self._save()
        if result is not None:
            acks.append(self._ack(command, stamp, result, reason))
        return acks

    def _answer_again(self, command: ReleaseCommand, stamp: float) -> list[ActuatorAck]:
        """The first answer to a command received again, changing nothing: its own result, or for
        an accepted FIRE the RELEASED once the hairpin is out (none while it is coming out)."""
        result, reason = self._last_result
        if result is None:
            if self._state is not ActuatorState.RELEASED:
                return []
            result, reason = AckResult.RELEASED, ""
        return [self._ack(command, stamp, result, reason)]

    def tick(self, now: Now | float) -> list[ActuatorAck]:
        """Advance to `now`: an ARM past its window falls back to SAFE; a release whose latency
        is over completes with a RELEASED ack (both on the steady reading)."""
        steady, stamp = readings(now)
        if self._state is ActuatorState.ARMED and not 0 <= steady - self._armed_at <= self.config.arm_window_s:
            self._state = ActuatorState.SAFE
            self._why_safe = f"the ARM expired after {self.config.arm_window_s} s"
        if self._state is ActuatorState.FIRING and self._release_due is not None and steady >= self._release_due:
            self._state = ActuatorState.RELEASED
            self._save()
            return [ActuatorAck(stamp_s=stamp, actuator_id=self.config.actuator_id,
                                command_id=self._fire_command_id, action=ReleaseAction.FIRE,
                                result=AckResult.RELEASED)]
        return []

    def status(self, now: Now | float) -> ActuatorStatus:
        """Snapshot for ActuatorStatus (stamped with the stamp reading)."""
        _, stamp = readings(now)
        return ActuatorStatus(stamp_s=stamp, actuator_id=self.config.actuator_id, set_id=self.config.set_id,
                              state=self._state, last_command_id=self._gate.last_command_id,
                              fault=self._fault)

    def _apply(self, command: ReleaseCommand, now: float) -> tuple[AckResult | None, str]:
        """The result of an admitted command and why; changes state only when it is not REJECTED.
        `now`: the steady reading (ARM window, release latency)."""
        if command.action not in tuple(ReleaseAction):
            return AckResult.REJECTED, f"unknown action {command.action}"
        if self._state is ActuatorState.RELEASED:
            return AckResult.ALREADY_RELEASED, "hairpin already released: nothing done"
        if self._state is ActuatorState.FAULT:
            return AckResult.REJECTED, f"actuator in FAULT: {self._fault}"
        if self._state is ActuatorState.FIRING:
            return AckResult.REJECTED, "release in progress: it cannot be re-armed, fired again or undone"
        if command.action == ReleaseAction.ARM:
            return self._arm(command, now)
        if command.action == ReleaseAction.FIRE:
            return self._fire(command, now)
        self._state = ActuatorState.SAFE
        self._why_safe = f"disarmed by command {command.command_id}"
        return AckResult.ACCEPTED, ""

    def _arm(self, command: ReleaseCommand, now: float) -> tuple[AckResult, str]:
        if command.arm_token == 0:
            return AckResult.REJECTED, "ARM needs a nonzero arm_token"
        self._state = ActuatorState.ARMED
        self._arm_token = command.arm_token
        self._armed_at = now
        return AckResult.ACCEPTED, ""

    def _fire(self, command: ReleaseCommand, now: float) -> tuple[AckResult | None, str]:
        if self._state is not ActuatorState.ARMED:
            return AckResult.REJECTED, f"not armed ({self._why_safe})"
        if command.arm_token != self._arm_token:
            return AckResult.REJECTED, "arm_token does not match the ARM's"
        if self.faults.nack is AckResult.FAILED:
            self._state = ActuatorState.FAULT
            self._fault = self.faults.nack_reason
        if self.faults.nack is not None:
            return self.faults.nack, self.faults.nack_reason
        self._state = ActuatorState.FIRING
        self._fire_command_id = command.command_id
        self._release_due = (None if self.faults.stuck
                             else now + self.config.release_latency_s + self.faults.late_s)
        return None, ""

    def _ack(self, command: ReleaseCommand, now: float, result: AckResult, reason: str) -> ActuatorAck:
        return ActuatorAck(stamp_s=now, actuator_id=self.config.actuator_id, command_id=command.command_id,
                           action=command.action, result=result, reason=reason)
