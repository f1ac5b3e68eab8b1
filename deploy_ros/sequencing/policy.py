"""What the sequencer does about a monitor verdict or a settle timeout: its configured reactions."""
from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from deploy_ros.model.messages import DivergenceLevel


class Reaction(StrEnum):
    """What the sequencer does about a monitor verdict or a settle timeout."""

    CONTINUE = "continue"  # report it with an event and carry on (firing still needs a live monitor)
    HOLD = "hold"
    ABORT = "abort"


@dataclass(frozen=True)
class ReactionPolicy:
    """The sequencer's reaction to each monitor severity and to a settle timeout (configuration)."""

    warn: Reaction = Reaction.HOLD
    fatal: Reaction = Reaction.ABORT
    stale: Reaction = Reaction.HOLD  # also a silent monitor
    settle_timeout: Reaction = Reaction.ABORT

    def __post_init__(self):
        for name in ("warn", "fatal", "stale", "settle_timeout"):
            object.__setattr__(self, name, Reaction(getattr(self, name)))
        for name in ("fatal", "settle_timeout"):
            if getattr(self, name) is Reaction.CONTINUE:
                raise ValueError(f"ReactionPolicy.{name} must be hold or abort, not continue")

    def to_verdict(self, condition: DivergenceLevel) -> Reaction:
        """The reaction to the monitor's verdict as the sequencer sees it (OK: continue)."""
        return {DivergenceLevel.WARN: self.warn, DivergenceLevel.FATAL: self.fatal,
                DivergenceLevel.STALE: self.stale}.get(condition, Reaction.CONTINUE)
