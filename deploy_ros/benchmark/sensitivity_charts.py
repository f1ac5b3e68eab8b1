"""PNG charts of the sensitivity study (tornado, Monte-Carlo spread) and of the fidelity levels."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

FIGURE_LABELS = {
    "h_over_b_centre_fold": ("h/b at the centre fold [-]", 1.0),
    "square1_flange_stall_m": ("square 1 flange stall [mm]", 1e3),
}


def _label(key: str) -> tuple[str, float]:
    if key.startswith("latch_s_release_"):
        return f"latch time, release {key.rsplit('_', 1)[-1]} [s]", 1.0
    return FIGURE_LABELS[key]


def tornado_chart(study: dict, path: Path, bars: int = 10) -> Path:
    """Per figure, the `bars` inputs that move it most, each bar from its value at the input's
    low end to its value at the high end, about the nominal."""
    figures = list(study["monte_carlo"])
    fig, axes = plt.subplots(1, len(figures), figsize=(5.2 * len(figures), 5.2))
    for ax, key in zip(np.atleast_1d(axes), figures):
        label, scale = _label(key)
        nominal = study["nominal"][key] * scale
        rows = sorted(study["tornado"], key=lambda r: abs(r["at_high"][key] - r["at_low"][key]))[-bars:]
        names = []
        for y, row in enumerate(rows):
            low, high = row["at_low"][key] * scale, row["at_high"][key] * scale
            ax.barh(y, low - nominal, left=nominal, color="C0", alpha=0.8, label="input at low end" if y == 0 else None)
            ax.barh(y, high - nominal, left=nominal, color="C3", alpha=0.8, label="input at high end" if y == 0 else None)
            plan = [f"{end}: {row['at_' + end]['planner_choice']}" for end in ("low", "high")
                    if row["at_" + end]["planner_choice"] != study["nominal"]["planner_choice"]]
            names.append(row["input"] + (f" [plan {', '.join(plan)}]" if plan else ""))
        ax.axvline(nominal, color="k", lw=0.8)
        ax.ticklabel_format(axis="x", useOffset=False)
        ax.set_yticks(range(len(rows)), names, fontsize=6)
        ax.set_xlabel(label)
        ax.grid(axis="x", alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Tornado: one input at a time to each end of its range (latch times at level {study['level']}; "
                 f"[plan ...]: the planner's choice at that end where it is not {study['nominal']['planner_choice']})",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def spread_chart(study: dict, path: Path) -> Path:
    """Monte-Carlo histogram of every figure with its nominal and 5-95 % band, and the share of
    draws for which the planner chose each scheme."""
    figures = list(study["monte_carlo"])
    fig, axes = plt.subplots(1, len(figures) + 1, figsize=(3.9 * (len(figures) + 1), 4))
    for ax, key in zip(axes, figures):
        label, scale = _label(key)
        values = np.array([draw[key] for draw in study["draws"]], dtype=float) * scale
        row = study["monte_carlo"][key]
        ax.hist(values[np.isfinite(values)], bins=20, color="C0", alpha=0.8)
        ax.axvline(row["nominal"] * scale, color="k", lw=1, label=f"nominal {row['nominal'] * scale:.3g}")
        if row["p05"] is not None:
            ax.axvspan(row["p05"] * scale, row["p95"] * scale, color="C1", alpha=0.2,
                       label=f"5-95 %: {row['p05'] * scale:.3g}-{row['p95'] * scale:.3g}")
        ax.set_xlabel(label)
        ax.set_ylabel("draws")
        ax.legend(fontsize=7)
    choices = study["planner_choice"]
    axes[-1].bar(range(len(choices)), list(choices.values()), color="C2")
    axes[-1].set_xticks(range(len(choices)), list(choices), fontsize=8)
    axes[-1].set_ylabel("share of draws")
    axes[-1].set_title("planner's choice", fontsize=9)
    fig.suptitle(f"Monte-Carlo spread over every input's range ({study['samples']} draws, seed {study['seed']}, "
                 f"latch times at level {study['level']})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fidelity_chart(scenes: list[dict], path: Path) -> Path:
    """Per scene, each level's CPU cost relative to the reference against its key-point and
    latch-time errors, the scene's tolerances dashed and its selected level filled."""
    fig, (ax_p, ax_t) = plt.subplots(1, 2, figsize=(12, 4.8))
    names = [level["level"] for level in scenes[0]["levels"]]
    for k, scene in enumerate(scenes):
        for ax, key, tolerance in ((ax_p, "position_error_m", scene["position_tolerance_m"]),
                                   (ax_t, "timing_error_s", scene["timing_tolerance_s"])):
            x = [max(level[key], 1e-9) for level in scene["levels"]]
            y = [level["cost_ratio"] for level in scene["levels"]]
            ax.plot(x, y, "-", color=f"C{k}", alpha=0.4)
            for xi, yi, name in zip(x, y, names):
                ax.plot(xi, yi, "o", color=f"C{k}", mfc="white" if name != scene["selected"] else f"C{k}",
                        ms=8 if name == scene["selected"] else 5)
            if tolerance is not None:
                ax.axvline(tolerance, color=f"C{k}", ls="--", lw=0.8,
                           label=f"{scene['scene']} ({scene['environment']}): selects {scene['selected']}")
    for xi, yi, name in zip([max(level["position_error_m"], 1e-9) for level in scenes[0]["levels"]],
                            [level["cost_ratio"] for level in scenes[0]["levels"]], names):
        ax_p.annotate(name, (xi, yi), fontsize=7, xytext=(4, 4), textcoords="offset points")
    for ax, xlabel in ((ax_p, "worst key-point error vs the reference [m] (1e-9: none)"),
                       (ax_t, "worst latch-time error vs the reference [s] (1e-9: none)")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("CPU time / the reference's")
        ax.grid(alpha=0.3, which="both")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle("Fidelity levels: cost saved against accuracy lost per scene (filled: the level the scene selects; "
                 "dashed: its tolerance)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_study(study: dict, directory: Path) -> list[Path]:
    """sensitivity.json, tornado.png and spread.png in `directory` (created)."""
    import json

    directory.mkdir(parents=True, exist_ok=True)
    document = directory / "sensitivity.json"
    document.write_text(json.dumps(study, indent=2) + "\n")
    return [document, tornado_chart(study, directory / "tornado.png"), spread_chart(study, directory / "spread.png")]
