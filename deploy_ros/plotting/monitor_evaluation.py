"""Charts of a monitor evaluation (deploy_ros.studies.monitor_evaluation): detection latency against
false alarms across the settings swept, and the trade-off a user tunes, latency against the
width of the predictor's timing envelope, per plant class."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt

APART = ("dropout", "set_stuck")
"""Fault classes left out of the settings chart: dropout is STALE, the same for every setting;
a whole set that does not move only the envelope sees (tradeoff_chart)."""


def _slowest(entry: dict, statistic: str) -> float | None:
    """The largest latency statistic over the judged fault classes (None: one undetected)."""
    values = [figures[statistic] for fault, figures in entry["faults"].items() if fault not in APART]
    return None if any(value is None for value in values) else max(values)


def _series(entries: list[dict]) -> dict[str, list[dict]]:
    """Settings grouped by name without its last "=value" part (sweep_settings' naming)."""
    series = {}
    for entry in entries:
        series.setdefault(entry["name"].rsplit("=", 1)[0], []).append(entry)
    return series


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def latency_chart(evaluation: dict, path: Path, detected_target: float = 0.99) -> Path:
    """Two panels, median and 95th-percentile latency of the slowest fault class against false
    alarms per healthy run over every plant class (symlog, so that zero shows); one line per
    series of settings, labelled with its value, the default as a star; hollow markers where
    some fault class is detected in fewer than detected_target of the runs."""
    runs = evaluation["runs"] * len(evaluation["plant_classes"])
    all_series = _series(evaluation["detectors"])
    fig, axes = plt.subplots(1, 2, figsize=(14, 6), sharex=True)
    for ax, statistic, title in ((axes[0], "latency_median_s", "median"), (axes[1], "latency_p95_s", "95th percentile")):
        for index, (series, entries) in enumerate(all_series.items()):
            is_default = series == "default"
            color = "black" if is_default else f"C{index}"
            dodge = (index - (len(all_series) - 1) / 2) * 0.6 / (len(all_series) * runs)
            points = sorted(((entry["false_alarm_rate"] or dodge, _slowest(entry, statistic), entry) for entry in entries
                             if _slowest(entry, statistic) is not None), key=lambda point: point[0])
            ax.plot([p[0] for p in points], [p[1] for p in points], "*" if is_default else "o-", color=color,
                    markersize=16 if is_default else 6, alpha=0.8, label=series)
            for rate, latency, entry in points:
                if not all(f["detected_fraction"] >= detected_target for f in entry["faults"].values()):
                    ax.plot(rate, latency, "o", color=color, markerfacecolor="white", markersize=6)
                if not is_default:
                    ax.annotate(entry["name"].rsplit("=", 1)[-1], (rate, latency), textcoords="offset points",
                                xytext=(4, 3 + 7 * (index % 3)), fontsize=7, color=color)
        ax.axhline(0.5, color="grey", linestyle="--", linewidth=1)
        ax.set_xscale("symlog", linthresh=1.0 / runs)
        ax.set_xlim(-0.5 / runs, None)
        ax.set_xlabel(f"false alarms per healthy run ({runs} runs, every plant class; zeros spread by series)")
        ax.set_ylabel(f"{title} latency from onset, slowest fault class [s]")
        ax.set_title(f"{title} detection latency (dashed: 0.5 s, the target for the median)", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    axes[0].plot([], [], "o", color="grey", markerfacecolor="white",
                 label=f"hollow: a fault class detected in < {detected_target:.0%} of runs")
    axes[0].legend(fontsize=8, loc="upper right", title="series (labels: value)", title_fontsize=8)
    faults = ", ".join(fault for fault in evaluation["default"]["faults"] if fault not in APART)
    fig.suptitle(f"Monitor settings, latency against false alarms. Faults: {faults} (dropout is STALE, the same "
                 f"for all; set_stuck: monitor_tradeoff.png)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def tradeoff_chart(evaluation: dict, path: Path) -> Path:
    """Per plant class, against the envelope's width (its slowest factor; fastest = 1/slowest):
    false alarms per healthy run (left) and the median latency of the fault the envelope alone
    sees, a whole set that does not move after its release (right)."""
    entries = sorted((entry for entry in evaluation["detectors"]
                      if entry["name"] == "default" or entry["name"].startswith("envelope")),
                     key=lambda entry: entry["envelope_slowest"])
    widths = [entry["envelope_slowest"] for entry in entries]
    fig, (rates, latencies) = plt.subplots(1, 2, figsize=(14, 6), sharex=True)
    for index, (name, per_setting) in enumerate(evaluation["plant_classes"].items()):
        figures = [per_setting[entry["name"]] for entry in entries]
        rates.plot(widths, [f["false_alarm_rate"] for f in figures], "o-", color=f"C{index}", label=name)
        latencies.plot(widths, [f["faults"]["set_stuck"]["latency_median_s"] for f in figures], "o-",
                       color=f"C{index}", label=name)
    default = next(entry["envelope_slowest"] for entry in entries if entry["name"] == "default")
    for ax in (rates, latencies):
        ax.axvline(default, color="black", linestyle=":", linewidth=1)
        ax.set_xscale("log")
        ax.set_xticks(widths, [f"x{w:g}" for w in widths])
        ax.set_xlabel("envelope width: latest start / latch as a factor of the prediction (dotted: default)")
        ax.grid(alpha=0.3, which="both")
    rates.set_ylabel(f"false alarms per healthy run ({evaluation['runs']} runs per class)")
    rates.set_title("narrower than the slowest plant: healthy releases look late", fontsize=10)
    rates.legend(fontsize=8, title="plant class", title_fontsize=8)
    latencies.set_ylabel("median latency from onset [s]")
    latencies.set_title("a whole set released but not moving, seen only by the envelope (median over both\n"
                        "releases: the second's is narrowed to x2 of the scale learned, never wider)", fontsize=10)
    latencies.axhline(0.5, color="grey", linestyle="--", linewidth=1)
    fig.suptitle("Monitor trade-off: width of the predictor's timing envelope", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)
