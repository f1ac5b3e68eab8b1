"""The TRAC longeron's cross-section as the kinematics needs it: how far it stands out of the
strip's surfaces, and how long a strip a localized fold takes.

A TRAC longeron (paper Sec. II, ref. 10) is two flanges bonded along a web; each flange is a
thin circular arc of developed length s subtending alpha, so of transverse radius R = s / alpha.
The rigid-panel model puts the whole longeron on one line (its web root). Its material reaches
at most the arc's chord from that line, c = 2 R sin(alpha / 2), whichever way the flange points:
the longeron's envelope is the cylinder of radius c about its line. Two longerons need the reach
of both between their lines; a longeron and a panel (a sheet of negligible thickness) need one.
A localized fold takes the flange's transverse radius as its longitudinal radius (ref. 4), so a
fold that turns by beta occupies an arc of R beta of the strip along the longeron.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .strip import GeometryError
from deploy_ros.model.validation import is_finite_number

STAR_ROTATION_RAD = math.pi / 4
"""Rotation of the constrained fold in the star (interior angle 135 deg)."""


@dataclass(frozen=True)
class LongeronSection:
    """Flange developed length s (m) and subtended angle alpha (rad) of the TRAC longerons."""

    flange_arc_length_m: float
    flange_subtended_angle_rad: float

    def __post_init__(self):
        for name in ("flange_arc_length_m", "flange_subtended_angle_rad"):
            value = getattr(self, name)
            if not (is_finite_number(value) and value > 0):
                raise GeometryError(f"structure.{name} must be a finite number > 0, got {value!r}")
        if not self.flange_subtended_angle_rad < math.pi:
            raise GeometryError("structure.flange_subtended_angle_rad must be < pi (a flange is an open arc), "
                                f"got {self.flange_subtended_angle_rad}")

    @property
    def radius_m(self) -> float:
        """R, the flange's transverse radius: also a localized fold's longitudinal radius."""
        return self.flange_arc_length_m / self.flange_subtended_angle_rad

    @property
    def reach_m(self) -> float:
        """c, the farthest the longeron's material stands from its line: the flange arc's chord."""
        return 2 * self.radius_m * math.sin(self.flange_subtended_angle_rad / 2)

    @property
    def star_fold_arc_m(self) -> float:
        """Length of longeron a fold occupies in the star (R times its 45 deg rotation)."""
        return self.radius_m * STAR_ROTATION_RAD

    def fold_share(self, beyond_m: float) -> float:
        """The part of a fold a longeron forms when it extends `beyond_m` past the fold line: the
        arc is centred on the line, so 1 from half an arc on, 1/2 with the line at the longeron's
        end, 0 from half an arc short of it (negative: the line lies beyond the end)."""
        return min(max(0.5 + beyond_m / self.star_fold_arc_m, 0.0), 1.0)
