"""How the sequencer's parts refuse an input: the checks they share, and the exception that
carries the reason to SequencerCore (which turns it into an INPUT_REJECTED event)."""
from __future__ import annotations


class Rejected(Exception):
    """An input refused before it changed anything; the message is the reason."""


def is_integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def require(condition: bool, reason: str) -> None:
    """Refuse the input being checked unless `condition` holds."""
    if not condition:
        raise Rejected(reason)


def check_stamp(what: str, stamp_s: float, now_stamp: float, future_tolerance_s: float, oldest: float,
                previous: float | None = None) -> None:
    """Refuse an input stamped in the future (beyond the tolerance), before `oldest`, or not after
    `previous`: against `now_stamp`, the stamp reading (the clock the sender stamped on)."""
    require(stamp_s <= now_stamp + future_tolerance_s,
            f"{what} stamped {stamp_s - now_stamp:.3f} s in the future (tolerance {future_tolerance_s:g} s)")
    require(stamp_s >= oldest, f"{what} stamp {stamp_s:.3f} is stale (older than {oldest:.3f})")
    require(previous is None or stamp_s > previous,
            f"{what} stamp {stamp_s:.6f} is not after the last accepted {previous!r:.20} "
            f"(repeated or out of order)")
