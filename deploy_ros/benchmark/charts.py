"""PNG charts of the bench: speed against accuracy, the stability map, the release histories."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..dynamics.integrate import LATCH_TIME_TOLERANCE_S
from ..kinematics.methods import DEFAULT_METHOD, FAILURE_ERROR_M
from .speed_accuracy import MethodRecord
from .stability import DynamicsSweep, KinematicMap

ERROR_FLOOR_M = 1e-17
"""Errors below this (exact results) are drawn at it on log axes."""
TARGET_NS, TARGET_ERROR_M = 200.0, 1e-12


def _family_style(name: str) -> tuple[str, str]:
    """(marker, colour) by method family, so related methods read as a group."""
    for prefix, style in (("closed-form", ("o", "C0")), ("newton", ("s", "C1")), ("scipy", ("D", "C2")),
                          ("table-phi", ("^", "C4")), ("table-size", ("v", "C5")), ("paper", ("*", "C3")),
                          ("explicit-rk45", ("o", "C0")), ("implicit", ("s", "C1")), ("explicit-rk4", ("^", "C4"))):
        if name.startswith(prefix):
            return style
    return "x", "k"


def speed_accuracy_chart(records: list[MethodRecord], baseline: MethodRecord, path: Path) -> Path:
    """Log-log ns per configuration against max error, kinematics and dynamics side by side.
    Filled markers: vectorized time; open markers joined to them: per scalar call. A red ring
    marks a method with failures."""
    fig, axes = plt.subplots(1, 2, figsize=(15, 8.5), layout="constrained", width_ratios=(1.4, 1))
    panels = (("kinematics", [*records, baseline], "Kinematics: one half-strip configuration at a given phi or d/d_f",
               "time per configuration [ns] (filled: vectorized batch, open: per scalar call)"),
              ("dynamics", records, "Dynamics: configurations at 200 Hz through each release (flight);\n"
               "a release fails when its latch time is off by > 1 ms",
               "time per configuration [ns] (integration + configurations, amortized)"))
    for ax, (kind, rows, title, xlabel) in zip(axes, panels):
        for index, row in enumerate(r for r in rows if r.kind == kind):
            marker, colour = _family_style(row.name)
            error = max(row.max_error_m if row.max_error_m is not None else np.nan, ERROR_FLOOR_M)
            label = f"{row.name} ({row.failures}/{row.inputs} failed)" if row.failures else row.name
            ax.scatter(row.ns_per_config, error, marker=marker, color=colour, s=70, label=label, zorder=3)
            if row.ns_per_call != row.ns_per_config:
                ax.plot([row.ns_per_config, row.ns_per_call], [error, error], color=colour, linewidth=0.6, alpha=0.6)
                ax.scatter(row.ns_per_call, error, marker=marker, facecolors="none", edgecolors=colour, s=45)
            if row.failures:
                ax.scatter(row.ns_per_config, error, marker="o", s=260, facecolors="none", edgecolors="red")
            ax.annotate(row.name, (row.ns_per_config, error), textcoords="offset points",
                        xytext=(7, 5 - 9 * (index % 3)), fontsize=6.5)
        if kind == "kinematics":
            ax.fill_between([1, TARGET_NS], ERROR_FLOOR_M, TARGET_ERROR_M, color="green", alpha=0.08,
                            label=f"target: <= {TARGET_NS:g} ns and <= {TARGET_ERROR_M:g} m")
            ax.axhline(FAILURE_ERROR_M, color="red", linestyle=":", linewidth=1,
                       label=f"a configuration off by > {FAILURE_ERROR_M:g} m fails")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("max key-point error vs reference [m]")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, frameon=False)
    fig.suptitle(f"Speed against accuracy. Default: {DEFAULT_METHOD}; baseline: per-point fsolve on the paper's "
                 "equations (red ring: some inputs failed). Reference: mpmath (kinematics), DOP853 rtol 1e-12 "
                 "(dynamics)", fontsize=10)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


ZERO_AT = -17.0
"""x position (log10 phi) where phi = 0 is drawn on the stability map."""


def _dynamics_panel(ax, sweeps: list[DynamicsSweep], xlabel: str, title: str) -> None:
    for sweep, colour in zip(sweeps, ("C4", "C0", "C1")):
        ax.loglog(sweep.parameter, np.maximum(sweep.latch_error_s, 1e-12), "o-", color=colour, label=sweep.label)
        ax.plot(sweep.parameter[sweep.failed], np.minimum(sweep.latch_error_s[sweep.failed], 1.0), "x", color="red",
                markersize=10)
    sweep = sweeps[0]
    if sweep.zone.any():
        start = sweep.parameter[~sweep.zone].max() if (~sweep.zone).any() else sweep.parameter.min()
        ax.axvspan(start, sweep.parameter[sweep.zone].max(), hatch="////", fill=False, linewidth=0,
                   label="declared failure zone")
    ax.axhline(LATCH_TIME_TOLERANCE_S, color="red", linestyle=":", label="latch-time tolerance 1 ms (red x: failed)")
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel("worst latch-time error [s]", fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=6.5)


def stability_chart(kinematic: KinematicMap, dynamics: list[DynamicsSweep], path: Path) -> Path:
    """One panel per kinematics method over (log10 phi, fold location): colour = log10 error,
    red x = failure, hatching = declared failure zone; then the dynamics sweeps."""
    count = len(kinematic.methods) + 2
    columns = 4
    rows = -(-count // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.4 * columns, 3.4 * rows), layout="constrained")
    axes = axes.ravel()
    x = np.where(kinematic.phi > 0, np.log10(np.maximum(kinematic.phi, 1e-300)), ZERO_AT)
    x = np.maximum(x, np.where(kinematic.phi > 0, ZERO_AT + 1.0, ZERO_AT))
    y = np.arange(kinematic.fractions.size)
    image = None
    for k, (ax, name) in enumerate(zip(axes, kinematic.methods)):
        error = np.log10(np.clip(kinematic.error[k], ERROR_FLOOR_M, 1.0))
        image = ax.pcolormesh(x, y, error, shading="nearest", cmap="viridis", vmin=-17, vmax=0)
        if kinematic.zone[k].any():
            ax.contourf(x, y, kinematic.zone[k].astype(float), levels=[0.5, 1.5], colors="none", hatches=["////"])
        failed_y, failed_x = np.nonzero(kinematic.failed[k])
        ax.plot(x[failed_x], y[failed_y], "x", color="red", markersize=3.5)
        ax.set_title(f"{name}: {int(kinematic.failed[k].sum())}/{kinematic.failed[k].size} failed", fontsize=9)
        ax.set_yticks(y, [f"{f:g}" for f in kinematic.fractions], fontsize=6)
        ax.set_xticks([ZERO_AT, -15, -10, -5, 0], ["0", "1e-15", "1e-10", "1e-5", "1"], fontsize=7)
        ax.set_xlabel("strip rotation phi [rad] (0 = flat latch)", fontsize=7)
        ax.set_ylabel("fold location [-] (0 centre, 1 L2 tip)", fontsize=7)
    fixed, *adaptive = dynamics
    _dynamics_panel(axes[len(kinematic.methods)], [fixed], "fixed time step dt [s]",
                    "Dynamics: fixed step, latch noticed at a step end")
    _dynamics_panel(axes[len(kinematic.methods) + 1], adaptive, "relative tolerance rtol [-]",
                    "Dynamics: adaptive, latch located as an event")
    for ax in axes[count:]:
        ax.set_visible(False)
    fig.colorbar(image, ax=axes[:len(kinematic.methods)].tolist(), label="log10 max key-point error [m]",
                 shrink=0.5, location="right")
    fig.suptitle("Stability map: where each method fails. Red x: flagged, non-finite or error > 1 um; hatched: "
                 "the method's declared failure zone, where the predictor falls back to the closed form", fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def release_chart(histories: dict[str, list], path: Path) -> Path:
    """Fold progress and released-fold rotation rate against time for every release step;
    `histories` maps an environment's label to (history, model) per step."""
    fig, (ax_p, ax_v) = plt.subplots(1, 2, figsize=(12, 4.5))
    latched = [h.time_to_latch_s for rows in histories.values() for h, _ in rows if h.latched]
    for (condition, rows), style in zip(histories.items(), ("-", "--", ":")):
        for step, (history, model) in enumerate(rows):
            outcome = f"latched at {history.time_to_latch_s:.3f} s" if history.latched else "stalled"
            label = f"step {step + 1} (squares {','.join(map(str, model.squares))}), {condition}: {outcome}"
            rate = [model.fold_rate(min(p, 1.0), v)
                    for p, v in zip(history.p, history.p_dot)]
            ax_p.plot(history.t, history.p, style, color=f"C{step}", label=label)
            ax_v.plot(history.t, rate, style, color=f"C{step}", label=label)
    ax_p.set_xlabel("time since release [s]")
    ax_p.set_ylabel("fold progress p [-] (1 = latched flat)")
    ax_v.set_xlabel("time since release [s]")
    ax_v.set_ylabel("released-fold rotation rate [rad/s]")
    for ax in (ax_p, ax_v):
        ax.set_xlim(0, 1.5 * max(latched, default=1.0))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("One-DOF release dynamics, nominal prototype properties: flight (solid), ground test with the "
                 "retractor (dashed) and without it (dotted)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def retractor_chart(sweep: list[dict], environment: str, path: Path) -> Path:
    """The last release's latch per square and the pull's worst moment ratios against the
    retractor's star tension; the ratio 1 above which the path is invalid dashed."""
    fig, (ax_t, ax_r) = plt.subplots(1, 2, figsize=(12, 4.5))
    tension = [row["tension_star_n"] for row in sweep]
    for column, square in enumerate(sweep[0]["squares"]):
        ax_t.plot(tension, [row["latch_s"][column] for row in sweep], "o-", color=f"C{column}",
                  label=f"square {square} latch")
        ax_r.plot(tension, [row["fold_moment_ratio"][column] for row in sweep], "o-", color=f"C{column}",
                  label=f"square {square}: moment across its fold, not about its axis")
        ax_r.plot(tension, [row["batten_moment_ratio"][column] for row in sweep], "s--", color=f"C{column}",
                  mfc="white", label=f"square {square}: batten joint moment")
    invalid = [row["tension_star_n"] for row in sweep if not row["valid"]]
    for ax in (ax_t, ax_r):
        if invalid:
            ax.axvspan(min(invalid), max(tension), color="red", alpha=0.1, lw=0, label="path invalid under the pull")
        ax.set_xlabel(f"retractor tension folded [N] (flat: {sweep[-1]['tension_flat_n'] / sweep[-1]['tension_star_n']:.2g} x)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax_r.axhline(1.0, color="k", ls=":", lw=1)
    ax_t.set_ylabel("time to latch [s]")
    ax_r.set_ylabel("over the longerons' peak fold moment [-]")
    fig.suptitle(f"The last release under the cord retractor ({environment}, reference level)\nshaded from the "
                 "first tension where a ratio reaches 1: the path the model assumes is invalid, no latch time there "
                 "is a prediction", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
