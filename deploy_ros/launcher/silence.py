"""When the launcher has lost sight of the sequencer, and for how long (pure: its clock passed in).

The sequencer publishes its state at least every 1 / state_rate_hz (0.5 s). Not hearing it for
`after_s` means the link to the flight computer is down, or the sequencer is: the launcher says
so, since the sequence goes on without the ground, and says again how long it was blind when the
sequencer is heard again, so that the operator knows where the recording has a gap.
"""
from __future__ import annotations

SILENT_AFTER_S = 2.0
"""Four periods of the sequencer's state (2 Hz)."""


class SequencerSilence:
    """Silences of the sequencer as the launcher hears it: `silences` (start, end) on the launcher's
    clock, each from the last state before it to the first after it."""

    def __init__(self, after_s: float = SILENT_AFTER_S):
        self.after_s = after_s
        self.silences: list[tuple[float, float]] = []
        self._heard_at: float | None = None
        self._silent = False

    def heard(self, now: float) -> float | None:
        """The sequencer heard at `now`; the length of the silence this ends, else None."""
        ended = now - self._heard_at if self._silent else None
        if self._silent:
            self.silences.append((self._heard_at, now))
        self._heard_at, self._silent = now, False
        return ended

    @property
    def silent(self) -> bool:
        """Whether the sequencer is unheard now (since went_silent said so)."""
        return self._silent

    def went_silent(self, now: float) -> float | None:
        """Once per silence, when it reaches after_s: how long the sequencer has not been heard; else None."""
        if self._heard_at is None or self._silent or now - self._heard_at <= self.after_s:
            return None
        self._silent = True
        return now - self._heard_at
