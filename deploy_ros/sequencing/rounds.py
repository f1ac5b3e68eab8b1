"""The release rounds of the sequencer: which hairpin actuators were sent what, which answered,
which are armed, fired and released, and the rule that no actuator is FIREd twice.

A release step ARMs every actuator of its set still to release (one round, each with a new
random token), then FIREs those that answered ACCEPTED (a second round). What the journal shows
of earlier lives (fired, released, a FIRE never acknowledged) counts as this core's own.
"""
from __future__ import annotations

import secrets

from deploy_ros.model.messages import AckResult, ActuatorAck, ReleaseAction, ReleaseCommand
from deploy_ros.model.validation import is_finite_number
from deploy_ros.sequencing.checks import check_stamp, is_integer, require
from deploy_ros.sequencing.journal import JournalState
from deploy_ros.sequencing.sequence import Step

VALID_RESULTS = {
    ReleaseAction.ARM: (AckResult.ACCEPTED, AckResult.ALREADY_RELEASED, AckResult.REJECTED, AckResult.FAILED),
    ReleaseAction.FIRE: (AckResult.RELEASED, AckResult.ALREADY_RELEASED, AckResult.REJECTED, AckResult.FAILED),
    ReleaseAction.DISARM: (AckResult.ACCEPTED, AckResult.ALREADY_RELEASED, AckResult.REJECTED, AckResult.FAILED),
}
"""Which results can answer which release action (any command to a hairpin already out may say so)."""


def _result_name(result) -> str:
    return AckResult(result).name if result in tuple(AckResult) else f"result {result!r}"


def _new_arm_token() -> int:
    """A random, non-zero 64-bit ARM token."""
    return secrets.randbelow(2**64 - 1) + 1


class ReleaseRounds:
    """Every release command sent and answered, and the round of the current step: who must still answer."""

    def __init__(self, history: JournalState):
        self.released: set[str] = set(history.released_actuators)
        self.unconfirmed = {fire.actuator_id: fire for fire in history.unconfirmed_fires}
        self._fired_before = history.fired_actuators
        self._fired: set[str] = set()  # by this core
        self._sent: dict[int, ReleaseCommand] = {}
        self._acked: set[int] = set()
        self._round: dict[str, int] = {}  # actuator -> command id it must answer
        self._tokens: dict[str, int] = {}
        self._arm_sent: list[str] = []  # of this step, not since made safe
        self._armed: set[str] = set()

    # ------------------------------------------------------------ who

    def fired(self, actuator: str) -> bool:
        """Whether this sequence ever FIREd the actuator (this core or an earlier life) or counts it released."""
        return actuator in self._fired or actuator in self._fired_before or actuator in self.released

    def arm_targets(self, members) -> list[str]:
        """The actuators of a set still to release: none this core fired, none known released."""
        return [a for a in members if a not in self.released and a not in self._fired]

    def fire_targets(self, members) -> list[str]:
        """The actuators of a set that answered their ARM with ACCEPTED and are not reported out."""
        return [a for a in members if a in self._armed and a not in self.released]

    def all_released(self, members) -> bool:
        return all(a in self.released for a in members)

    def unfired_armed(self) -> list[str]:
        """Actuators sent an ARM this step and no FIRE, not known released: what a DISARM makes safe."""
        return [a for a in self._arm_sent if a not in self._fired and a not in self.released]

    @property
    def waiting(self) -> list[str]:
        """The actuators the current round still waits for."""
        return sorted(self._round)

    @property
    def round_done(self) -> bool:
        return not self._round

    # ------------------------------------------------------------ rounds

    def begin_arming(self, targets) -> None:
        """A new ARM round: fresh tokens, nothing answered yet."""
        self._tokens = {actuator: _new_arm_token() for actuator in targets}
        self._round, self._arm_sent, self._armed = {}, [], set()

    def begin_firing(self) -> None:
        self._round = {}

    def drop_round(self) -> None:
        """Wait for no answer any more (hold or abort): the ARMs of the round no longer count."""
        self._round, self._armed = {}, set()

    def forget_disarmed(self) -> None:
        """The unfired ARMs were answered with DISARMs: only the fired stay of the step's ARMs."""
        self._arm_sent = [a for a in self._arm_sent if a in self._fired]

    def end_step(self) -> None:
        self._round, self._tokens, self._arm_sent, self._armed = {}, {}, [], set()

    # ------------------------------------------------------------ commands

    def command(self, step: Step, actuator: str, action: ReleaseAction, command_id: int,
                stamp: float) -> ReleaseCommand:
        """The release command to send (not yet sent: see `sent`); never a second FIRE (RuntimeError)."""
        if action is ReleaseAction.FIRE and (actuator in self._fired or actuator in self.released
                                             or actuator in self.unconfirmed):
            raise RuntimeError(f"sequencer bug: refusing a second FIRE to {actuator}")
        return ReleaseCommand(
            stamp_s=stamp, expires_s=stamp + step.ack_timeout_s, actuator_id=actuator, set_id=step.set_id,
            step_index=step.index, action=action, command_id=command_id,
            arm_token=self._tokens.get(actuator, 0) if action is not ReleaseAction.DISARM else 0)

    def sent(self, command: ReleaseCommand) -> None:
        """A command journaled and handed out: an ARM or FIRE joins the round."""
        self._sent[command.command_id] = command
        if command.action is ReleaseAction.DISARM:
            return
        self._round[command.actuator_id] = command.command_id
        if command.action is ReleaseAction.ARM:
            self._arm_sent.append(command.actuator_id)
        else:
            self._fired.add(command.actuator_id)

    # ------------------------------------------------------------ answers

    def check_ack(self, ack: ActuatorAck, now_stamp: float, future_tolerance_s: float) -> None:
        """Refuse (Rejected) an ack that is malformed, of no command sent, from another actuator,
        of another action, no answer to it, or a duplicate."""
        require(isinstance(ack, ActuatorAck), f"not an ActuatorAck: {ack!r}")
        require(is_finite_number(ack.stamp_s), f"ack stamp {ack.stamp_s!r} is not finite")
        for name in ("command_id", "action", "result"):
            require(is_integer(getattr(ack, name)), f"ack {name} {getattr(ack, name)!r} is not an integer")
        command = self._sent.get(ack.command_id)
        require(command is not None, f"ack of unknown command id {ack.command_id} from {ack.actuator_id!r}"
                                     + (f" ({_result_name(ack.result)}: {ack.reason})" if ack.reason else ""))
        check_stamp("ack", ack.stamp_s, now_stamp, future_tolerance_s, oldest=command.stamp_s - future_tolerance_s)
        require(ack.actuator_id == command.actuator_id,
                f"ack of command {ack.command_id} from {ack.actuator_id!r}, but it went to {command.actuator_id}")
        require(ack.action == command.action,
                f"ack of command {ack.command_id} says action {ack.action!r}, but it was {command.action.name}")
        require(ack.result in VALID_RESULTS[command.action],
                f"ack result {ack.result!r} is not an answer to {command.action.name}")
        require(ack.command_id not in self._acked, f"duplicate ack of command {ack.command_id}")
        require(isinstance(ack.reason, str), f"ack reason {ack.reason!r} is not a string")

    def acknowledged(self, ack: ActuatorAck) -> ReleaseCommand:
        """Take a checked ack; the command it answers."""
        self._acked.add(ack.command_id)
        return self._sent[ack.command_id]

    def unexpected_release(self, actuator: str) -> bool:
        """Whether ALREADY_RELEASED from `actuator` is news: no life of this sequence fired it."""
        return actuator not in self._fired_before and actuator not in self._fired

    def in_round(self, actuator: str, command_id: int) -> bool:
        """Whether the round waits for this answer."""
        return self._round.get(actuator) == command_id

    def answered(self, actuator: str, armed: bool) -> None:
        """The round's answer from `actuator` came, not a failure; `armed`: it answered ACCEPTED."""
        del self._round[actuator]
        if armed:
            self._armed.add(actuator)
