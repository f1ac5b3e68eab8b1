"""Reduced-order model of one release step: one degree of freedom for the released group.

The coordinate is the group's common fold progress p (0 held, 1 flat), the path parameter of
deploy_ros.kinematics.module (full phase phi = pi/2 (1 - p), partial theta = pi/4 (1 + p)). With
the panels between folds rigid, T = m(p) pdot^2 / 2 with m(p) = x'(p)' W x'(p) over every point's
mass weights (dynamics.loads: rods, sheet, connectors), x'(p) from second-order central
differences of the closed-form module kinematics. Lagrange's equation gives
m pddot + m'(p) pdot^2 / 2 = Q with Q the folds and battens (loads.FoldDrive), hinge damping,
-dV/dp of gravity, offload and retractor, and the drag -D(p) |pdot| pdot: with one coordinate a
panel's normal velocity is j_n(p) pdot, so drag is D(p) = 1/2 rho C_d sum A |j_n|^3 times
|pdot| pdot, sampled from loads.PanelDrag. m, the potentials and D are splined over p. A step
whose path jams (kinematics.clearance.contact_progress) stops there: the strips in contact take
the motion inelastically (integrate). Everything is per half-strip: the 1/8-symmetric model of
each square (4-fold and mirror symmetry), since the other seven halves add equal terms.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import CubicSpline

from ..kinematics.clearance import contact_progress
from ..kinematics.module import Module, module_from_progress, scheme_progress
from .environment import FLIGHT, Environment
from .loads import (FoldDrive, fold_drive, module_points, panel_drag, retractor, square_mass, weight_of,
                    with_connectors)
from .properties import PrototypeProperties

GRID_NODES = 129
"""Progress values m(p), the potentials and D(p) are sampled at; the spline through them is within ~1e-8 of m(p)."""
DIFFERENCE_STEP = 1e-5
"""Step in p of the central differences giving d(points)/dp (truncation and roundoff ~1e-10)."""
PROFILE = ("mass", "gravity", "offload", "retractor", "drag")
"""The splined columns: m (kg m^2), the potentials of gravity, offload and retractor (J) and D (kg m^2)."""
POTENTIALS = PROFILE[1:4]


def _difference_stencil(nodes: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(offset, evaluation points (nodes, 3), weights (nodes, 3)) of second-order first
    derivatives on [0, 1]: central inside, one-sided within h of an end. The node itself is
    evaluation point number -offset."""
    offset = np.where(nodes - h < 0, 0, np.where(nodes + h > 1, -2, -1))
    points = nodes[:, None] + h * (offset[:, None] + np.arange(3))
    weights = np.select([offset[:, None] == 0, offset[:, None] == -2],
                        [np.array([-1.5, 2.0, -0.5]), np.array([0.5, -2.0, 1.5])],
                        np.array([-0.5, 0.0, 0.5])) / h
    return offset, points, weights


@dataclass(frozen=True)
class ReleaseStepModel:
    """Generalized mass, potentials, drag and fold drive of one release step (per half-strip).

    `formed`: the folds a partial phase forms have snapped (they follow the fold's plateau)."""

    step: int
    squares: tuple[int, ...]
    drive: FoldDrive
    profile: CubicSpline  # the PROFILE columns against p in [0, 1]
    contact_progress: float | None = None  # where the step's path jams (kinematics.clearance), None if clear
    formed: bool = False

    def __post_init__(self):
        # Scalar evaluation in plain floats: the integrators call acceleration() thousands of times.
        coefficients = np.moveaxis(self.profile.c, 0, -1)  # (intervals, columns, 4)
        object.__setattr__(self, "_coefficients", [row.tolist() for row in coefficients])
        object.__setattr__(self, "_spacing", float(self.profile.x[1] - self.profile.x[0]))

    def _at(self, p: float) -> tuple[list[float], list[float]]:
        """(values, d/dp) of the PROFILE columns at p in [0, 1] from the spline's cubic pieces."""
        index = min(int(p / self._spacing), len(self._coefficients) - 1)
        x = p - index * self._spacing
        rows = self._coefficients[index]
        return ([((a * x + b) * x + c) * x + d for a, b, c, d in rows],
                [(3 * a * x + 2 * b) * x + c for a, b, c, _ in rows])

    @property
    def kink_progress(self) -> tuple[float, ...]:
        """Progress values where a released fold leaves the moment plateau (events to locate)."""
        return self.drive.kink_progress

    @property
    def snap_progress(self) -> float | None:
        """Where the forming folds snap, None if none form or they have."""
        return None if self.formed else self.drive.snap_progress

    def snapped(self) -> "ReleaseStepModel":
        """The model once its forming folds have snapped."""
        return replace(self, formed=True)

    def mass(self, p) -> np.ndarray:
        """Generalized mass m(p), kg m^2 per unit progress squared."""
        return self.profile(np.clip(p, 0.0, 1.0))[..., 0]

    def fold_rate(self, p: float, p_dot: float) -> float:
        """The fastest released fold's rotation rate (rad/s) at p, p_dot."""
        return max((abs(slope * p_dot) for what, _, _, slope in self.drive.rows(p, self.formed) if what != "batten"),
                   default=0.0)

    def derivatives(self, p: float, p_dot: float) -> tuple[float, float, float]:
        """(pddot from Lagrange's equation, power the hinge damping takes, power the drag takes);
        past the latch (p > 1) the geometry is held at flat and the folds' straight branch restores."""
        (m, _, _, _, drag), (dm, dg, do, dr, _) = self._at(min(max(p, 0.0), 1.0))
        elastic, damping = self.drive.force(p, p_dot, self.formed)
        resisted = drag * abs(p_dot) * p_dot
        force = elastic + damping - dg - do - dr - resisted
        return (force - 0.5 * dm * p_dot * p_dot) / m, -damping * p_dot, resisted * p_dot

    def acceleration(self, p: float, p_dot: float) -> float:
        """pddot (see derivatives)."""
        return self.derivatives(p, p_dot)[0]

    def potentials(self, p: float) -> dict[str, float]:
        """Every stored energy (J) at p: gravity, offload, retractor, folds, forming folds, battens."""
        values, _ = self._at(min(max(p, 0.0), 1.0))
        return dict(zip(POTENTIALS, values[1:4])) | self.drive.stored(p, self.formed)

    def kinetic(self, p: float, p_dot: float) -> float:
        return 0.5 * self._at(min(max(p, 0.0), 1.0))[0][0] * p_dot * p_dot

    def energy(self, p: float, p_dot: float) -> float:
        """Kinetic + stored energy (J): conserved without damping and drag."""
        return self.kinetic(p, p_dot) + sum(self.potentials(p).values())


def build_step_model(module: Module, scheme, step: int, properties: PrototypeProperties,
                     environment: Environment = FLIGHT, nodes: int = GRID_NODES) -> ReleaseStepModel:
    """The model of release step `step` of `scheme` in `environment`: m(p), the potentials and
    D(p) sampled on `nodes` progress values and splined. Squares outside the step stay where the
    scheme has them, carried along where the z-stacking moves them."""
    if not 0 <= step < len(scheme):
        raise ValueError(f"step must be in [0, {len(scheme) - 1}], got {step}")
    if nodes < 4:
        raise ValueError(f"nodes must be >= 4, got {nodes}")
    grid = np.linspace(0.0, 1.0, nodes)
    offset, at, weights = _difference_stencil(grid, DIFFERENCE_STEP)
    points = with_connectors(module, module_from_progress(module, *scheme_progress(module, scheme, step, at)).points)
    velocity = np.einsum("gs,gsnkc->gnkc", weights, points)  # (nodes, N, 10, 3)
    position = points[np.arange(nodes), -offset]
    flat = module_points(module, np.ones(module.n), np.ones(module.n))
    masses = [square_mass(square, module.section, properties, flat[k]) for k, square in enumerate(module.squares)]
    mass = sum(np.einsum("gic,ij,gjc->g", velocity[:, k], part.weights, velocity[:, k]) for k, part in enumerate(masses))
    weight = weight_of(environment, properties, masses)
    gravity, offload = np.array([weight.potentials(x) for x in position]).T
    pull = np.zeros(nodes)
    if environment.retractor:
        retractor_of = retractor(module, properties)
        pull = np.array([retractor_of.terms(x, v[None])[0] for x, v in zip(position, velocity)])
    drag_of = panel_drag(module, flat, environment, properties)
    drag = np.array([-drag_of.force(x, v[None], np.ones(1))[0] for x, v in zip(position, velocity)])
    profile = CubicSpline(grid, np.stack([mass, gravity, offload, pull, drag], axis=-1), axis=0)
    release = scheme[step]
    return ReleaseStepModel(step, tuple(sorted(release.squares)), fold_drive(module, release.full, release.partial, properties),
                            profile, contact_progress(module, scheme, step))
