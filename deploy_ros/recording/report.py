"""The offline HTML report of one recorded run, or of several side by side: summary, step table,
charts (PNG next to index.html), events and the embedded files. No network resources."""
from __future__ import annotations

import html
import math
from dataclasses import dataclass
from pathlib import Path

from deploy_ros.model import topics
from deploy_ros.model.messages import Severity
from deploy_ros.model.structure import CHANNELS
from deploy_ros.recording import run_charts
from deploy_ros.recording import analysis
from deploy_ros.recording.run_record import RunRecord
from deploy_ros.recording.writer import (
    LAUNCH_CONFIG_METADATA, RECORDING_METADATA, RUN_METADATA, SEQUENCE_METADATA, STRUCTURE_METADATA)

REPORT_FILE = "index.html"
EMBEDDED_FILES = ((LAUNCH_CONFIG_METADATA, "launch config"), (STRUCTURE_METADATA, "structure parameters"),
                  (SEQUENCE_METADATA, "sequence file"))
STEP_HEADERS = ("#", "step", "kind", "start [s]", "duration [s]", "outcome", "worst monitor level",
                "peak |Δ| inner fold [deg]", "peak |Δ| outer fold [deg]", "peak |Δ| rotation [deg]",
                "peak |Δ| size [-]")


STYLE = """
body { font-family: sans-serif; margin: 1.5em; color: #222; }
.runs { display: grid; grid-template-columns: repeat(var(--runs), minmax(0, 1fr)); gap: 2em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0 1em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
th { background: #eee; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.verdict { font-size: 1.2em; font-weight: bold; }
.problem { color: #a50f15; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #444; }
pre { background: #f6f6f6; padding: 0.5em; font-size: 0.8em; overflow-x: auto; }
"""


@dataclass(frozen=True)
class Chart:
    """One PNG of the report and what it shows."""

    file: str
    caption: str


@dataclass
class RunReport:
    """One run with what the report derives from it."""

    label: str
    record: RunRecord
    steps: list[analysis.StepSpan]
    charts: list[Chart]


def write_report(records: list[RunRecord], out_dir: str | Path) -> Path:
    """Write the charts and index.html of one run (or several, compared) into out_dir; its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    several = len(records) > 1
    runs = [_charts(record, out, f"run{chr(97 + i)}_" if several else "", f"run {chr(65 + i)}" if several else "")
            for i, record in enumerate(records)]
    comparison = None
    if several:
        run_charts.comparison_chart(records, [run.steps for run in runs], out / "comparison.png")
        comparison = Chart("comparison.png", "Measured deployed size of every square loop (mean over the four "
                           "arms) of each run against time since its deployment start, from 1 s before the "
                           "earliest first release step.")
    path = out / REPORT_FILE
    path.write_text(_page(runs, comparison), encoding="utf-8")
    return path


def _charts(record: RunRecord, out: Path, prefix: str, label: str) -> RunReport:
    steps = analysis.step_spans(record)
    periods = analysis.divergence_periods(record)
    charts = [Chart(run_charts.chronology_chart(record, steps, analysis.hold_periods(record),
                                              out / f"{prefix}chronology.png").name,
                    "Chronology: steps (from the sequencer's events), sequencer state, coil and release commands "
                    "(ARM, FIRE per actuator, one row offset per arm), acknowledgements by result, sequencer "
                    "events by severity, and the monitor's verdict; HOLD periods shaded.")]
    for channel in CHANNELS:
        title, unit = run_charts.CHANNEL_LABELS[channel]
        file = run_charts.channel_chart(record, channel, steps, periods, out / f"{prefix}{channel}.png").name
        charts.append(Chart(file, f"{title} ({unit}): measured (solid) against expected (dashed) for every arm and "
                                  "square loop; periods the monitor flagged this channel (or its arm symmetry) are "
                                  "shaded by level, STALE (no verdict) on every panel; dotted lines are step starts. "
                                  "From 1 s before the first release step when one ran (the folds hold while the "
                                  "arms uncoil; the chronology shows the whole run)."))
    charts.append(Chart(run_charts.snapshot_chart(record, steps, out / f"{prefix}structure_at_step_ends.png").name,
                        "The whole structure in 3-D (every arm from its own key points) at the end of each step "
                        "that ran: measured configuration (top) and expected (bottom)."))
    return RunReport(label, record, steps, charts)


def _e(value) -> str:
    return html.escape(str(value))


def _number(value, digits: int) -> str:
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _table(headers, rows, numeric=()) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f'<td class="num">{_e(cell)}</td>' if i in numeric else f"<td>{_e(cell)}</td>"
                                    for i, cell in enumerate(row)) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _step_rows(steps: list[analysis.StepSpan]):
    for step in steps:
        peak = step.peak_residual or {}
        yield (step.index, step.id, step.kind, _number(step.start, 2), _number(step.duration, 2), step.outcome,
               step.worst_level.name if step.worst_level is not None else "–",
               *(_number(peak.get(name), 3 if name == "deployed_size" else 2) for name in CHANNELS))


def _run_section(run: RunReport) -> str:
    record = run.record
    meta = record.metadata.get(RUN_METADATA, {})
    stats = record.metadata.get(RECORDING_METADATA, {})
    dropped = sum(int(v) for k, v in stats.items() if k.startswith("dropped:"))
    lost = sum(int(v) for k, v in stats.items() if k.startswith("lost:"))
    parts = [f"<h2>{_e(run.label + ': ' if run.label else '')}{_e(meta.get('run_name', record.path.stem))}</h2>",
             f'<p class="verdict">Verdict: {_e(analysis.verdict(record))}</p>',
             _table(("file", "recording started (UTC)", "recorded [s]", "time origin", "recorder"),
                    [(record.path.name, meta.get("start_time_utc", "–"), f"{record.duration_s:.1f}",
                      record.origin_label,
                      f"{dropped} dropped, {lost} lost in DDS, CPU {stats.get('cpu_s', '–')} s"
                      if stats else "no statistics (recording not closed)")])]
    parts += [f'<p class="problem">{_e(problem)}</p>' for problem in record.problems]
    gaps = analysis.silences(record)
    parts += ["<h3>Gaps</h3>",
              _table(("topic", "from [s]", "to [s]", "unheard [s]"),
                     [(gap.topic, f"{gap.start:.2f}", f"{gap.end:.2f}", f"{gap.end - gap.start:.2f}") for gap in gaps],
                     numeric=(1, 2, 3)) if gaps else "",
              f"<p>{len(gaps) or 'No'} gap{'s' if len(gaps) != 1 else ''} longer than {analysis.SILENCE_S:g} s on "
              f"the topics published all the time ({', '.join(analysis.STEADY_TOPICS)}): what was published there "
              f"is not in the recording (a link down, a node stopped, a starved recorder).</p>"]
    parts += ["<h3>Steps</h3>",
              _table(STEP_HEADERS, _step_rows(run.steps), numeric=(0, 3, 4, 7, 8, 9, 10)),
              "<p>Peak |Δ|: largest |measured − expected| over every arm and square during the step, the "
              "expected value interpolated at the measurement's stamp. Worst monitor level: over the monitor's "
              "divergence reports during the step.</p>"]
    parts += ["<h3>Charts</h3>"] + [
        f'<figure><img src="{_e(chart.file)}" alt="{_e(chart.caption)}"><figcaption>{_e(chart.caption)}'
        f"</figcaption></figure>" for chart in run.charts]
    events = [(f"{t:.2f}", analysis.enum_name(Severity, e.severity), e.code,
               e.step_index, e.step_id, e.actuator_id, e.detail) for t, e in record.on(topics.SEQUENCE_EVENTS.name)]
    parts += ["<h3>Sequencer events</h3>",
              _table(("t [s]", "severity", "code", "step", "step id", "actuator", "detail"), events, numeric=(0, 3))
              if events else "<p>No sequencer event was recorded.</p>"]
    parts += ["<h3>Topics</h3>",
              _table(("topic", "type", "messages"),
                     [(topic, record.topic_types.get(topic, ""), record.counts.get(topic, 0))
                      for topic in sorted(record.topic_types)], numeric=(2,))]
    for name, title in EMBEDDED_FILES:
        embedded = record.metadata.get(name)
        if embedded:
            parts.append(f"<details><summary>{_e(title)}: {_e(embedded.get('path', ''))}</summary>"
                         f"<pre>{_e(embedded.get('content', ''))}</pre></details>")
    return "<section>" + "\n".join(parts) + "</section>"


def _comparison_section(runs: list[RunReport], chart: Chart) -> str:
    count = max(len(run.steps) for run in runs)
    rows = []
    for i in range(count):
        steps = [run.steps[i] if i < len(run.steps) else None for run in runs]
        first = next(step for step in steps if step is not None)
        durations = [step.duration if step is not None else None for step in steps]
        delta = (durations[1] - durations[0]) if None not in durations[:2] else None
        rows.append((i, first.id, *(_number(d, 2) for d in durations), _number(delta, 2),
                     *((step.outcome if step else "–") for step in steps)))
    headers = ("#", "step", *(f"{run.label} duration [s]" for run in runs), "B − A [s]",
               *(f"{run.label} outcome" for run in runs))
    verdicts = _table(("run", "file", "verdict"),
                      [(run.label, run.record.path.name, analysis.verdict(run.record)) for run in runs])
    return (f"<section><h2>Comparison</h2>{verdicts}{_table(headers, rows, numeric=tuple(range(2, 3 + len(runs))))}"
            f'<figure><img src="{_e(chart.file)}" alt="{_e(chart.caption)}"><figcaption>{_e(chart.caption)}'
            f"</figcaption></figure></section>")


def _page(runs: list[RunReport], comparison: Chart | None) -> str:
    title = " vs ".join(run.record.path.name for run in runs)
    body = [_comparison_section(runs, comparison)] if comparison else []
    body.append(f'<div class="runs" style="--runs: {len(runs)}">' + "".join(_run_section(run) for run in runs) + "</div>")
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>Deployment report: {_e(title)}'
            f"</title><style>{STYLE}</style></head><body><h1>Deployment report</h1>{''.join(body)}</body></html>\n")
