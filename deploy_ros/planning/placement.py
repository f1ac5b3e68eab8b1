"""Hairpin placement: where each square's constrained fold goes, the clearance and batten checks
that veto a placement, and the search that moves one hairpin set as the paper moved set 2.

Placement: each square's fold as far from the strip centre as it goes with its whole arc on the
L2 longeron wherever within the placement tolerance the hairpin ends up (centre half an arc plus
the tolerance inside L2's tip; deploy_ros.kinematics.section), which keeps the deployment
envelope and connector distances smallest without bending the diagonal batten. The hairpin
sets it: a hairpin clamps the end panel on the diagonal plane from its inner edge outward over
its clamp length c_h and the fold forms at that inner edge, so a hairpin whose clamp ends at the
L2 tip puts the fold c_h inside it, below 1 of L2/2 (hairpin_fraction); the placement is the
hairpin whose inner edge is half a fold arc plus the placement tolerance inside the tip (c_h =
6.9 mm for the nominal section and tolerance, within HAIRPIN_CLAMP_RANGE_M).

Moving a hairpin set outward buys clearance for the squares inside it and, once the folds' arcs
reach the L2 tips, costs batten moment (placement_checks has both vetoes): the search charts that
trade for one set, every other check of the scheme (cords, envelope) applied at each location.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..dynamics.properties import PROTOTYPE, PrototypeProperties
from ..kinematics.module import Module, SquareLoop
from ..kinematics.strip import SQRT2
from .limits import PlanningLimits
from .placement_checks import ROUNDOFF_M
from .schemes import evaluate_scheme

SEARCH_SAMPLES_PER_STEP = 17
"""Configurations per release step in the search; the least margins sit at the steps' ends."""
SEARCH_POINTS = 121
"""Fold locations the search tries, from the placement's to the last before a strip-cord connector."""
CONNECTOR_CLEARANCE_M = 1e-3
"""How close to the inner strip-cord connector the search lets a fold cross the batten."""


HAIRPIN_CLAMP_RANGE_M = (2e-3, 8e-3)
"""Plausible clamp lengths of a hairpin on the folded strip end: nominal, no figure in the paper
(a 1-2 mm bent wire bearing on a flat jaw, up to a small spring clip)."""


def hairpin_fraction(square: SquareLoop, clamp_length_m: float) -> float:
    """The fold location (of L2/2) of a hairpin of clamp length `clamp_length_m` whose clamp ends
    at the L2 tip: the fold forms at its inner edge, clamp_length_m inside the tip."""
    return 1.0 - clamp_length_m / (square.geometry.L2 / 2)


def unbent_fraction(square: SquareLoop, module: Module, tolerance_m: float) -> float:
    """The outermost fold location (of L2/2) that keeps the whole fold arc on the L2 longeron
    with the hairpin up to `tolerance_m` further out: the hairpin whose inner edge is half a fold
    arc and the tolerance inside the tip."""
    return hairpin_fraction(square, module.section.star_fold_arc_m / 2 + tolerance_m)


def unbent_placement(module: Module, tolerance_m: float) -> Module:
    """Every square's constrained fold as far out as it goes unbent (unbent_fraction)."""
    return replace(module, squares=tuple(
        replace(sq, d_outer=unbent_fraction(sq, module, tolerance_m) * sq.geometry.L2 / 2) for sq in module.squares))


def fold_fraction(square: SquareLoop) -> float:
    """The constrained fold's location as a fraction of L2/2 (0 = strip centre, 1 = tip)."""
    return square.d_outer / (square.geometry.L2 / 2)


def with_gap(module: Module, gap_m: float) -> Module:
    """The module with the inner squares resized so that, flat, each square's L1 edge stands gap_m
    inside the next square's L2 edge: the outermost square and every b and fold fraction kept."""
    squares = list(module.squares)
    for k in range(len(squares) - 2, -1, -1):
        outer, sq = squares[k + 1], squares[k]
        L1 = outer.L1 - 2 * outer.b - 2 * gap_m
        squares[k] = SquareLoop(L1, sq.b, fold_fraction(sq) * (L1 - 2 * sq.b) / 2)
    return replace(module, squares=tuple(squares))


def with_set_fold(module: Module, squares, fraction: float) -> Module:
    """The module with the constrained folds of `squares` (1-based) at `fraction` of L2/2."""
    chosen = set(squares)
    return replace(module, squares=tuple(
        replace(sq, d_outer=fraction * sq.geometry.L2 / 2) if k + 1 in chosen else sq
        for k, sq in enumerate(module.squares)))


def connector_fraction(module: Module, squares) -> float:
    """The largest fold location of `squares` whose batten crossing stays short of the inner connector."""
    limits = []
    for k in squares:
        geometry = module.squares[k - 1].geometry
        inner_connector = (SQRT2 * geometry.b - module.joint_spacing) / 2 - CONNECTOR_CLEARANCE_M
        limits.append(1.0 + inner_connector / SQRT2 / (geometry.L2 / 2))
    return min(limits)


@dataclass(frozen=True)
class PlacementSearch:
    """Clearance margin against batten moment as one hairpin set's fold location moves outward.

    margin_m[f]: least clearance margin over the sequence; ratio[f, k]: batten moment ratio of
    square k+1 (the moved square's bends; the others keep the placement's value); others_ok[f]:
    the scheme's other checks (cords, deployment envelope) pass. The moved square is the set's
    innermost (moved_square).
    """

    groups: tuple[tuple[int, ...], ...]
    hairpin_set: int
    fractions: np.ndarray
    margin_m: np.ndarray
    ratio: np.ndarray
    others_ok: np.ndarray
    allowed_ratio: float
    configured_fraction: float

    @property
    def moved_square(self) -> int:
        """The square (1-based) whose hairpins the search moves: the set's innermost."""
        return self.groups[self.hairpin_set - 1][0]

    @property
    def set_ratio(self) -> np.ndarray:
        """The moved square's batten moment ratio at each fold location."""
        return self.ratio[:, self.moved_square - 1]

    @property
    def acceptable(self) -> np.ndarray:
        """Fold locations that clear, keep every batten within the allowed ratio and pass the other checks."""
        return self.clears & (self.ratio.max(axis=1) <= self.allowed_ratio)

    @property
    def clears(self) -> np.ndarray:
        """Fold locations that clear and pass the other checks, whatever their battens' moments."""
        return (self.margin_m >= -ROUNDOFF_M) & self.others_ok

    def relocation(self) -> dict:
        """The fold location the search picks: among acceptable ones the largest margin; if none is
        acceptable, among those that clear the smallest batten moment (marked not acceptable)."""
        clears = self.clears
        if self.acceptable.any():
            index = int(np.argmax(np.where(self.acceptable, self.margin_m, -np.inf)))
        elif clears.any():
            index = int(np.argmin(np.where(clears, self.set_ratio, np.inf)))
        else:
            return {"fraction": None, "acceptable": False, "margin_m": float(self.margin_m.max()),
                    "batten_moment_ratio": None}
        return {"fraction": float(self.fractions[index]), "acceptable": bool(self.acceptable[index]),
                "margin_m": float(self.margin_m[index]), "batten_moment_ratio": self.ratio[index].tolist()}


def search_placement(module: Module, groups, limits: PlanningLimits, hairpin_set: int = 2,
                     properties: PrototypeProperties = PROTOTYPE, points: int = SEARCH_POINTS,
                     samples_per_step: int = SEARCH_SAMPLES_PER_STEP) -> PlacementSearch:
    """Move the hairpins of set `hairpin_set` (from 1) on its innermost square, the one whose folded
    wall faces the squares released before it, from its configured placement to just short of its
    strip-cord connectors, and measure clearance and batten moment at each fold location."""
    groups = tuple(tuple(sorted(g)) for g in groups)
    if not 1 <= hairpin_set <= len(groups):
        raise ValueError(f"hairpin_set must be in 1..{len(groups)}, got {hairpin_set}")
    held = groups[hairpin_set - 1][:1]
    fractions = np.linspace(fold_fraction(module.squares[held[0] - 1]), connector_fraction(module, held), points)
    margin, ratio = np.empty(points), np.empty((points, module.n))
    others_ok = np.empty(points, dtype=bool)
    for f, fraction in enumerate(fractions):
        report = evaluate_scheme(with_set_fold(module, held, fraction), groups, limits, properties, samples_per_step)
        margin[f], ratio[f] = report.placement.least_margin_m, report.placement.batten_moment_ratio
        others_ok[f] = not report.other_violations
    return PlacementSearch(groups, hairpin_set, fractions, margin, ratio, others_ok,
                           1.0 / limits.batten_moment_safety_factor, fold_fraction(module.squares[held[0] - 1]))

