"""PNG charts of a recorded run (deploy-ros report): chronology, measured vs expected per strip,
3-D structure at every step end, and two runs compared. Figures are drawn without pyplot."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from deploy_ros.model import topics
from deploy_ros.model.messages import (
    AckResult, CoilAction, DivergenceLevel, ReleaseAction, SequencerState, Severity)
from deploy_ros.model.structure import ARMS, CHANNELS
from deploy_ros.monitoring.channels import STRIP_CHANNELS
from deploy_ros.plotting.paper_figures import SQUARE_COLORS
from deploy_ros.plotting.structure3d import draw_structure
from deploy_ros.recording.analysis import Period, StepSpan
from deploy_ros.recording.run_record import ConfigurationSeries, RunRecord

DPI = 110
CHANNEL_LABELS = {"inner_fold_deg": ("inner fold B'E'", "interior angle [deg]"),
                  "outer_fold_deg": ("outer fold BE", "interior angle [deg]"),
                  "strip_rotation_deg": ("strip rotation φ", "angle [deg]"),
                  "deployed_size": ("deployed size", "d/d_f [-]")}
LEVEL_COLORS = {DivergenceLevel.OK: "#9ad29a", DivergenceLevel.WARN: "#f2c12e",
                DivergenceLevel.FATAL: "#d9412b", DivergenceLevel.STALE: "#9a9a9a"}
STATE_COLORS = {SequencerState.IDLE: "#dddddd", SequencerState.READY: "#b8cce4", SequencerState.RUNNING: "#6aaed6",
                SequencerState.AWAITING_CONFIRM: "#9e9ac8", SequencerState.HOLD: "#fd8d3c",
                SequencerState.COMPLETE: "#41ab5d", SequencerState.ABORTED: "#d9412b",
                SequencerState.SAFE_HOLD: "#a50f15"}
SEVERITY_COLORS = {Severity.INFO: "#3182bd", Severity.WARN: "#f2a900", Severity.ERROR: "#d9412b"}
ACK_COLORS = {AckResult.ACCEPTED: "#74c476", AckResult.RELEASED: "#238b45", AckResult.ALREADY_RELEASED: "#969696",
              AckResult.REJECTED: "#d9412b", AckResult.FAILED: "#a50f15"}
RELEASE_MARKERS = {ReleaseAction.ARM: "^", ReleaseAction.FIRE: "*", ReleaseAction.DISARM: "x"}
COIL_MARKERS = {CoilAction.UNCOIL: ">", CoilAction.STOP: "s", CoilAction.TENSION_CORDS: "D",
                CoilAction.RELEASE_BRAKE: "o"}
HOLD_COLOR = "#fd8d3c"
CHRONOLOGY_LANES = ("steps", "sequencer state", "coil commands", "release commands", "acknowledgements",
                  "sequencer events", "monitor verdict")


def _time_label(record: RunRecord) -> str:
    return f"time since {record.origin_label} [s]"


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def _segments(items, value_of):
    """[(start, end, value)] of consecutive items with the same value; the last lasts to its own time."""
    segments = []
    for (t, msg), following in zip(items, list(items[1:]) + [None]):
        value = value_of(msg)
        end = following.t if following is not None else t
        if segments and segments[-1][2] == value:
            segments[-1][1] = end
        else:
            segments.append([t, end, value])
    return segments


def fold_window_start(spans: list[StepSpan]) -> float | None:
    """Where the fold charts start: 1 s before the first release step that ran (the folds hold
    while the arms uncoil); None (the whole run) when no release step ran."""
    starts = [span.start for span in spans if span.kind == "release" and span.start is not None]
    return min(starts) - 1.0 if starts else None


def _step_lines(ax, spans: list[StepSpan]) -> None:
    for span in spans:
        if span.start is not None:
            ax.axvline(span.start, color="0.4", linestyle=":", linewidth=0.8)


def chronology_chart(record: RunRecord, spans: list[StepSpan], holds: list[Period], path: Path) -> Path:
    """Steps, sequencer state, coil and release commands, acknowledgements, events and monitor
    verdict on one time axis; HOLD periods shaded."""
    fig = Figure(figsize=(12, 5.2))
    ax = fig.add_subplot()
    lane = {name: len(CHRONOLOGY_LANES) - 1 - i for i, name in enumerate(CHRONOLOGY_LANES)}
    for i, span in enumerate(s for s in spans if s.start is not None):
        y = lane["steps"]
        ax.broken_barh([(span.start, span.end - span.start)], (y - 0.35, 0.7), color=f"C{i % 10}", alpha=0.6)
        ax.text(span.start + (span.end - span.start) / 2, y, span.id, ha="center", va="center", fontsize=7)
    for name, topic, value_of, colors in (
            ("sequencer state", topics.SEQUENCE_STATE.name, lambda m: m.state, STATE_COLORS),
            ("monitor verdict", topics.DIVERGENCE.name, lambda m: m.level, LEVEL_COLORS)):
        for start, end, value in _segments(record.on(topic), value_of):
            ax.broken_barh([(start, max(end - start, 0.05))], (lane[name] - 0.3, 0.6),
                           color=colors.get(value, "k"))
    for t, msg in record.on(topics.COIL_COMMAND.name):
        ax.plot(t, lane["coil commands"], COIL_MARKERS.get(msg.action, "o"), color="k", markersize=7)
    actuators = sorted({msg.actuator_id for _, msg in record.on(topics.RELEASE_COMMAND.name)}
                       | {msg.actuator_id for _, msg in record.on(topics.ACTUATOR_ACK.name)})
    offset = {a: 0.12 * (i % ARMS - (ARMS - 1) / 2) for i, a in enumerate(actuators)}
    for t, msg in record.on(topics.RELEASE_COMMAND.name):
        ax.plot(t, lane["release commands"] + offset[msg.actuator_id], RELEASE_MARKERS.get(msg.action, "o"),
                color="C3" if msg.action == ReleaseAction.FIRE else "C0", markersize=6)
    for t, msg in record.on(topics.ACTUATOR_ACK.name):
        ax.plot(t, lane["acknowledgements"] + offset[msg.actuator_id], "o", markersize=4,
                color=ACK_COLORS.get(msg.result, "k"))
    for t, msg in record.on(topics.SEQUENCE_EVENTS.name):
        ax.plot(t, lane["sequencer events"], "|", markersize=14, markeredgewidth=2,
                color=SEVERITY_COLORS.get(msg.severity, "k"))
    for hold in holds:
        ax.axvspan(hold.start, hold.end, color=HOLD_COLOR, alpha=0.15)
    ax.set_yticks([lane[name] for name in CHRONOLOGY_LANES], CHRONOLOGY_LANES, fontsize=8)
    ax.set_ylim(-0.7, len(CHRONOLOGY_LANES) - 0.3)
    ax.set_xlabel(_time_label(record))
    ax.grid(axis="x", alpha=0.3)
    ax.set_title(f"Chronology of {record.path.name}", fontsize=10)
    handles = (
        [Patch(color=STATE_COLORS[s], label=f"state {s.name}") for s in STATE_COLORS]
        + [Patch(color=LEVEL_COLORS[v], label=f"monitor {v.name}") for v in LEVEL_COLORS]
        + [Line2D([], [], linestyle="", marker=RELEASE_MARKERS[a], color="C3" if a == ReleaseAction.FIRE else "C0",
                  label=a.name) for a in RELEASE_MARKERS]
        + [Line2D([], [], linestyle="", marker=COIL_MARKERS[a], color="k", label=f"coil {a.name}")
           for a in COIL_MARKERS]
        + [Line2D([], [], linestyle="", marker="o", color=ACK_COLORS[r], label=f"ack {r.name}") for r in ACK_COLORS]
        + [Line2D([], [], linestyle="", marker="|", markeredgewidth=2, markersize=10, color=SEVERITY_COLORS[s],
                  label=f"event {s.name}") for s in SEVERITY_COLORS]
        + [Patch(color=HOLD_COLOR, alpha=0.3, label="HOLD period")])
    fig.legend(handles=handles, loc="lower center", ncol=8, fontsize=6.5, frameon=False)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    return _save(fig, path)


def channel_chart(record: RunRecord, channel: str, spans: list[StepSpan], periods: list[Period],
                  path: Path) -> Path:
    """Measured and expected `channel` (one of CHANNELS) for every arm (columns) and square loop
    (rows), with the monitor's divergence periods of that channel shaded."""
    title, unit = CHANNEL_LABELS[channel]
    measured, expected = record.measured, record.expected
    series = [s for s in (measured, expected) if s is not None]
    n_squares = max((s.n_squares for s in series), default=0)
    if not n_squares:
        return _no_data(path, f"{title}: no configuration was recorded")
    c = CHANNELS.index(channel)
    short = STRIP_CHANNELS[c]
    fig = Figure(figsize=(12, 1.9 * n_squares + 1.2))
    axes = fig.subplots(n_squares, ARMS, sharex=True, sharey=True, squeeze=False)
    for k in range(n_squares):
        for arm in range(ARMS):
            ax = axes[k, arm]
            for period in periods:
                stale = period.level == DivergenceLevel.STALE and period.arm is None
                mine = period.arm == arm and period.square == k + 1 and period.channel in (short, f"arm_symmetry_{short}")
                if stale or mine:
                    ax.axvspan(period.start, period.end, color=LEVEL_COLORS[period.level], alpha=0.35, linewidth=0)
            _step_lines(ax, spans)
            if measured is not None and k < measured.n_squares:
                ax.plot(measured.t, measured.values[:, c, arm, k], color="C0", linewidth=1.0)
            if expected is not None and k < expected.n_squares:  # on top: dashes let the measurement show
                ax.plot(expected.t, expected.values[:, c, arm, k], color="C1", linestyle=(0, (4, 3)), linewidth=1.5)
            ax.set_title(f"arm {arm}, square {k + 1}", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        axes[k, 0].set_ylabel(unit, fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel(_time_label(record), fontsize=8)
    window = fold_window_start(spans)
    end = max(s.t[-1] for s in series)
    axes[0, 0].set_xlim(min(window, end) if window is not None else min(s.t[0] for s in series), end)
    handles = [Line2D([], [], color="C0", label="measured"),
               Line2D([], [], color="C1", linestyle=(0, (4, 3)), linewidth=1.5, label="expected"),
               Line2D([], [], color="0.4", linestyle=":", label="step start")] + [
        Patch(color=LEVEL_COLORS[v], alpha=0.5, label=f"monitor {v.name}")
        for v in (DivergenceLevel.WARN, DivergenceLevel.FATAL, DivergenceLevel.STALE)]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"{title}: measured vs expected per arm and square loop ({record.path.name})", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    return _save(fig, path)


def _sample_at(series: ConfigurationSeries | None, t: float) -> np.ndarray | None:
    """Key points (arms, squares, 8, 3) of the last sample at or before t (the first if none is)."""
    if series is None:
        return None
    return series.points[max(0, int(np.searchsorted(series.t, t, side="right")) - 1)]


def snapshot_chart(record: RunRecord, spans: list[StepSpan], path: Path) -> Path:
    """The structure in 3-D at the end of every step that ran: measured (top row), expected (bottom)."""
    ended = [s for s in spans if s.end is not None]
    rows = [(name, series) for name, series in (("measured", record.measured), ("expected", record.expected))
            if series is not None]
    if not ended or not rows:
        return _no_data(path, "structure at step ends: no step ran, or no configuration was recorded")
    everything = np.concatenate([series.points[..., :2].reshape(-1, 2) for _, series in rows])
    limit = float(np.abs(everything).max()) * 1.05
    n_squares = rows[0][1].n_squares
    fig = Figure(figsize=(3.4 * len(ended), 3.5 * len(rows) + 0.6))
    for r, (name, series) in enumerate(rows):
        for i, span in enumerate(ended):
            ax = fig.add_subplot(len(rows), len(ended), r * len(ended) + i + 1, projection="3d")
            draw_structure(ax, _sample_at(series, span.end), SQUARE_COLORS, limit)
            ax.view_init(elev=28, azim=-60)
            ax.set_title(f"{name}, end of step {span.index} {span.id}\n(t = {span.end:.1f} s, {span.outcome})",
                         fontsize=8)
    handles = [Patch(color=SQUARE_COLORS[k], label=f"square {k + 1}") for k in range(n_squares)]
    fig.legend(handles=handles, loc="lower center", ncol=n_squares, fontsize=8, frameon=False)
    fig.suptitle(f"Structure at the end of each step ({record.path.name})", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 0.95))
    return _save(fig, path)


def comparison_chart(records: list[RunRecord], spans: list[list[StepSpan]], path: Path) -> Path:
    """Measured deployed size, mean over the arms, per square loop, of every run on one time axis
    (from 1 s before the earliest first release step, as the fold charts)."""
    sizes = [(record, record.measured) for record in records]
    n_squares = max((series.n_squares for _, series in sizes if series is not None), default=0)
    if not n_squares:
        return _no_data(path, "comparison: no run has a measured configuration")
    fig = Figure(figsize=(10, 2.2 * n_squares + 1))
    axes = fig.subplots(n_squares, 1, sharex=True, squeeze=False)[:, 0]
    size = CHANNELS.index("deployed_size")
    for r, (record, series) in enumerate(sizes):
        style = ("-", "--", ":", "-.")[r % 4]
        for k, ax in enumerate(axes):
            if series is not None and k < series.n_squares:
                ax.plot(series.t, series.values[:, size, :, k].mean(axis=1), linestyle=style, color=f"C{r}",
                        label=f"run {chr(65 + r)}: {record.path.name}")
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"square {k + 1}\nd/d_f [-]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper left")
    windows = [w for w in map(fold_window_start, spans) if w is not None]
    if windows:
        axes[0].set_xlim(left=min(windows))
    origins = sorted({record.origin_label for record in records})
    axes[-1].set_xlabel(f"time since {' or '.join(origins)} [s]")
    fig.suptitle("Measured deployed size, mean over the four arms, run by run", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def _no_data(path: Path, text: str) -> Path:
    fig = Figure(figsize=(6, 1.6))
    ax = fig.add_subplot()
    ax.axis("off")
    ax.text(0.5, 0.5, text, ha="center", va="center", fontsize=9, wrap=True)
    return _save(fig, path)
