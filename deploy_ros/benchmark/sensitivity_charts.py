"""PNG charts of the sensitivity study (tornado, Monte-Carlo spread) and of the fidelity levels."""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from .sensitivity import LATCH, UNMOVED, figure_keys, figure_value, tornado_movement

FIGURE_LABELS = {"least_clearance_m": ("least clearance margin of the scheme [mm]", 1e3),
                 "batten_moment_ratio": ("largest batten moment / peak fold moment [-]", 1.0)}
OUTCOME_TEXT = {"stall": "stalls", "invalid": "path invalid"}


def _label(key: tuple, study: dict) -> tuple[str, float]:
    if len(key) == 1:
        return FIGURE_LABELS[key[0]]
    level = next(s["level"] for s in study["scenes"] if s["label"] == key[0])
    return f"release {key[1]} latch [s], {key[0]} ({level})", 1.0


def _outcome(figures: dict, key: tuple) -> str | None:
    """What a latch figure is at one draw or tornado end: latch, stall, invalid; None: not evaluated."""
    releases = figures["releases"][key[0]]
    return None if releases is None else releases[key[1] - 1]["outcome"]


def _end_notes(row: dict, key: tuple, nominal: dict) -> list[str]:
    """What the bar cannot show at an input's ends: a stall, an invalid path, no flat structure,
    another plan."""
    notes = []
    for end in ("low", "high"):
        at = row["at_" + end]
        if at["least_clearance_m"] is None:
            notes.append(f"{end}: cannot lie flat")
            continue
        if len(key) > 1 and _outcome(at, key) != LATCH:
            notes.append(f"{end}: {OUTCOME_TEXT[_outcome(at, key)]}")
        if at["planner_choice"] != nominal["planner_choice"]:
            notes.append(f"{end}: plan {at['planner_choice']}")
    return notes


def _grid(panels: int, columns: int = 4, width: float = 4.6, height: float = 4.2):
    rows = -(-panels // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(width * columns, height * rows), squeeze=False)
    for ax in axes.flat[panels:]:
        ax.axis("off")
    return fig, list(axes.flat)


def tornado_chart(study: dict, path: Path, bars: int = 10) -> Path:
    """Per figure, the `bars` inputs that move it most (of those that move it), each bar from its
    value at the input's low end to its value at the high end, about the nominal; an end where the
    release stalls, its path is invalid or the structure cannot lie flat is named instead of drawn."""
    keys = figure_keys(study)
    fig, axes = _grid(len(keys), width=5.2, height=4.6)
    for ax, key in zip(axes, keys):
        label, scale = _label(key, study)
        ax.set_xlabel(label, fontsize=8)
        value = figure_value(study["nominal"], key)
        if value is None:
            ends = [f"{row['input']} at its {end} end: {at:.3g}" for row in study["tornado"] for end in ("low", "high")
                    if (at := figure_value(row["at_" + end], key)) is not None]
            ax.text(0.5, 0.5, "\n".join([f"{OUTCOME_TEXT[_outcome(study['nominal'], key)]} at the nominal inputs; "
                                         "latches with", *ends] if ends else
                                        [f"{OUTCOME_TEXT[_outcome(study['nominal'], key)]} at the nominal inputs"]),
                    ha="center", va="center", transform=ax.transAxes, fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        nominal = value * scale
        rows = sorted((r for r in study["tornado"] if tornado_movement(r, key) > UNMOVED),
                      key=lambda r: tornado_movement(r, key))[-bars:]
        if not rows:
            ax.text(0.5, 0.5, "no input moves it", ha="center", va="center", transform=ax.transAxes, fontsize=8)
        names, labelled = [], set()
        for y, row in enumerate(rows):
            for end, color in (("low", "C0"), ("high", "C3")):
                at = figure_value(row["at_" + end], key)
                if at is not None:
                    ax.barh(y, at * scale - nominal, left=nominal, color=color, alpha=0.8,
                            label=None if end in labelled else f"input at {end} end")
                    labelled.add(end)
            notes = _end_notes(row, key, study["nominal"])
            names.append(row["input"] + (f" [{', '.join(notes)}]" if notes else ""))
        ax.axvline(nominal, color="k", lw=0.8)
        if key == ("batten_moment_ratio",):
            ax.axvline(study["allowed_batten_moment_ratio"], color="k", lw=1, ls="--", label="allowed")
        ax.ticklabel_format(axis="x", useOffset=False)
        ax.set_yticks(range(len(rows)), names, fontsize=6)
        ax.grid(axis="x", alpha=0.3)
        if labelled:
            ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Tornado of scheme {study['scheme']}: one input at a time to each end of its range "
                 "([...]: what the bar cannot show at an end)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _histogram(ax, study: dict, key: tuple) -> None:
    label, scale = _label(key, study)
    values = np.array([v for v in (figure_value(d, key) for d in study["draws"]) if v is not None], dtype=float)
    if len(key) == 1:
        row = study["monte_carlo"][key[0]]
        nominal = row["nominal"]
    else:
        row = next(b for b in study["bands"] if (b["scene"], b["release"]) == key)
        nominal = row["nominal_latch_s"]
        ax.set_title(f"{row['latched']} latch, {row['stalls']} stall, {row['invalid']} path invalid "
                     f"(of {row['evaluated']} that lie flat)", fontsize=8)
    if values.size:
        ax.hist(values * scale, bins=20, color="C0", alpha=0.8)
    else:
        ax.text(0.5, 0.5, "no draw latches", ha="center", va="center", transform=ax.transAxes)
    if nominal is not None:
        ax.axvline(nominal * scale, color="k", lw=1, label=f"nominal {nominal * scale:.3g}")
    if row["p05"] is not None:
        ax.axvspan(row["p05"] * scale, row["p95"] * scale, color="C1", alpha=0.2,
                   label=f"5-95 %: {row['p05'] * scale:.3g}-{row['p95'] * scale:.3g}")
    if key == ("least_clearance_m",):
        ax.axvline(0.0, color="C3", lw=1, ls="--", label="interference below")
    elif key == ("batten_moment_ratio",):
        ax.axvline(study["allowed_batten_moment_ratio"], color="C3", lw=1, ls="--", label="allowed")
    ax.set_xlabel(label, fontsize=8)
    ax.set_ylabel("draws")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def _pull_panel(ax, study: dict) -> None:
    """The pull's worst moment ratio of every release under the retractor against the drawn folded
    tension: the path is invalid at 1 and above."""
    nominal_tension = study["inputs"].get("retractor_tension_star_n", {}).get("nominal")
    for scene in (s for s in study["scenes"] if s["retractor"]):
        for j in range(1, study["releases"] + 1):
            points = [(d["values"].get("retractor_tension_star_n", nominal_tension), d["releases"][scene["label"]][j - 1])
                      for d in study["draws"] if d["releases"][scene["label"]] is not None]
            points = [(t, row) for t, row in points if row["pull_ratio"] is not None and t is not None]
            for outcome, marker in ((LATCH, "o"), ("stall", "s"), ("invalid", "x")):
                chosen = [(t, row["pull_ratio"]) for t, row in points if row["outcome"] == outcome]
                if chosen:
                    x, y = zip(*chosen)
                    ax.plot(x, y, marker, color=f"C{j - 1}", ms=4, alpha=0.7, clip_on=False,
                            label=f"{scene['label']}, release {j}: {outcome} ({len(chosen)})")
    ax.axhline(1.0, color="C3", ls="--", lw=1, label="path invalid at and above")
    ax.set_yscale("symlog", linthresh=0.1)
    ax.set_ylim(bottom=0.0)  # a release the pull does not reach (release 1) sits at 0
    ax.set_xlabel("drawn folded retractor tension [N]", fontsize=8)
    ax.set_ylabel("worst pull moment / peak fold moment [-]", fontsize=8)
    ax.set_title("the retractor's pull on the path", fontsize=8)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)


def spread_chart(study: dict, path: Path) -> Path:
    """Monte-Carlo histogram of every figure with its nominal and 5-95 % band (clearance over the
    draws that lie flat, latch times over the draws that latch, stalls and invalid paths counted in
    the title), the share of draws that clear, interfere or cannot lie flat, the planner's choices
    and the retractor's pull against its drawn tension."""
    keys = figure_keys(study)
    fig, axes = _grid(len(keys) + 3)
    geometric = [key for key in keys if len(key) == 1]
    for ax, key in zip(axes, geometric):
        _histogram(ax, study, key)
    inter, draws = study["interference"], study["draws"]
    interfering = sum(d["interference"] and d["least_clearance_m"] is not None for d in draws)
    shares = {"clears": 1 - inter["probability"], "interferes": interfering / len(draws),
              "cannot lie flat": inter["cannot_lie_flat"] / len(draws)}
    bar, choice = axes[len(geometric)], axes[len(geometric) + 1]
    bar.bar(range(3), list(shares.values()), color=["C2", "C3", "C7"])
    bar.set_xticks(range(3), list(shares), fontsize=8)
    bar.set_ylabel("share of draws")
    bar.set_title(f"scheme {study['scheme']}: interference {100 * inter['probability']:.0f} %", fontsize=9)
    choices = study["planner_choice"]
    choice.bar(range(len(choices)), list(choices.values()), color="C2")
    choice.set_xticks(range(len(choices)), list(choices), fontsize=8)
    choice.set_ylabel("share of draws")
    choice.set_title("planner's choice", fontsize=9)
    latches = [key for key in keys if len(key) > 1]
    for ax, key in zip(axes[len(geometric) + 2:], latches):
        _histogram(ax, study, key)
    _pull_panel(axes[len(keys) + 2], study)
    fig.suptitle(f"Monte-Carlo spread over every uncertain input's range ({study['samples']} draws, seed "
                 f"{study['seed']})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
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


ROW_LISTS = ("tornado", "draws")
"""The study's long lists, written one row per line."""


def study_json(study: dict) -> str:
    """The study as JSON text: indented, with each tornado row and each draw on a line of its own."""
    parts = []
    for key, value in study.items():
        if key in ROW_LISTS:
            text = "[\n" + ",\n".join("    " + json.dumps(row) for row in value) + "\n  ]"
        else:
            text = json.dumps(value, indent=2).replace("\n", "\n  ")
        parts.append(f"  {json.dumps(key)}: {text}")
    return "{\n" + ",\n".join(parts) + "\n}\n"


def write_study(study: dict, directory: Path) -> list[Path]:
    """sensitivity.json, tornado.png and spread.png in `directory` (created)."""
    directory.mkdir(parents=True, exist_ok=True)
    document = directory / "sensitivity.json"
    document.write_text(study_json(study))
    return [document, tornado_chart(study, directory / "tornado.png"), spread_chart(study, directory / "spread.png")]
