"""Reproductions of the paper's kinematic charts (Figs. 6, 8, 10, 11b, 11c, 12) from the model."""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..kinematics import strip as ks
from ..kinematics.analysis import (attachment_trace, joint_excess, max_height_ratio,
                                   scheme_points, with_fold_location)
from ..kinematics.structure_file import parse_scheme
from ..kinematics.module import Module, ModuleState, module_from_progress, release_progress
from ..model.structure import FOLDED, PARTIAL
from .structure3d import ARMS, arm_halves, draw_fold_lines, draw_module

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


PACKAGED_LAYER_PITCH_M = 0.025
"""Drawing only: distance between the packaged star's layers normal to the diagonal plane. The
zero-thickness model puts every square's arm on that plane; the real stack is as thick as the
shells' finite width (TRAC flanges, nominal 10 mm each) makes it, which the model does not size."""

FLAT_TOLERANCE_RAD = 1e-9
"""An inner fold within this of 180 deg is drawn as open."""


def packaged_module(module: Module) -> Module:
    """The module as packaged: each square without an inner fold gets one at its strip centre
    (d1 = 0, the paper's Fig. 3 merged fold), closed in the star and opened by the uncoil."""
    return replace(module, squares=tuple(sq if sq.has_inner_fold else replace(sq, d_inner=0.0)
                                         for sq in module.squares))


def uncoil_state(module: Module, progress) -> ModuleState:
    """The module while the coil pays the arms out: every centre fold opens together (partial phase,
    paced by the coil) from the packaged star (progress 0) to the hairpin-held star (1), where the
    release steps start. A square whose configured inner fold a hairpin holds does not move."""
    progress = np.asarray(progress, dtype=float)
    opens = np.array([not sq.has_inner_fold for sq in module.squares], dtype=float)
    partial = progress[..., None] * opens
    return module_from_progress(packaged_module(module), partial, np.zeros_like(partial))


def layered(points: np.ndarray, pitch: float) -> np.ndarray:
    """Module points (..., N, 8, 3) with square k (1-based) moved outward along its strip normal
    (+x of the half-strip frame) so that its arm lies (k - 1/2) pitch from the diagonal plane: the
    arms' stack, innermost square next to the plane, as the pleat orders it. For drawing only."""
    shift = np.sqrt(2) * pitch * (np.arange(points.shape[-3]) + 0.5)
    moved = np.array(points, dtype=float)
    moved[..., 0] += shift[:, None]
    return moved


@dataclass(frozen=True)
class Snapshot:
    """One panel of Fig. 12: caption, the module's half-strip points as drawn (N x 8 x 3), the
    squares (0-based) whose outer fold a hairpin holds and those whose inner fold is still closed."""

    caption: str
    points: np.ndarray
    held: tuple[int, ...]
    closed: tuple[int, ...]


def _snapshot(caption: str, state: ModuleState, points: np.ndarray | None = None) -> Snapshot:
    return Snapshot(caption, state.points if points is None else points,
                    tuple(int(k) for k in np.flatnonzero(np.isin(state.phases, (FOLDED, PARTIAL)))),
                    tuple(int(k) for k in np.flatnonzero(state.inner_fold < np.pi - FLAT_TOLERANCE_RAD)))


PACKAGED_PANEL, HAIRPIN_HELD_PANEL = 0, 2
"""Indices in fig12_panels of the packaged star (as drawn) and of the star the releases start from."""


@dataclass(frozen=True)
class ReleaseFrames:
    """What Fig. 12 draws of each release: its released squares' progress (ascending) half way
    (their mean progress 1/2) and at its end, and the level they come from."""

    half_way: tuple[np.ndarray, ...]
    end: tuple[np.ndarray, ...]
    level: str

    @classmethod
    def nominal(cls, scheme) -> "ReleaseFrames":
        """The kinematic path: every released square of a release at one progress."""
        return cls(tuple(np.full(len(step.squares), 0.5) for step in scheme),
                   tuple(np.ones(len(step.squares)) for step in scheme), "nominal-path")


def _progress_text(progress: np.ndarray) -> str:
    return "/".join(f"{p:.2f}" for p in progress)


def fig12_panels(module: Module, scheme, frames: ReleaseFrames | None = None) -> list[Snapshot]:
    """The packaged star, the uncoil that opens the centre folds, the hairpin-held star, then each
    release step half way and at its end (`frames`: the squares' progress there; default the
    kinematic path)."""
    frames = frames or ReleaseFrames.nominal(scheme)
    packaged, half_way = uncoil_state(module, 0.0), uncoil_state(module, 0.5)
    panels = [_snapshot(f"packaged star (squares drawn {PACKAGED_LAYER_PITCH_M * 1000:g} mm apart)\n"
                        "arms on the diagonals, centre folds closed", packaged,
                        layered(packaged.points, PACKAGED_LAYER_PITCH_M)),
              _snapshot(f"uncoil half way: centre folds\nopening ({np.degrees(half_way.inner_fold.min()):.1f} deg)",
                        half_way),
              _snapshot("hairpin-held star:\nend of uncoil, centre folds flat", uncoil_state(module, 1.0))]
    for step, release in enumerate(scheme):
        squares = ("squares " if len(release.squares) > 1 else "square ") + ",".join(map(str, sorted(release.squares)))
        last = step == len(scheme) - 1
        for progress, what in ((frames.half_way[step], "half way"), (frames.end[step], "flat" if last else "done")):
            state = module_from_progress(module, *release_progress(module, scheme, step, progress))
            panels.append(_snapshot(f"release {step + 1} (hairpin set {step + 1}):\n{squares} {what} "
                                    f"(p {_progress_text(progress)})", state))
    return panels


def fig12_snapshots(module: Module, scheme, path: Path, frames: ReleaseFrames | None = None) -> None:
    """3-D snapshots from the packaged star through every release, as the paper's Figs. 1 C and 12."""
    frames = frames or ReleaseFrames.nominal(scheme)
    panels = fig12_panels(module, scheme, frames)
    cols = 4
    rows = -(-(len(panels) + 1) // cols)  # and the plan view
    fig = plt.figure(figsize=(3.6 * cols, 3.6 * rows + 0.8))
    limit = max(sq.L1 for sq in module.squares) / np.sqrt(2) * 1.02
    for i, panel in enumerate(panels):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        draw_module(ax, panel.points, SQUARE_COLORS, limit)
        draw_fold_lines(ax, panel.points, panel.held, ("B", "E"), color="red", lw=1.6)
        draw_fold_lines(ax, panel.points, panel.closed, ("B'", "E'"), color="k", ls="--", lw=1.0)
        ax.view_init(elev=28, azim=-60)
        ax.set_box_aspect((2, 2, 1), zoom=1.2)
        ax.set_title(f"({chr(97 + i)}) {panel.caption}", fontsize=8)
    _plan_view(fig.add_subplot(rows, cols, len(panels) + 1), len(panels), panels[PACKAGED_PANEL].points,
               panels[HAIRPIN_HELD_PANEL].points, limit)
    handles = [plt.Rectangle((0, 0), 1, 1, color=SQUARE_COLORS[k]) for k in range(module.n)]
    handles += [plt.Line2D([], [], color="red", lw=1.6), plt.Line2D([], [], color="k", ls="--", lw=1.0)]
    labels = [f"square {k + 1}" for k in range(module.n)] + ["hairpin (held fold BE)", "closed inner fold B'E'"]
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)
    fig.suptitle(f"Deployment sequence from the packaged star, scheme {_scheme_text(scheme)}: "
                 f"(a)-(c) the coil pays the arms out and every strip's centre fold opens "
                 f"({ks.STAR_FOLD_DEG:g} -> {ks.FLAT_FOLD_DEG:g} deg), then the hairpin sets release\n"
                 f"releases at level {frames.level}, half way = the released squares' mean fold progress 1/2 "
                 "(p: each one's)", fontsize=9)
    fig.text(0.5, 0.045, "(a) The zero-thickness model puts every square's arm on the diagonal plane; they are "
             f"drawn {PACKAGED_LAYER_PITCH_M * 1000:g} mm apart for visibility (the real stack's thickness is "
             "the shells' finite width). Arms drawn straight: the coil itself is not modelled.",
             ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95), w_pad=3.0, h_pad=2.5)
    fig.savefig(path, dpi=110)
    plt.close(fig)


_L1_LONGERON = [ks.POINT_NAMES.index(n) for n in ("A", "B'", "B", "C")]


def star_footprint(module_points: np.ndarray) -> tuple[float, float]:
    """(largest distance from the nearest diagonal, largest distance from the central axis) in m,
    over every arm and mirror half of a module state (N x 8 x 3): how compact a star is."""
    xy = np.array([half[:, :2] for square in module_points for arm in range(ARMS)
                   for half in arm_halves(square, arm)]).reshape(-1, 2)
    off_diagonal = np.minimum(abs(xy[:, 0] - xy[:, 1]), abs(xy[:, 0] + xy[:, 1])) / np.sqrt(2)
    return float(off_diagonal.max()), float(np.hypot(xy[:, 0], xy[:, 1]).max())


def _plan_view(ax, index: int, packaged: np.ndarray, held: np.ndarray, limit: float) -> None:
    """Top view of the packaged star (as drawn) over the hairpin-held star, with a zoom on one arm."""
    zoom = ax.inset_axes((0.67, 0.335, 0.32, 0.33))
    for target in (ax, zoom):
        for k in range(packaged.shape[0]):
            for arm in range(ARMS):
                for half in arm_halves(held[k], arm):
                    target.plot(*half[_L1_LONGERON, :2].T, color="0.75", lw=0.8)
                for half in arm_halves(packaged[k], arm):
                    target.plot(*half[_L1_LONGERON, :2].T, color=SQUARE_COLORS[k], lw=1.4)
        target.set_aspect("equal")
    ax.set_xlim(-limit, limit)
    ax.set_ylim(-limit, limit)
    centre, half_size = 0.14 * limit, 0.07 * limit
    zoom.set_xlim(centre - half_size, centre + half_size)
    zoom.set_ylim(centre - half_size, centre + half_size)
    zoom.set_xticks([])
    zoom.set_yticks([])
    ax.indicate_inset_zoom(zoom, edgecolor="k")
    lines = [f"{name}: ≤ {off * 1000:.1f} mm off diagonals, r ≤ {radius:.2f} m"
             for name, (off, radius) in (("(a) drawn", star_footprint(packaged)), ("(c)", star_footprint(held)))]
    ax.text(0.02, 0.98, "\n".join(lines), transform=ax.transAxes, va="top", fontsize=6)
    ax.set_xlabel("x [m]", fontsize=7)
    ax.set_ylabel("y [m]", fontsize=7)
    ax.yaxis.set_label_position("right")  # clear of the 3-D neighbour's z label
    ax.yaxis.tick_right()
    ax.tick_params(labelsize=6)
    ax.set_title(f"({chr(97 + index)}) plan view, L1 longerons: packaged star (a)\n"
                 "as drawn in colour, hairpin-held star (c) in grey", fontsize=8)


def _scheme_text(scheme) -> str:
    return "|".join(",".join(str(s) for s in sorted(step.squares)) for step in scheme)


def write_all(module: Module, scheme, outdir: Path, frames: ReleaseFrames | None = None) -> list[Path]:
    """Write every figure into outdir (`frames`: Fig. 12's releases, default the kinematic path); returns the paths."""
    outdir.mkdir(parents=True, exist_ok=True)
    jobs = (("fig06_partial_fold_angles.png", lambda p: fig06_partial(module, p)),
            ("fig08_full_fold_angle.png", lambda p: fig08_full(module, p)),
            ("fig10_attachment_distance.png", lambda p: fig10_attachment(module, p)),
            ("fig11b_max_height.png", lambda p: fig11b_height(module, scheme, p)),
            ("fig11c_joint_distance.png", lambda p: fig11c_joints(module, scheme, p)),
            ("fig12_module_snapshots.png", lambda p: fig12_snapshots(module, scheme, p, frames)))
    paths = []
    for name, job in jobs:
        job(outdir / name)
        paths.append(outdir / name)
    return paths


__all__ = ["ReleaseFrames", "fig12_panels", "packaged_module", "scheme_points", "star_footprint", "uncoil_state",
           "write_all"]
