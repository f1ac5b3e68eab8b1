"""Charts of the planner's search (clearance margin against batten moment as one hairpin set moves
outward) and of the clearance margin along a release sequence."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..kinematics.clearance import SequenceClearance, sequence_clearance
from ..kinematics.module import Module, scheme_from_groups
from ..planning.placement import PlacementSearch, with_set_fold

_NOMINAL = ("flange reach c = {c:.1f} mm each (TRAC chord), nominal section; margins < 0 interfere, "
            "bottoming out at -2c")


ZOOM_BEYOND_TIP = 0.03
"""The right panel shows the fold locations up to this far beyond the L2 tip, where the trade is."""


def placement_chart(search: PlacementSearch, path: Path) -> None:
    """Least clearance margin over the sequence and the moved square's batten moment ratio against
    its fold location, with the allowed ratio and the relocation the search picks: the whole
    sweep on the left, the region around the L2 tip on the right."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [3, 2]})
    f = search.fractions
    relocation = search.relocation()
    for ax, zoom in zip(axes, (False, True)):
        ax.plot(f, search.margin_m * 1000, "C0-", lw=2, label="least clearance margin over the sequence")
        ax.axhline(0.0, color="C0", lw=0.8, ls="--")
        ax.set_ylabel("clearance margin [mm]", color="C0")
        twin = ax.twinx()
        twin.plot(f, search.set_ratio, "C3-", lw=2, label="batten moment / longeron peak fold moment")
        twin.axhline(search.allowed_ratio, color="C3", ls="--", lw=1,
                     label=f"allowed (1 / safety factor = {search.allowed_ratio:.2f})")
        twin.set_ylabel("batten moment / peak fold moment [-]", color="C3")
        ax.axvline(1.0, color="grey", lw=0.8)
        ax.axvline(search.configured_fraction, color="m", lw=1.2, ls=":", label="configured placement")
        if relocation["fraction"] is not None:
            marker = "g*" if relocation["acceptable"] else "kx"
            ax.plot(relocation["fraction"], relocation["margin_m"] * 1000, marker, ms=14,
                    label=f"search: {relocation['fraction']:.4f} "
                          f"({'acceptable' if relocation['acceptable'] else 'not acceptable'})")
        blocked = ~search.others_ok
        if blocked.any():
            ax.plot(f[blocked], search.margin_m[blocked] * 1000, "k.", ms=3, label="cords or envelope fail")
        if zoom:
            ax.set_xlim(search.configured_fraction - 0.002, 1.0 + ZOOM_BEYOND_TIP)
            ax.set_title("around the L2 tip", fontsize=9)
        else:
            handles = ax.get_legend_handles_labels(), twin.get_legend_handles_labels()
            scheme = "|".join(",".join(str(s) for s in g) for g in search.groups)
            ax.set_title(f"Scheme {scheme}: clearance bought with batten moment as set {search.hairpin_set} moves out",
                         fontsize=9)
        ax.set_xlabel(f"fold location of set {search.hairpin_set} on square {search.moved_square} "
                      "(of L2/2; > 1 crosses the batten)")
        ax.grid(alpha=0.3)
    fig.legend(handles[0][0] + handles[1][0], handles[0][1] + handles[1][1], fontsize=8, loc="lower center", ncol=3)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


CLEARANCE_TOP_MM = 60.0
"""The clearance chart's top: the margins that matter are the small ones."""


def clearance_chart(cases: dict[str, SequenceClearance], path: Path) -> None:
    """Clearance margin of every pair of squares along the sequence, one panel per case."""
    fig, axes = plt.subplots(1, len(cases), figsize=(5.5 * len(cases), 4), sharey=True, squeeze=False)
    reach = next(iter(cases.values())).reach_m
    for ax, (label, clearance) in zip(axes[0], cases.items()):
        for p, (i, j) in enumerate(clearance.pairs):
            above = " (above the top throughout)" if np.min(clearance.margin[:, p]) * 1000 > CLEARANCE_TOP_MM else ""
            ax.plot(clearance.progress, clearance.margin[:, p] * 1000, f"C{p}", label=f"squares {i} and {j}{above}")
        ax.axhline(0.0, color="k", lw=1, ls="--", label="margin 0: flanges touch")
        for step in range(1, int(np.ceil(clearance.progress.max()))):
            ax.axvline(step, color="grey", lw=0.5)
        at, pair = clearance.worst()
        ax.set_title(f"{label}\nleast {clearance.least * 1000:.1f} mm (squares {pair[0]}, {pair[1]} at {at:.2f})",
                     fontsize=8)
        ax.set_xlabel("release step + progress within the step [-]")
        ax.grid(alpha=0.3)
        ax.set_ylim(-2.2 * reach * 1000, CLEARANCE_TOP_MM)
    axes[0, 0].set_ylabel(f"clearance margin [mm] (clipped at {CLEARANCE_TOP_MM:g})")
    axes[0, -1].legend(fontsize=7)
    fig.suptitle("Non-penetration along the sequence: " + _NOMINAL.format(c=reach * 1000), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_search_charts(module: Module, search: PlacementSearch, outdir: Path) -> list[Path]:
    """The search chart and the margin along the sequence, configured and at the search's relocation."""
    outdir.mkdir(parents=True, exist_ok=True)
    placement_chart(search, outdir / "placement_search.png")
    scheme = scheme_from_groups(search.groups)
    cases = {"configured placement": sequence_clearance(module, scheme)}
    relocation = search.relocation()
    if relocation["fraction"] is not None:
        moved = with_set_fold(module, [search.moved_square], relocation["fraction"])
        cases[f"square {search.moved_square}'s hairpins at {relocation['fraction']:.3f}"] = sequence_clearance(moved, scheme)
    clearance_chart(cases, outdir / "clearance_along_sequence.png")
    return [outdir / "placement_search.png", outdir / "clearance_along_sequence.png"]
