"""What `deploy-ros launch` shows: the live status line, event lines and the final summary.

Pure formatting of plain values (the session copies them out of the ROS messages), so it is
tested without ROS. On a TTY the status line is redrawn in place; otherwise a line is printed
whenever the step, stage, state or divergence level changes, and every `period_s`.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from enum import IntEnum

from deploy_ros.model.messages import (
    ActuatorState, DivergenceLevel, EventCode, SequencerState, Severity, Stage)
from deploy_ros.model.validation import is_finite_number

SHOWN_EVENTS = frozenset(EventCode[name] for name in (
    "STEP_STARTED", "SET_RELEASED", "SETTLED", "HOLD", "RESUMED", "ABORTED", "COMPLETE", "NACK", "ACK_TIMEOUT",
    "SETTLE_TIMEOUT", "DIVERGENCE", "MONITOR_STALE", "COIL_JAMMED", "SAFE_HOLD", "UNEXPECTED_RELEASE",
    "AWAITING_CONFIRM", "JOURNAL_FAILED", "JOURNAL_RESTORED", "INPUT_REJECTED"))
"""Event codes printed as lines (the per-actuator ARM_SENT/FIRE_SENT/ACK are summarised instead)."""


LEVEL_RANK = {DivergenceLevel.OK: 0, DivergenceLevel.WARN: 1, DivergenceLevel.STALE: 2, DivergenceLevel.FATAL: 3}
"""Divergence levels from least to most severe: OK, WARN, STALE (no verdict), FATAL."""


def worse_level(a: int, b: int) -> int:
    """The more severe of two divergence levels."""
    return a if LEVEL_RANK.get(a, 4) >= LEVEL_RANK.get(b, 4) else b


def name_of(enum: type[IntEnum], value: int) -> str:
    """The name of `value` in `enum` (a state, level... of deploy_ros.model.messages), else the number."""
    try:
        return enum(value).name
    except ValueError:
        return str(value)


@dataclass
class Progress:
    """The latest of everything the launcher follows."""

    state: int | None = None
    stage: int = 0
    step_index: int = 0
    step_count: int = 0
    step_id: str = ""
    step_kind: str = ""
    released_sets: tuple = ()
    reason: str = ""
    folds: tuple = ()  # (square, mean inner fold deg, mean outer fold deg) of the expected configuration
    divergence_level: int | None = None
    divergence_summary: str = ""
    extension: float | None = None
    cord_tension_n: float | None = None
    coil_state: int | None = None
    fires_sent: int = 0
    worst_level: int = 0
    step_progress: float = math.nan  # 0..1 along the current step's nominal path (expected configuration)
    actuators: dict = field(default_factory=dict)  # actuator id -> (set id, ActuatorStatus state)
    step_started: dict = field(default_factory=dict)  # step index -> elapsed s when first seen
    step_ended: dict = field(default_factory=dict)

    def key(self) -> tuple:
        """What changes make a new line when not on a TTY (nothing else while the sequencer is
        unheard: the line only says so)."""
        if self.state is None:
            return (None,)
        return (self.state, self.stage, self.step_index, self.divergence_level, self.released_sets,
                tuple(sorted(self.actuators.items())))

    def note_step(self, elapsed: float) -> None:
        """Record step timing: the current step started now if first seen, the previous ended."""
        if self.state is None or self.state < SequencerState.RUNNING:
            return
        if self.step_index not in self.step_started:
            self.step_started[self.step_index] = elapsed
            for index in self.step_started:
                if index < self.step_index and index not in self.step_ended:
                    self.step_ended[index] = elapsed
        if self.state in (SequencerState.COMPLETE, SequencerState.ABORTED) and self.step_index not in self.step_ended:
            self.step_ended[self.step_index] = elapsed


def step_label(step_index: int, step_count: int, step_id: str) -> str:
    """'2/4 release_set1': the 1-based position of the step (step_index + 1), and its id."""
    position = f"{step_index + 1}/{step_count}" if step_count else f"{step_index + 1}"
    return f"{position} {step_id}" if step_id else position


def fold_text(folds) -> str:
    if not folds:
        return "folds -"
    return "folds " + " ".join(f"sq{square} {inner:.0f}/{outer:.0f}" for square, inner, outer in folds) + " deg"


def actuator_text(actuators: dict) -> str:
    """'set1 4 RELEASED; set2 3 SAFE, 1 FAULT (set2_arm1)': per set, how many actuators are in
    each state, naming those in FAULT."""
    by_set: dict[str, list] = {}
    for actuator, (set_id, state) in sorted(actuators.items()):
        by_set.setdefault(set_id, []).append((actuator, name_of(ActuatorState, state)))
    parts = []
    for set_id, members in sorted(by_set.items()):
        counts = Counter(state for _, state in members)
        faulted = [actuator for actuator, state in members if state == "FAULT"]
        parts.append(f"{set_id} " + ", ".join(f"{count} {state}" for state, count in counts.items())
                     + (f" ({', '.join(faulted)})" if faulted else ""))
    return "actuators " + "; ".join(parts) if parts else "actuators -"


def status_line(progress: Progress, elapsed: float) -> str:
    """One line: time, step (of all), state, stage, progress along a release step, coil, fold
    angles (inner/outer, mean over arms), divergence, actuators per set."""
    p = progress
    if p.state is None:
        return f"[{elapsed:6.1f} s] waiting for the sequencer"
    parts = [f"[{elapsed:6.1f} s]", f"step {step_label(p.step_index, p.step_count, p.step_id)}",
             name_of(SequencerState, p.state)]
    if p.stage:
        parts.append(name_of(Stage, p.stage))
    if p.step_kind == "release" and is_finite_number(p.step_progress):
        parts.append(f"release {p.step_progress:.0%}")
    if p.coil_state is not None and p.step_kind in ("uncoil", "tension"):
        if p.step_kind == "uncoil":
            parts.append(f"extension {p.extension:.2f}")
        else:
            parts.append(f"cords {p.cord_tension_n:.1f} N")
    parts.append(fold_text(p.folds))
    level = "-" if p.divergence_level is None else name_of(DivergenceLevel, p.divergence_level)
    parts.append(f"divergence {level}")
    parts.append(actuator_text(p.actuators))
    if p.released_sets:
        parts.append("released " + ",".join(p.released_sets))
    if p.reason and name_of(SequencerState, p.state) in ("HOLD", "ABORTED", "SAFE_HOLD", "IDLE"):
        parts.append(f"({p.reason})")
    return "  ".join(parts)


def event_line(elapsed: float, severity: int, code: str, step_index: int, step_count: int, step_id: str,
               actuator_id: str, detail: str) -> str:
    who = f" {actuator_id}:" if actuator_id else ""
    return (f"[{elapsed:6.1f} s] {name_of(Severity, severity):5s} {code} "
            f"(step {step_label(step_index, step_count, step_id)}){who} {detail}")


@dataclass(frozen=True)
class Outcome:
    """How the run ended."""

    deployed: bool
    reason: str
    elapsed_s: float
    sequence_id: str = ""
    final_state: str = ""
    released_sets: tuple = ()
    steps_completed: int = 0
    step_count: int = 0
    run_dir: str = ""
    unheard: tuple = ()  # (start, end) elapsed s: the sequencer not heard (SequencerSilence)


def summary(outcome: Outcome, progress: Progress, step_names: dict | None = None) -> str:
    """The final summary, several lines."""
    head = "DEPLOYED" if outcome.deployed else "NOT DEPLOYED"
    lines = [f"deploy-ros launch: {head} in {outcome.elapsed_s:.1f} s"
             + (f" (sequence {outcome.sequence_id})" if outcome.sequence_id else "")]
    if not outcome.deployed:
        lines.append(f"  reason: {outcome.reason}")
    lines.append(f"  final state: {outcome.final_state or '-'}; steps completed {outcome.steps_completed}"
                 f"/{outcome.step_count}")
    for index in sorted(progress.step_started):
        start = progress.step_started[index]
        end = progress.step_ended.get(index)
        duration = "running" if end is None else f"{end - start:5.1f} s"
        name = step_label(index, outcome.step_count, (step_names or {}).get(index, ""))
        lines.append(f"  step {name:18s} {duration}")
    lines.append(f"  released sets, in order: {', '.join(outcome.released_sets) or 'none'}"
                 f"; FIRE commands seen: {progress.fires_sent}")
    for start, end in outcome.unheard:
        lines.append(f"  sequencer not heard {start:.1f}-{end:.1f} s ({end - start:.1f} s): what it published then "
                     f"was shown as it arrived after; the recording's gaps there: deploy-ros report")
    level = name_of(DivergenceLevel, progress.worst_level)
    lines.append(f"  divergence: worst level {level}; last: {progress.divergence_summary or '-'}")
    lines.append(f"  {fold_text(progress.folds)} (expected, mean over arms)")
    if outcome.run_dir:
        lines.append(f"  logs and journal: {outcome.run_dir}")
    return "\n".join(lines)


def mean_folds(squares) -> tuple:
    """(square, mean inner fold, mean outer fold) per square from (square, inner, outer) rows."""
    sums: dict[int, list] = {}
    for square, inner, outer in squares:
        if is_finite_number(inner) and is_finite_number(outer):
            acc = sums.setdefault(square, [0.0, 0.0, 0])
            acc[0] += inner
            acc[1] += outer
            acc[2] += 1
    return tuple((square, acc[0] / acc[2], acc[1] / acc[2]) for square, acc in sorted(sums.items()))


class Display:
    """Writes progress to a text stream: on a TTY one status line redrawn in place (event lines
    scroll above it); otherwise a status line on every change of Progress.key() and every
    `period_s`, and event lines as they come."""

    def __init__(self, stream, is_tty: bool, period_s: float = 2.0, redraw_s: float = 0.2):
        self.stream = stream
        self.is_tty = is_tty
        self.period_s = period_s
        self.redraw_s = redraw_s
        self._last_key = None
        self._last_time = -math.inf
        self._drawn = False

    def _clear(self) -> None:
        if self.is_tty and self._drawn:
            self.stream.write("\r\x1b[K")
            self._drawn = False

    def line(self, text: str) -> None:
        """A line that stays (event, message)."""
        self._clear()
        self.stream.write(text + "\n")
        self.stream.flush()
        self._last_time = -math.inf if self.is_tty else self._last_time

    def update(self, progress: Progress, elapsed: float, force: bool = False) -> None:
        key = progress.key()
        if self.is_tty:
            if force or key != self._last_key or elapsed - self._last_time >= self.redraw_s:
                self._clear()
                self.stream.write(status_line(progress, elapsed)[:max(20, self._columns() - 1)])
                self.stream.flush()
                self._drawn = True
                self._last_key, self._last_time = key, elapsed
            return
        if force or key != self._last_key or elapsed - self._last_time >= self.period_s:
            self.stream.write(status_line(progress, elapsed) + "\n")
            self.stream.flush()
            self._last_key, self._last_time = key, elapsed

    def finish(self) -> None:
        if self.is_tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False

    @staticmethod
    def _columns() -> int:
        import shutil
        return shutil.get_terminal_size((120, 24)).columns
