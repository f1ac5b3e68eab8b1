"""What the sequencer does about a monitor verdict, a settle timeout or a silent actuator (its
configured reactions), and about losing sight of what it must hear (its liveness policy)."""
from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from deploy_ros.model.messages import DivergenceLevel
from deploy_ros.model.validation import is_finite_number


class Reaction(StrEnum):
    """What the sequencer does about a monitor verdict, a settle timeout or a silent actuator."""

    CONTINUE = "continue"  # report it with an event and carry on (firing still needs a live monitor)
    HOLD = "hold"
    ABORT = "abort"


@dataclass(frozen=True)
class ReactionPolicy:
    """The sequencer's reaction to each monitor severity, to a settle timeout and to an actuator of a
    set not yet released, or the coil mechanism in a coil step, going silent (configuration)."""

    warn: Reaction = Reaction.HOLD
    fatal: Reaction = Reaction.ABORT
    stale: Reaction = Reaction.HOLD  # also a silent monitor
    settle_timeout: Reaction = Reaction.ABORT
    actuator_lost: Reaction = Reaction.HOLD

    def __post_init__(self):
        for name in ("warn", "fatal", "stale", "settle_timeout", "actuator_lost"):
            object.__setattr__(self, name, Reaction(getattr(self, name)))
        for name in ("fatal", "settle_timeout", "actuator_lost"):
            if getattr(self, name) is Reaction.CONTINUE:
                raise ValueError(f"ReactionPolicy.{name} must be hold or abort, not continue")

    def to_verdict(self, condition: DivergenceLevel) -> Reaction:
        """The reaction to the monitor's verdict as the sequencer sees it (OK: continue)."""
        return {DivergenceLevel.WARN: self.warn, DivergenceLevel.FATAL: self.fatal,
                DivergenceLevel.STALE: self.stale}.get(condition, Reaction.CONTINUE)


@dataclass(frozen=True)
class LivenessPolicy:
    """What ends a hold for lost liveness (docs/sequencer.md, "Liveness"): once everything the
    sequencer must hear has been heard again, without a break, for `resume_after_s`, it resumes
    by itself (0: only an operator resumes); a step held for lost liveness longer than
    `hold_timeout_s` in all is aborted, with the reason (0: it waits)."""

    resume_after_s: float = 1.0
    hold_timeout_s: float = 15.0

    def __post_init__(self):
        for name in ("resume_after_s", "hold_timeout_s"):
            setting = getattr(self, name)
            if not is_finite_number(setting) \
                    or setting < 0:
                raise ValueError(f"LivenessPolicy.{name} = {setting!r} must be a finite number >= 0")
