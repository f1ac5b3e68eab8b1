"""PNG charts of the sensitivity study (tornado, Monte-Carlo spread) and of the fidelity levels."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from .sensitivity import tornado_movement

FIGURE_LABELS = {"least_clearance_m": ("least clearance margin of the scheme [mm]", 1e3),
                 "batten_moment_ratio": ("largest batten moment / peak fold moment [-]", 1.0)}


def _label(key: str) -> tuple[str, float]:
    if key.startswith("latch_s_release_"):
        return f"latch time, release {key.rsplit('_', 1)[-1]} [s]", 1.0
    return FIGURE_LABELS[key]


def _end_notes(row: dict, key: str, nominal: dict) -> list[str]:
    """What the bar cannot show at an input's ends: a stall or no flat structure, another plan."""
    notes = []
    for end in ("low", "high"):
        at = row["at_" + end]
        if at["least_clearance_m"] is None:
            notes.append(f"{end}: cannot lie flat")
            continue
        if at[key] is None:
            notes.append(f"{end}: stalls")
        if at["planner_choice"] != nominal["planner_choice"]:
            notes.append(f"{end}: plan {at['planner_choice']}")
    return notes


def tornado_chart(study: dict, path: Path, bars: int = 10) -> Path:
    """Per figure, the `bars` inputs that move it most (of those that move it), each bar from its
    value at the input's low end to its value at the high end, about the nominal; an end where the
    release stalls or the structure cannot lie flat is named instead of drawn."""
    figures = list(study["monte_carlo"])
    fig, axes = plt.subplots(1, len(figures), figsize=(5.6 * len(figures), 5.4))
    for ax, key in zip(np.atleast_1d(axes), figures):
        label, scale = _label(key)
        ax.set_xlabel(label)
        if study["nominal"][key] is None:
            ax.text(0.5, 0.5, "stalls at the nominal inputs", ha="center", va="center", transform=ax.transAxes)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        nominal = study["nominal"][key] * scale
        rows = sorted((r for r in study["tornado"] if tornado_movement(r, key) > 0),
                      key=lambda r: tornado_movement(r, key))[-bars:]
        names, labelled = [], set()
        for y, row in enumerate(rows):
            for end, color in (("low", "C0"), ("high", "C3")):
                value = row["at_" + end][key]
                if value is not None:
                    ax.barh(y, value * scale - nominal, left=nominal, color=color, alpha=0.8,
                            label=None if end in labelled else f"input at {end} end")
                    labelled.add(end)
            notes = _end_notes(row, key, study["nominal"])
            names.append(row["input"] + (f" [{', '.join(notes)}]" if notes else ""))
        ax.axvline(nominal, color="k", lw=0.8)
        if key == "batten_moment_ratio":
            ax.axvline(study["allowed_batten_moment_ratio"], color="k", lw=1, ls="--", label="allowed")
        ax.ticklabel_format(axis="x", useOffset=False)
        ax.set_yticks(range(len(rows)), names, fontsize=6)
        ax.grid(axis="x", alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Tornado of scheme {study['scheme']}: one input at a time to each end of its range (latch times at "
                 f"level {study['level']}; [...]: what the bar cannot show at an end)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def spread_chart(study: dict, path: Path) -> Path:
    """Monte-Carlo histogram of every figure with its nominal and 5-95 % band (clearance over the
    draws that lie flat, latch times over the draws that latch, stalls counted in the title), the
    share of draws that clear, interfere or cannot lie flat, and the planner's choices."""
    figures = list(study["monte_carlo"])
    fig, axes = plt.subplots(1, len(figures) + 2, figsize=(3.9 * (len(figures) + 2), 4))
    for ax, key in zip(axes, figures):
        label, scale = _label(key)
        row = study["monte_carlo"][key]
        values = np.array([draw[key] for draw in study["draws"] if draw[key] is not None], dtype=float) * scale
        ax.hist(values, bins=20, color="C0", alpha=0.8)
        if row["nominal"] is not None:
            ax.axvline(row["nominal"] * scale, color="k", lw=1, label=f"nominal {row['nominal'] * scale:.3g}")
        if row["p05"] is not None:
            ax.axvspan(row["p05"] * scale, row["p95"] * scale, color="C1", alpha=0.2,
                       label=f"5-95 %: {row['p05'] * scale:.3g}-{row['p95'] * scale:.3g}")
        if key == "least_clearance_m":
            ax.axvline(0.0, color="C3", lw=1, ls="--", label="interference below")
        elif key == "batten_moment_ratio":
            ax.axvline(study["allowed_batten_moment_ratio"], color="C3", lw=1, ls="--", label="allowed")
        else:
            share = 100 * (row["stall_fraction"] or 0)
            ax.set_title(f"{row['stalls']} stalls ({share:.0f} % of the draws that lie flat)", fontsize=8)
        ax.set_xlabel(label)
        ax.set_ylabel("draws")
        ax.legend(fontsize=7)
    inter, draws = study["interference"], study["draws"]
    interfering = sum(d["interference"] and d["least_clearance_m"] is not None for d in draws)
    shares = {"clears": 1 - inter["probability"], "interferes": interfering / len(draws),
              "cannot lie flat": inter["cannot_lie_flat"] / len(draws)}
    axes[-2].bar(range(3), list(shares.values()), color=["C2", "C3", "C7"])
    axes[-2].set_xticks(range(3), list(shares), fontsize=8)
    axes[-2].set_ylabel("share of draws")
    axes[-2].set_title(f"scheme {study['scheme']}: interference {100 * inter['probability']:.0f} %", fontsize=9)
    choices = study["planner_choice"]
    axes[-1].bar(range(len(choices)), list(choices.values()), color="C2")
    axes[-1].set_xticks(range(len(choices)), list(choices), fontsize=8)
    axes[-1].set_ylabel("share of draws")
    axes[-1].set_title("planner's choice", fontsize=9)
    fig.suptitle(f"Monte-Carlo spread over every uncertain input's range ({study['samples']} draws, seed "
                 f"{study['seed']}, latch times at level {study['level']})", fontsize=9)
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
