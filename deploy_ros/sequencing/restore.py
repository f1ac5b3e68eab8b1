"""Where a new SequencerCore takes over from its journal: the step to go on at, the state to
open in, and what to tell of it."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from deploy_ros.model.messages import EventCode, SequencerState, Severity
from deploy_ros.sequencing.journal import JournalError, JournalState
from deploy_ros.sequencing.sequence import Sequence


@dataclass(frozen=True)
class Restored:
    """What the journal gives a new core: the first step not done, the state it opens in (READY,
    SAFE_HOLD or COMPLETE) and why, the torn tail cut off (""), and its startup notes
    (severity, code, detail) at that step."""

    cursor: int
    state: SequencerState
    reason: str
    torn_tail: str
    notes: tuple[tuple[Severity, EventCode, str], ...]


def restore(sequence: Sequence, history: JournalState, journal_path: Path) -> Restored:
    """Take over the progress of `history`; JournalError for a journal that does not fit the sequence."""
    sets = sequence.actuator_sets
    known = {a for members in sets.values() for a in members}
    misfits = ([f"released set {s!r}" for s in history.released_sets if s not in sets]
               + [f"actuator {a!r}" for a in sorted(history.fired_actuators | history.released_actuators)
                  if a not in known])
    if len(history.completed_steps) > len(sequence.steps) or misfits:
        raise JournalError(f"journal {journal_path} does not fit sequence {sequence.id!r}: "
                           f"{', '.join(misfits) or 'more steps done than the sequence has'}")
    cursor, notes = len(history.completed_steps), []
    if history.record_count:
        aborted = f"; the previous run aborted: {history.last_run_abort_reason}" \
            if history.last_run_abort_reason else ""
        notes.append((Severity.INFO, EventCode.JOURNAL_RESTORED,
                      f"{cursor} of {len(sequence.steps)} steps done, released sets: "
                      f"{', '.join(history.released_sets) or 'none'}, next command id "
                      f"{history.last_command_id + 1}{aborted}"))
    state, reason = SequencerState.READY, ""
    if history.complete:
        state = SequencerState.COMPLETE
    elif history.unconfirmed_fires:
        fires = ", ".join(f"{f.actuator_id} (command {f.command_id}, step {f.step_index})"
                          for f in {f.actuator_id: f for f in history.unconfirmed_fires}.values())
        state = SequencerState.SAFE_HOLD
        reason = (f"the journal shows FIRE with no acknowledgement of release: {fires}; check those "
                  f"actuators' status, then resume (to ARM and FIRE them again; a released hairpin "
                  f"answers ALREADY_RELEASED) or abort")
        notes.append((Severity.ERROR, EventCode.SAFE_HOLD, reason))
    return Restored(cursor, state, reason, history.torn_tail, tuple(notes))
