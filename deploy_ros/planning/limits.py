"""Design limits a release scheme is checked against (config: `planning.*` parameters)."""
from __future__ import annotations

from dataclasses import dataclass, fields

from ..kinematics.strip import GeometryError
from deploy_ros.model.validation import is_finite_number


@dataclass(frozen=True)
class PlanningLimits:
    """envelope_height_m: clearance of the deployment mechanism for the unfolding structure.
    cord_tolerance_m: how far a cord may be stretched beyond its flat length (cord and connector
    compliance). max_squares_per_release: squares one release may free at once; more is an
    uncontrolled deployment. batten_moment_safety_factor: how far below the longerons' peak fold
    moment the moment of a bent diagonal batten must stay (deploy_ros.dynamics.batten).
    hairpin_placement_tolerance_m: how far along its longeron a hairpin may sit from where it is
    placed (the planner keeps the fold's arc off the batten over all of it).
    """

    envelope_height_m: float
    cord_tolerance_m: float
    max_squares_per_release: int
    batten_moment_safety_factor: float
    hairpin_placement_tolerance_m: float

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not (is_finite_number(value) and value >= 0):
                raise GeometryError(f"planning.{f.name} must be a finite number >= 0, got {value!r}")
        if self.max_squares_per_release < 1:
            raise GeometryError("planning.max_squares_per_release must be >= 1")
        if self.batten_moment_safety_factor < 1:
            raise GeometryError("planning.batten_moment_safety_factor must be >= 1, got "
                                f"{self.batten_moment_safety_factor}")

    @classmethod
    def from_parameters(cls, params: dict) -> "PlanningLimits":
        missing = [f.name for f in fields(cls) if f.name not in params]
        if missing:
            raise GeometryError(f"planning parameters missing: {', '.join(missing)}")
        return cls(**{f.name: params[f.name] for f in fields(cls)})
