"""Hairpin placement, the gap between squares, and the search for flange clearance along the sequence.

Placement: each square's constrained fold as far from the strip centre as the admissible region
allows (d = L2/2, the tip of the shorter longeron: beyond it the fold would bend the diagonal
batten), which minimizes the deployment envelope and connector distances.

Clearance: the kinematic model treats the shells as surfaces; a TRAC longeron's flanges of width
w need room (deploy_ros.kinematics.clearance). The search moves one hairpin set's fold location
and the gap between neighbouring squares (free where the inner squares' sizes are nominal) and
measures, over every step's path, the least margin and whether the cords and deployment envelope still pass:
the paper's iterative move of set 2's hairpins, done on the model.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..kinematics.clearance import sequence_clearance, square_pair_distances
from ..kinematics.module import Module, SquareLoop, module_state, scheme_from_groups
from .limits import PlanningLimits
from .schemes import evaluate_scheme

SEARCH_SAMPLES_PER_STEP = 17
"""Configurations per release step in the search; the least margins sit at the steps' ends."""
DEFAULT_FRACTIONS = np.linspace(0.86, 1.0, 15)
DEFAULT_GAPS_M = np.linspace(0.0, 0.03, 11)
"""The search grid: fold locations near the tip (the cords fail below ~0.9) and gaps up to 3 w."""
ROUNDOFF_M = 1e-9
"""A margin this far below zero is a touch computed through floating point, not an interference."""


def tip_placement(module: Module) -> Module:
    """Every square's constrained fold at the tip of its shorter longeron (fold location 1)."""
    return replace(module, squares=tuple(replace(sq, d_outer=sq.geometry.L2 / 2) for sq in module.squares))


def fold_fraction(square: SquareLoop) -> float:
    """The constrained fold's location as a fraction of L2/2 (0 = strip centre, 1 = tip)."""
    return square.d_outer / (square.geometry.L2 / 2)


def with_gap(module: Module, gap_m: float) -> Module:
    """The module with the inner squares shrunk so that, flat, each square's L1 edge stands gap_m
    inside the next square's L2 edge: the outermost square and every b and fold fraction kept."""
    squares = list(module.squares)
    for k in range(len(squares) - 2, -1, -1):
        outer, sq = squares[k + 1], squares[k]
        L1 = outer.L1 - 2 * outer.b - 2 * gap_m
        fraction = fold_fraction(sq)
        squares[k] = SquareLoop(L1, sq.b, fraction * (L1 - 2 * sq.b) / 2)
    return replace(module, squares=tuple(squares))


def gap_of(module: Module) -> np.ndarray:
    """Flat gap between each square's L1 edge and the next square's L2 edge (m), (N-1,)."""
    return np.array([(module.squares[k + 1].geometry.L2 - module.squares[k].L1) / 2 for k in range(module.n - 1)])


def with_set_fold(module: Module, squares, fraction: float) -> Module:
    """The module with the constrained folds of `squares` (1-based) at `fraction` of L2/2."""
    chosen = set(squares)
    return replace(module, squares=tuple(
        replace(sq, d_outer=fraction * sq.geometry.L2 / 2) if k + 1 in chosen else sq
        for k, sq in enumerate(module.squares)))


@dataclass(frozen=True)
class PlacementSearch:
    """Clearance and cords over (gap, fold location of one hairpin set) for a release scheme.

    step_margin_m[g, f, j]: least flange margin of release step j (m); cords_ok[g, f]: no cord,
    deployment envelope or centre-attachment violation; cord_spare_m: tolerance less the worst cord stretch.
    """

    groups: tuple[tuple[int, ...], ...]
    hairpin_set: int
    gaps_m: np.ndarray
    fractions: np.ndarray
    step_margin_m: np.ndarray
    cords_ok: np.ndarray
    cord_spare_m: np.ndarray
    flange_width_m: float

    @property
    def margin_m(self) -> np.ndarray:
        """Least margin over the whole sequence, (gaps, fractions)."""
        return self.step_margin_m.min(axis=-1)

    @property
    def admissible(self) -> np.ndarray:
        return (self.margin_m >= -ROUNDOFF_M) & self.cords_ok

    def least_fraction(self, gap_index: int) -> float | None:
        """Smallest admissible fold location of the set at one gap (the region is f >= it), or None."""
        ok = self.admissible[gap_index]
        return float(self.fractions[ok].min()) if ok.any() else None

    def smallest_fix(self) -> tuple[float, float, float] | None:
        """(gap, fraction, margin): the smallest admissible gap and, at it, the placement with the
        largest margin; None when no searched point is admissible."""
        rows = np.flatnonzero(self.admissible.any(axis=1))
        if not rows.size:
            return None
        g = int(rows[0])
        f = int(np.argmax(np.where(self.admissible[g], self.margin_m[g], -np.inf)))
        return float(self.gaps_m[g]), float(self.fractions[f]), float(self.margin_m[g, f])


def search_placement(module: Module, groups, limits: PlanningLimits, hairpin_set: int = 2,
                     fractions=DEFAULT_FRACTIONS, gaps_m=DEFAULT_GAPS_M,
                     samples_per_step: int = SEARCH_SAMPLES_PER_STEP) -> PlacementSearch:
    """Search the fold location of the hairpin set numbered `hairpin_set` (from 1) and the gap between squares."""
    groups = tuple(tuple(sorted(g)) for g in groups)
    if not 1 <= hairpin_set <= len(groups):
        raise ValueError(f"hairpin_set must be in 1..{len(groups)}, got {hairpin_set}")
    scheme = scheme_from_groups(groups)
    fractions, gaps_m = np.asarray(fractions, dtype=float), np.asarray(gaps_m, dtype=float)
    margin = np.empty((gaps_m.size, fractions.size, len(groups)))
    cords_ok = np.empty((gaps_m.size, fractions.size), dtype=bool)
    spare = np.empty_like(margin[..., 0])
    for g, gap in enumerate(gaps_m):
        for f, fraction in enumerate(fractions):
            trial = with_set_fold(with_gap(module, gap), groups[hairpin_set - 1], fraction)
            clearance = sequence_clearance(trial, scheme, limits.flange_width_m, samples_per_step)
            margin[g, f] = [clearance.step_least(j) for j in range(len(groups))]
            report = evaluate_scheme(trial, groups, limits)
            cords_ok[g, f] = not report.violations
            spare[g, f] = report.cord_spare_m
    return PlacementSearch(groups, hairpin_set, gaps_m, fractions, margin, cords_ok, spare, limits.flange_width_m)


@dataclass(frozen=True)
class ClearanceFinding:
    """Two neighbouring squares that come closer than the flange width in one release step."""

    step: int  # 1-based release step
    square: int  # the inner square of the pair
    neighbour: int  # the square outside it
    shortfall_m: float  # flange width less their least distance (> 0: they interfere)
    fix: str  # what placement or gap would clear it, or why no placement can


def flange_clearance(module: Module, groups, flange_width_m: float,
                     samples_per_step: int = 65) -> list[ClearanceFinding]:
    """Every release step in which two squares come closer than the flange width, and the fix."""
    groups = tuple(tuple(sorted(g)) for g in groups)
    clearance = sequence_clearance(module, scheme_from_groups(groups), flange_width_m, samples_per_step)
    findings = []
    for step in range(len(groups)):
        inside = (clearance.progress >= step) & (clearance.progress <= step + 1)
        for p, (square, neighbour) in enumerate(clearance.pairs):
            least = float(clearance.margin[inside, p].min())
            if least < -ROUNDOFF_M:
                findings.append(ClearanceFinding(step + 1, square, neighbour, -least,
                                                 _fix(module, groups, step, square, neighbour, flange_width_m)))
    return findings


def _pair_margin(module: Module, groups, step: int, pair: tuple[int, int], flange_width_m: float) -> float:
    """Least margin of one pair of squares over one release step's path."""
    tau = np.linspace(0.0, 1.0, SEARCH_SAMPLES_PER_STEP)
    distances, pairs = square_pair_distances(module_state(module, scheme_from_groups(groups), step, tau).points)
    return float(distances[:, pairs.index(pair)].min()) - flange_width_m


def _fix(module: Module, groups, step: int, square: int, neighbour: int, flange_width_m: float) -> str:
    """What clears one interference, searched on the model: the hairpin set holding the neighbour
    (when it is still held in this step), else or also a gap between the squares."""
    pair = (square, neighbour)
    held_by = next(j for j, g in enumerate(groups) if neighbour in g)
    parts = []
    if held_by > step:
        fractions = np.linspace(0.0, 1.0, 21)
        margins = np.array([_pair_margin(with_set_fold(module, groups[held_by], f), groups, step, pair,
                                         flange_width_m) for f in fractions])
        clears = margins >= -ROUNDOFF_M
        if clears.any():
            parts.append(f"hairpin set {held_by + 1} at fold location >= {fractions[clears].min():.2f} "
                         f"(of L2/2) clears it")
        else:
            best = fractions.size - 1 - int(np.argmax(margins[::-1]))  # ties: the one nearest the tip
            parts.append(f"no fold location of hairpin set {held_by + 1} in the admissible region [0, L2/2] "
                         f"clears it (best {fractions[best]:.2f} of L2/2 leaves {margins[best] * 1000:.1f} mm)")
    gaps = np.linspace(0.0, 3 * flange_width_m, 16)
    clear = [g for g in gaps if _pair_margin(with_gap(module, g), groups, step, pair, flange_width_m) >= -ROUNDOFF_M]
    now = float(gap_of(module)[square - 1]) if neighbour == square + 1 else float("nan")
    parts.append(f"a gap between the squares of {clear[0] * 1000:.1f} mm (now {abs(now) * 1000:.1f} mm) clears it" if clear
                 else f"no gap up to {gaps[-1] * 1000:.0f} mm clears it")
    return "; ".join(parts)
