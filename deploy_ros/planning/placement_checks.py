"""The physical checks of a hairpin placement along a release scheme, each a veto.

Clearance (deploy_ros.kinematics.clearance): a placement whose squares come closer than their
longerons' flanges allow anywhere along the sequence jams there. Batten moment
(deploy_ros.dynamics.batten): a fold whose arc reaches or passes L2's tip bends the diagonal
batten, which loads the longerons; its moment over the longerons' peak fold moment, times the
safety factor, must stay below 1 or the strips buckle (paper Sec. V).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics.batten import batten_bending
from ..dynamics.properties import PROTOTYPE, PrototypeProperties
from ..kinematics.clearance import SequenceClearance, sequence_clearance
from ..kinematics.module import Module, scheme_from_groups
from ..kinematics.section import STAR_ROTATION_RAD
from .limits import PlanningLimits

ROUNDOFF_M = 1e-9
"""A margin this far below zero is a touch computed through floating point, not an interference."""


def batten_moment_ratios(module: Module, properties: PrototypeProperties = PROTOTYPE) -> np.ndarray:
    """Each square's diagonal batten moment over its longerons' peak fold moment in the star, (N,)."""
    return np.array([batten_bending(sq.geometry, module.section, properties).moment_ratio(STAR_ROTATION_RAD)
                     for sq in module.squares])


@dataclass(frozen=True)
class PlacementReport:
    """The physical checks of one placement along one release scheme.

    clearance: the margins along the sequence; batten_moment_ratio: per square (0 where no batten bends);
    allowed_ratio: 1 / the safety factor.
    """

    groups: tuple[tuple[int, ...], ...]
    clearance: SequenceClearance
    batten_moment_ratio: np.ndarray
    allowed_ratio: float

    @property
    def least_margin_m(self) -> float:
        return self.clearance.least

    @property
    def clears(self) -> bool:
        return self.clearance.least >= -ROUNDOFF_M

    @property
    def battens_hold(self) -> bool:
        return bool(np.all(self.batten_moment_ratio <= self.allowed_ratio))

    def entries(self) -> list[dict]:
        """One entry per release step and pair of squares: least margin over the step (m, signed)
        and shortfall (m, 0 when clear)."""
        rows = []
        for step in range(len(self.groups)):
            for (i, j), margin in zip(self.clearance.pairs, self.clearance.step_pair_least(step)):
                margin = float(margin)
                rows.append({"step": step + 1, "squares": [i, j], "margin_m": margin,
                             "shortfall_m": max(-margin, 0.0) if margin < -ROUNDOFF_M else 0.0})
        return rows

    def violations(self) -> list[str]:
        """Why the placement fails, from the model's numbers (empty when it holds)."""
        reasons = []
        for row in self.entries():
            if row["shortfall_m"] > 0:
                i, j = row["squares"]
                reasons.append(f"squares {i} and {j} interfere in step {row['step']}: flange clearance "
                               f"{row['margin_m'] * 1000:.1f} mm")
        for k, ratio in enumerate(self.batten_moment_ratio):
            if ratio > self.allowed_ratio:
                reasons.append(f"square {k + 1}'s bent diagonal batten loads its longerons with {ratio:.2f} x their "
                               f"peak fold moment (allowed {self.allowed_ratio:.2f}: buckling)")
        return reasons


def check_placement(module: Module, groups, limits: PlanningLimits, properties: PrototypeProperties = PROTOTYPE,
                    samples_per_step: int = 65) -> PlacementReport:
    """Clearance along the scheme and the battens' moments of the module as placed."""
    groups = tuple(tuple(sorted(g)) for g in groups)
    clearance = sequence_clearance(module, scheme_from_groups(groups), samples_per_step)
    return PlacementReport(groups, clearance, batten_moment_ratios(module, properties),
                           1.0 / limits.batten_moment_safety_factor)


