"""Reproductions of the paper's kinematic charts (Figs. 6, 8, 10, 11b, 11c, 12) from the model."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..kinematics import strip as ks
from ..kinematics.analysis import (attachment_trace, joint_excess, max_height_ratio,
                                   scheme_points, with_fold_location)
from ..kinematics.structure_file import parse_scheme
from ..kinematics.module import Module, module_state
from .structure3d import draw_module

SQUARE_COLORS = ("gold", "mediumseagreen", "royalblue", "orchid", "salmon")
FOLD_FRACTIONS = (0.25, 0.5, 0.9)


def _outer_strip(module: Module, inner_fraction: float, outer_fraction: float) -> ks.StripGeometry:
    sq = module.squares[-1]
    half = (sq.L1 - 2 * sq.b) / 2
    return ks.StripGeometry(sq.L1, sq.b, inner_fraction * half, outer_fraction * half)


def fig06_partial(module: Module, path: Path) -> None:
    """Fold angles while the inner fold opens and the outer one is held (partial deployment)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    theta = np.linspace(np.pi / 4, np.pi / 2, 200)
    for style, (f1, f2) in zip(("-", "--", ":"), ((0.1, 0.5), (0.3, 0.7), (0.5, 0.9))):
        geom = _outer_strip(module, f1, f2)
        st = ks.partial_from_theta(geom, theta)
        label = f"d1={geom.d1:.2f} m, d2={geom.d2:.2f} m"
        ax.plot(st.size, np.degrees(st.inner_fold), "C0" + style, label=f"α (B'E', released), {label}")
        ax.plot(st.size, np.degrees(st.outer_fold), "C1" + style, label=f"β (BE, held), {label}")
    ax.set_xlabel("normalized deployed size d/d_f [-]")
    ax.set_ylabel("interior fold angle [deg]")
    ax.set_title(f"Partial deployment, outer square (L1={geom.L1:g} m, b={geom.b:g} m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig08_full(module: Module, path: Path) -> None:
    """Fold angle and strip rotation during full deployment, for three fold locations."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    phi = np.linspace(0, np.pi / 2, 200)
    for style, f in zip(("-", "--", ":"), FOLD_FRACTIONS):
        geom = _outer_strip(module, 0.0, f)
        st = ks.full_from_phi(geom, phi)
        label = f"d2 = {geom.d2:.2f} m ({f:g} of L2/2)"
        ax1.plot(st.size, np.degrees(st.outer_fold), "C0" + style, label=f"fold BE, {label}")
        ax1.plot(st.size, np.degrees(st.phi), "C3" + style, label=f"rotation φ, {label}")
        ax2.plot(np.degrees(st.phi), np.degrees(st.outer_fold), "C2" + style, lw=3 - style.count("-"), label=label)
    ax1.set_xlabel("normalized deployed size d/d_f [-]")
    ax1.set_ylabel("angle [deg]")
    ax1.set_title("Full deployment vs size")
    ax1.legend(fontsize=6)
    ax2.set_xlabel("strip rotation φ [deg]")
    ax2.set_ylabel("interior fold angle BE [deg]")
    ax2.set_title("Fold angle vs φ (same for every fold location)", fontsize=10)
    ax2.legend(fontsize=6)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig10_attachment(module: Module, path: Path, heights=(0.0, 0.25, 0.5, 0.75, 1.0)) -> None:
    """OD against its cord for the one-square-at-a-time scheme and the 2-step scheme."""
    b = module.folded_height
    one_at_a_time = parse_scheme("|".join(str(k) for k in range(1, module.n + 1)))
    two_step = parse_scheme("1|" + ",".join(str(k) for k in range(2, module.n + 1)))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, scheme, title in ((axes[0], one_at_a_time, f"{module.n}-step: one square at a time"),
                              (axes[1], two_step, "2-step: square 1, then the others together")):
        for i, h in enumerate(heights):
            trace = attachment_trace(replace(module, attachment_height=h * b), scheme)
            ax.plot(trace.progress, (trace.od - trace.cord) * 1000, f"C{i}", label=f"O at h/b = {h:g}")
        ax.axhline(0.0, color="k", lw=1, ls="--", label="cord length (OD = cord)")
        for step in range(1, len(scheme)):
            ax.axvline(step, color="grey", lw=0.5)
        ax.set_xlabel("release step + progress within the step [-]")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("OD − cord length [mm]  (> 0: cord overstretched)")
    axes[1].legend(fontsize=7)
    fig.suptitle("Distance from the attachment point O to the innermost point D", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig11b_height(module: Module, scheme, path: Path) -> None:
    """Maximum deployment envelope height during unfolding against fold location."""
    fractions = np.linspace(0.0, 1.0, 41)
    ratios = [max_height_ratio(with_fold_location(module, f), scheme, samples=101) for f in fractions]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(fractions, ratios, "C0-", label="maximum height h / b during unfolding")
    ax.axhline(1.0, color="k", ls="--", lw=1, label="folded height (h / b = 1)")
    ax.set_xlabel("fold location (0 = strip centre, 1 = tip of shorter longeron) [-]")
    ax.set_ylabel("h / b [-]")
    ax.set_title(f"{module.n}-square module, scheme {_scheme_text(scheme)}")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig11c_joints(module: Module, scheme, path: Path) -> None:
    """Maximum connector distance minus cord length, over fold location and joint spacing."""
    b = min(sq.b for sq in module.squares)
    max_spacing = np.sqrt(2) * b
    fractions = np.linspace(0.0, 1.0, 21)
    spacings = np.linspace(0.05, 0.95, 19)
    excess = np.array([[joint_excess(with_fold_location(module, f, s * max_spacing), scheme, samples=61) / b
                        for f in fractions] for s in spacings])
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    mesh = ax.pcolormesh(fractions, spacings, excess, shading="auto", cmap="viridis")
    contour = ax.contour(fractions, spacings, excess, levels=[0.0], colors="w", linewidths=1.5)
    ax.clabel(contour, fmt="j_d = cord", fontsize=7)
    fig.colorbar(mesh, ax=ax, label="(max j_d − cord length) / b [-]")
    ax.set_xlabel("fold location (0 = strip centre, 1 = tip of shorter longeron) [-]")
    ax.set_ylabel("joint spacing j_s / max j_s [-]")
    ax.set_title(f"Connector distance vs cord, scheme {_scheme_text(scheme)}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig12_snapshots(module: Module, scheme, path: Path) -> None:
    """3-D snapshots along the scheme, three per release step, as the paper's Fig. 12."""
    shots = [(step, tau) for step in range(len(scheme)) for tau in (0.0, 0.5, 1.0)]
    cols = 3
    rows = len(scheme)
    fig = plt.figure(figsize=(4 * cols, 3.4 * rows))
    limit = max(sq.L1 for sq in module.squares) / np.sqrt(2) * 1.02
    for i, (step, tau) in enumerate(shots):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        pts = module_state(module, scheme, step, tau).points
        draw_module(ax, pts, SQUARE_COLORS, limit)
        ax.view_init(elev=28, azim=-60)
        released = ",".join(str(s) for s in sorted(scheme[step].squares))
        ax.set_title(f"({chr(97 + i)}) step {step + 1}: squares {released}, progress {tau:.0%}", fontsize=8)
    handles = [plt.Rectangle((0, 0), 1, 1, color=SQUARE_COLORS[k]) for k in range(module.n)]
    fig.legend(handles, [f"square {k + 1}" for k in range(module.n)], loc="lower center", ncol=module.n)
    fig.suptitle(f"Kinematic deployment sequence, scheme {_scheme_text(scheme)}")
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _scheme_text(scheme) -> str:
    return "|".join(",".join(str(s) for s in sorted(step.squares)) for step in scheme)


def write_all(module: Module, scheme, outdir: Path) -> list[Path]:
    """Write every figure into outdir; returns the paths."""
    outdir.mkdir(parents=True, exist_ok=True)
    jobs = (("fig06_partial_fold_angles.png", lambda p: fig06_partial(module, p)),
            ("fig08_full_fold_angle.png", lambda p: fig08_full(module, p)),
            ("fig10_attachment_distance.png", lambda p: fig10_attachment(module, p)),
            ("fig11b_max_height.png", lambda p: fig11b_height(module, scheme, p)),
            ("fig11c_joint_distance.png", lambda p: fig11c_joints(module, scheme, p)),
            ("fig12_module_snapshots.png", lambda p: fig12_snapshots(module, scheme, p)))
    paths = []
    for name, job in jobs:
        job(outdir / name)
        paths.append(outdir / name)
    return paths


__all__ = ["write_all", "scheme_points"]
