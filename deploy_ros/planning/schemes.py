"""Enumerate release schemes of a module and classify each with the kinematic module model.

A scheme is admissible when, over every step's nominal path: OD never exceeds its cord, the
centre cord stays taut from the end of the first release on (a fixed attachment point), no
connector distance j_d exceeds its cord, the deployment envelope stays within the mechanism's
clearance, no two squares come closer than their longerons' flanges allow and no bent batten
loads its longerons past their peak fold moment over the safety factor (physical reasons, from
the model's numbers; placement_checks), and no release frees more squares than the design policy
allows (a choice, kept apart). Nothing here knows the paper's rule; it comes out of these numbers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics.properties import PROTOTYPE, PrototypeProperties
from ..kinematics.analysis import attachment_trace, overstretch_by_height
from ..kinematics.module import Module, cord_lengths, joint_distances, module_height, module_state, scheme_from_groups
from .limits import PlanningLimits
from .placement_checks import PlacementReport, check_placement

SAMPLES_PER_STEP = 101
MAX_ENUMERATED_SQUARES = 6
ATTACHMENT_HEIGHTS_HB = np.linspace(0.0, 2.0, 81)
"""Heights of O (over the folded height) swept to say where OD would overstretch its cord."""


@dataclass(frozen=True)
class SchemeReport:
    """Classification of one scheme; margins are cord/deployment envelope minus the worst value (m).

    violations: physical reasons from the model, the placement's (clearance, battens) last;
    policy: design limits exceeded (choices). cord_spare_m: the cord tolerance less the worst
    stretch of any cord (< 0: rejected). overstretch_below_hb: O heights (over the folded height)
    below which OD would overstretch its cord beyond the tolerance (0: at no swept height; the
    sweep covers 0..2). placement: the clearance and batten checks.
    """

    groups: tuple[tuple[int, ...], ...]
    admissible: bool
    violations: tuple[str, ...]
    od_margin_m: float
    jd_margin_m: float
    max_height_m: float
    placement: PlacementReport
    policy: tuple[str, ...] = ()
    cord_spare_m: float = float("inf")
    overstretch_below_hb: float = 0.0

    @property
    def other_violations(self) -> tuple[str, ...]:
        """The physical reasons apart from the placement's own (cords, centre attachment, envelope)."""
        return self.violations[:len(self.violations) - len(self.placement.violations())]

    @property
    def text(self) -> str:
        return "|".join(",".join(str(s) for s in g) for g in self.groups)

    def as_json(self) -> dict:
        return {"groups": [list(g) for g in self.groups], "admissible": self.admissible,
                "violations": list(self.violations), "policy": list(self.policy),
                "od_margin_m": self.od_margin_m, "jd_margin_m": self.jd_margin_m,
                "max_height_m": self.max_height_m, "cord_spare_m": self.cord_spare_m,
                "overstretch_below_hb": self.overstretch_below_hb, "clearance": self.placement.entries(),
                "least_clearance_m": self.placement.least_margin_m,
                "batten_moment_ratio": self.placement.batten_moment_ratio.tolist()}


def ordered_partitions(items: tuple[int, ...]):
    """Every ordered partition of `items` into non-empty groups (each group sorted)."""
    if not items:
        yield ()
        return
    n = len(items)
    for mask in range(1, 2 ** n):
        first = tuple(items[i] for i in range(n) if mask >> i & 1)
        rest = tuple(items[i] for i in range(n) if not mask >> i & 1)
        for tail in ordered_partitions(rest):
            yield (first,) + tail


def evaluate_scheme(module: Module, groups, limits: PlanningLimits, properties: PrototypeProperties = PROTOTYPE,
                    clearance_samples: int = 65) -> SchemeReport:
    """Classify one scheme (groups of squares, numbered from the innermost, 1); clearance is
    checked at `clearance_samples` configurations per step."""
    groups = tuple(tuple(sorted(g)) for g in groups)
    scheme = scheme_from_groups(groups)
    module.check_scheme(scheme)
    od_cord, jd_cords = cord_lengths(module)
    tol = limits.cord_tolerance_m
    violations, policy = [], []
    trace = attachment_trace(module, scheme, SAMPLES_PER_STEP)
    step_of = np.repeat(np.arange(len(groups)), SAMPLES_PER_STEP)
    excess = trace.od - od_cord
    worst = int(np.argmax(excess))
    if excess[worst] > tol:
        violations.append(f"OD exceeds its cord by {excess[worst] * 1000:.1f} mm in step {step_of[worst] + 1}")
    after_first = step_of >= 1
    if len(groups) > 1:
        slack = od_cord - trace.od[after_first]
        i = int(np.argmax(slack))
        if slack[i] > tol:
            violations.append(f"centre cord goes slack by {slack[i] * 1000:.1f} mm after the first release "
                              f"(innermost point moves against the fixed attachment in step "
                              f"{step_of[after_first][i] + 1})")
    overstretch = overstretch_by_height(module, scheme, ATTACHMENT_HEIGHTS_HB * module.folded_height, SAMPLES_PER_STEP)
    beyond = ATTACHMENT_HEIGHTS_HB[overstretch > tol]
    # The sweep's first height where OD stays within tolerance, if it ever overstretches at the bottom.
    below_hb = float(ATTACHMENT_HEIGHTS_HB[np.argmax(overstretch <= tol)]) if beyond.size and beyond[0] == 0 else 0.0
    tau = np.linspace(0.0, 1.0, SAMPLES_PER_STEP)
    jd_worst, height = -np.inf, 0.0
    for step, group in enumerate(groups):
        points = module_state(module, scheme, step, tau).points
        height = max(height, float(module_height(points).max()))
        if jd_cords.size:
            over = joint_distances(module, points) - jd_cords
            pair = int(np.argmax(over.max(axis=0)))
            worst_step = float(over.max())
            jd_worst = max(jd_worst, worst_step)
            if worst_step > tol:
                violations.append(f"j_d between squares {pair + 1} and {pair + 2} exceeds its cord by "
                                  f"{worst_step * 1000:.1f} mm in step {step + 1}")
        if len(group) > limits.max_squares_per_release:
            policy.append(f"step {step + 1} frees {len(group)} squares at once (design policy "
                          f"max_squares_per_release = {limits.max_squares_per_release}, not a model result)")
    if height > limits.envelope_height_m:
        violations.append(f"deployment envelope height {height * 1000:.1f} mm exceeds the mechanism clearance by "
                          f"{(height - limits.envelope_height_m) * 1000:.1f} mm")
    placement = check_placement(module, groups, limits, properties, clearance_samples)
    violations += placement.violations()
    jd_margin = float(-jd_worst) if np.isfinite(jd_worst) else float("inf")
    spare = tol - max(float(excess[worst]), float(jd_worst))
    return SchemeReport(groups, not violations and not policy, tuple(violations), float(-excess[worst]) + 0.0,
                        jd_margin, height, placement, tuple(policy), spare, below_hb)


def rank_key(report: SchemeReport, limits: PlanningLimits):
    """Admissible first; then fewer hairpin sets (a simpler mechanism); then the larger smallest
    margin (cords and deployment envelope, relative to the cord tolerance) — the documented trade-off."""
    margin = min(report.od_margin_m, report.jd_margin_m, limits.envelope_height_m - report.max_height_m)
    return (not report.admissible, len(report.groups), -margin)


def classify_schemes(module: Module, limits: PlanningLimits,
                     properties: PrototypeProperties = PROTOTYPE) -> list[SchemeReport]:
    """Every ordered release scheme of the module (battens of `properties`), best first."""
    if module.n > MAX_ENUMERATED_SQUARES:
        raise ValueError(f"{module.n} squares give too many schemes to enumerate (at most {MAX_ENUMERATED_SQUARES})")
    reports = [evaluate_scheme(module, groups, limits, properties)
               for groups in ordered_partitions(tuple(range(1, module.n + 1)))]
    return sorted(reports, key=lambda r: rank_key(r, limits))
