"""Charts of the planner's search (admissible region of one hairpin set) and of the flange margin
along a release sequence."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..kinematics.clearance import SequenceClearance, sequence_clearance
from ..kinematics.module import Module, scheme_from_groups
from ..planning.limits import PlanningLimits
from ..planning.placement import PlacementSearch, fold_fraction, gap_of, with_gap, with_set_fold

_GUESS = "flange width w = {w:.0f} mm and inner square sizes are nominal guesses; a margin of -w = touching or penetrating"


def placement_chart(search: PlacementSearch, path: Path, current: tuple[float, float] | None = None) -> None:
    """Least flange margin over the sequence against the set's fold location and the gap between
    squares, with the admissible region (clear and cords within tolerance) outlined."""
    w = search.flange_width_m * 1000
    gaps = search.gaps_m * 1000
    fig, ax = plt.subplots(figsize=(7.5, 5))
    mesh = ax.pcolormesh(search.fractions, gaps, search.margin_m * 1000, shading="nearest", cmap="RdYlGn",
                         vmin=-w, vmax=w)
    fig.colorbar(mesh, ax=ax, label="least flange margin over the sequence [mm]")
    ax.contour(search.fractions, gaps, search.margin_m * 1000, levels=[0.0], colors="k", linewidths=1.5)
    ax.contour(search.fractions, gaps, search.cords_ok.astype(float), levels=[0.5], colors="b",
               linewidths=1.2, linestyles="--")
    ok = np.argwhere(search.admissible)
    ax.plot(search.fractions[ok[:, 1]], gaps[ok[:, 0]], "k.", ms=3, label="admissible (clear, cords within tolerance)")
    fix = search.smallest_fix()
    if fix is not None:
        gap, fraction, margin = fix
        ax.plot(fraction, gap * 1000, "w*", ms=14, mec="k",
                label=f"smallest fix: gap {gap * 1000:.0f} mm, {fraction:.2f}, margin {margin * 1000:.1f} mm")
    if current is not None:
        ax.plot(current[1], current[0] * 1000, "ms", ms=9, mec="k", label="configured geometry")
    ax.plot([], [], "k-", label="margin = 0 (black)")
    ax.plot([], [], "b--", label="cord tolerance / deployment envelope limit (blue)")
    squares = ",".join(str(s) for s in search.groups[search.hairpin_set - 1])
    ax.set_xlabel(f"fold location of hairpin set {search.hairpin_set} (squares {squares}): 0 = centre, 1 = L2 tip")
    ax.set_ylabel("gap between neighbouring squares [mm]")
    scheme = "|".join(",".join(str(s) for s in g) for g in search.groups)
    ax.set_title(f"Scheme {scheme}: where set {search.hairpin_set}'s hairpins clear the flanges\n"
                 + _GUESS.format(w=w), fontsize=8)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def clearance_chart(cases: dict[str, SequenceClearance], path: Path) -> None:
    """Flange margin of every pair of squares along the sequence, one panel per case."""
    fig, axes = plt.subplots(1, len(cases), figsize=(5.5 * len(cases), 4), sharey=True, squeeze=False)
    for ax, (label, clearance) in zip(axes[0], cases.items()):
        for p, (i, j) in enumerate(clearance.pairs):
            ax.plot(clearance.progress, clearance.margin[:, p] * 1000, f"C{p}", label=f"squares {i} and {j}")
        ax.axhline(0.0, color="k", lw=1, ls="--", label="margin 0 (distance = flange width)")
        for step in range(1, int(np.ceil(clearance.progress.max()))):
            ax.axvline(step, color="grey", lw=0.5)
        at, pair = clearance.worst()
        ax.set_title(f"{label}\nleast {clearance.least * 1000:.1f} mm (squares {pair[0]}, {pair[1]} at {at:.2f})",
                     fontsize=8)
        ax.set_xlabel("release step + progress within the step [-]")
        ax.grid(alpha=0.3)
        ax.set_ylim(-1.5 * clearance.flange_width_m * 1000, 100)
    axes[0, 0].set_ylabel("distance less flange width [mm] (clipped at 100)")
    axes[0, -1].legend(fontsize=7)
    fig.suptitle("Non-penetration along the sequence: " + _GUESS.format(w=next(iter(cases.values())).flange_width_m * 1000),
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_search_charts(module: Module, search: PlacementSearch, limits: PlanningLimits, outdir: Path) -> list[Path]:
    """The search chart and the margin along the sequence, configured and at the smallest fix."""
    outdir.mkdir(parents=True, exist_ok=True)
    held = search.groups[search.hairpin_set - 1]
    current = (float(gap_of(module).min()), fold_fraction(module.squares[held[0] - 1]))
    placement_chart(search, outdir / "placement_search.png", current)
    scheme = scheme_from_groups(search.groups)
    cases = {"configured geometry": sequence_clearance(module, scheme, limits.flange_width_m)}
    fix = search.smallest_fix()
    if fix is not None:
        fixed = with_set_fold(with_gap(module, fix[0]), held, fix[1])
        cases[f"gap {fix[0] * 1000:.0f} mm, set {search.hairpin_set} at {fix[1]:.2f}"] = \
            sequence_clearance(fixed, scheme, limits.flange_width_m)
    clearance_chart(cases, outdir / "clearance_along_sequence.png")
    return [outdir / "placement_search.png", outdir / "clearance_along_sequence.png"]
