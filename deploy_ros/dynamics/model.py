"""Reduced-order model of one release step: one degree of freedom for the released group.

The coordinate is the group's common fold progress p (0 held, 1 flat), the path parameter of
deploy_ros.kinematics.module (full phase phi = pi/2 (1 - p), partial theta = pi/4 (1 + p)). With
the panels between folds rigid, T = m(p) pdot^2 / 2, where the generalized mass m(p) sums each
rod's kinetic energy from the kinematic velocities d(points)/dp of its ends (a uniform rod between
P and Q moving rigidly has T = mass (|P'|^2 + P'.Q' + |Q'|^2) pdot^2 / 6), plus the connectors.
d(points)/dp comes from second-order central differences of the closed-form module kinematics.
Lagrange's equation gives m pddot + m'(p) pdot^2 / 2 = Q(p, pdot) with Q the fold moments through
d(beta)/dp, hinge damping and gravity. Everything is per half-strip: the 1/8-symmetric model of
each square (4-fold and mirror symmetry), since the other seven halves add equal terms to m and Q.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..kinematics.module import Module, module_from_progress, scheme_progress
from ..kinematics.methods import psi_rate
from ..kinematics.strip import POINT_NAMES, phi_from_psi, psi_from_phi
from .properties import FoldMomentLaw, PrototypeProperties

_I = {name: i for i, name in enumerate(POINT_NAMES)}
LONGERON_SEGMENTS = (("A", "B'"), ("B'", "B"), ("B", "C"), ("F", "E'"), ("E'", "E"), ("E", "D"))
BATTENS = ((("C", "D"), 1.0), (("A", "F"), 0.5))
"""Battens of a half-strip and the share of each it owns: the diagonal batten CD, half the
transverse batten AF on the strip's mid-plane (the other half belongs to the mirror half-strip)."""
STAR_FOLD_ROTATION = math.pi / 4
"""Rotation of a released fold in the star, full and partial phase alike (psi = 45 deg at phi = 90 deg)."""


def longeron_folds(beyond_l1_m: float, beyond_l2_m: float, properties: PrototypeProperties) -> float:
    """Longeron folds a fold line drives: one per longeron that extends at least one fold arc
    (the flange's transverse radius times the star rotation, ref. 4) beyond the line, in
    proportion where shorter; a fold at the tip of a longeron has nothing to fold."""
    arc = properties.flange_radius_m * STAR_FOLD_ROTATION
    return sum(min(1.0, max(length, 0.0) / arc) for length in (beyond_l1_m, beyond_l2_m))


def square_folds(square, kind: str, properties: PrototypeProperties) -> float:
    """Longeron folds of one half-strip of `square` (a SquareLoop) released in phase `kind`
    ("full": the constrained fold BE; "partial": the inner fold B'E', with B'B = E'E beyond it)."""
    geometry = square.geometry
    if kind == "full":
        return longeron_folds(geometry.lc, geometry.le, properties)
    spacing = geometry.d2 - geometry.d1
    return longeron_folds(spacing, spacing, properties)

GRID_NODES = 129
"""Progress values m(p) and V(p) are sampled at; the spline through them is within ~1e-8 of m(p)."""
DIFFERENCE_STEP = 1e-5
"""Step in p of the central differences giving d(points)/dp (truncation and roundoff ~1e-10)."""


def full_fold_rotation(p: float) -> tuple[float, float]:
    """(beta, d beta/dp) of a full-phase fold: beta = psi at phi = pi/2 (1 - p), exact."""
    phi = 0.5 * math.pi * (1.0 - p)
    return float(psi_from_phi(phi)), -0.5 * math.pi * float(psi_rate(phi))


def partial_fold_rotation(p: float) -> tuple[float, float]:
    """(beta, d beta/dp) of the released inner fold in the partial phase: 45 deg to straight."""
    return 0.25 * math.pi * (1.0 - p), -0.25 * math.pi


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
    """Generalized mass, potential and fold drive of one release step (per half-strip)."""

    step: int
    squares: tuple[int, ...]
    full_folds: float  # longeron folds opening in the full phase, summed over the released squares
    partial_folds: float
    inertia: CubicSpline  # columns m(p) (kg m^2) and gravity potential V(p) (J), p in [0, 1]
    law: FoldMomentLaw
    damping: float

    def __post_init__(self):
        # Scalar evaluation in plain floats: the integrators call acceleration() thousands of times.
        coefficients = np.moveaxis(self.inertia.c, 0, -1)  # (intervals, 2, 4)
        object.__setattr__(self, "_coefficients", [tuple(row.ravel().tolist()) for row in coefficients])
        object.__setattr__(self, "_spacing", float(self.inertia.x[1] - self.inertia.x[0]))

    def _inertia_at(self, p: float) -> tuple[float, float, float, float]:
        """(m, V, dm/dp, dV/dp) at p in [0, 1] from the spline's cubic pieces."""
        index = min(int(p / self._spacing), len(self._coefficients) - 1)
        x = p - index * self._spacing
        a0, b0, c0, d0, a1, b1, c1, d1 = self._coefficients[index]
        return (((a0 * x + b0) * x + c0) * x + d0, ((a1 * x + b1) * x + c1) * x + d1,
                (3 * a0 * x + 2 * b0) * x + c0, (3 * a1 * x + 2 * b1) * x + c1)

    @property
    def kink_progress(self) -> tuple[float, ...]:
        """Progress values where a released fold leaves the moment plateau (events to locate)."""
        kink = self.law.kink_rotation
        kinks = []
        if self.full_folds:
            kinks.append(1.0 - 2.0 * float(phi_from_psi(kink)) / math.pi)
        if self.partial_folds:
            kinks.append(1.0 - 4.0 * kink / math.pi)
        return tuple(k for k in kinks if 0.0 < k < 1.0)

    def fold_rotations(self, p: float) -> list[tuple[int, float, float]]:
        """(count, beta, d beta/dp) of each kind of released fold at progress p."""
        rows = []
        if self.full_folds:
            rows.append((self.full_folds, *full_fold_rotation(p)))
        if self.partial_folds:
            rows.append((self.partial_folds, *partial_fold_rotation(p)))
        return rows

    def mass(self, p) -> np.ndarray:
        """Generalized mass m(p), kg m^2 per unit progress squared."""
        return self.inertia(np.clip(p, 0.0, 1.0))[..., 0]

    def acceleration(self, p: float, p_dot: float) -> float:
        """pddot from Lagrange's equation; past the latch (p > 1) the geometry is held at flat and
        the folds' straight branch restores."""
        m, _, dm, dv = self._inertia_at(min(max(p, 0.0), 1.0))
        force = -dv
        for count, beta, slope in self.fold_rotations(p):
            force += count * (self.law.moment(beta) * -slope - self.damping * slope * slope * p_dot)
        return (force - 0.5 * dm * p_dot * p_dot) / m

    def energy(self, p: float, p_dot: float) -> float:
        """Kinetic + gravity + stored fold energy (J): conserved without damping."""
        m, v, _, _ = self._inertia_at(min(max(p, 0.0), 1.0))
        stored = sum(count * self.law.released_energy(beta) for count, beta, _ in self.fold_rotations(p))
        return 0.5 * m * p_dot * p_dot + v + stored


def build_step_model(module: Module, scheme, step: int, properties: PrototypeProperties,
                     nodes: int = GRID_NODES) -> ReleaseStepModel:
    """The model of release step `step` of `scheme`: m(p) and V(p) sampled on `nodes` progress
    values and splined. Squares outside the step stay where the scheme has them, carried along
    where the z-stacking moves them."""
    if not 0 <= step < len(scheme):
        raise ValueError(f"step must be in [0, {len(scheme) - 1}], got {step}")
    if nodes < 4:
        raise ValueError(f"nodes must be >= 4, got {nodes}")
    grid = np.linspace(0.0, 1.0, nodes)
    offset, at, weights = _difference_stencil(grid, DIFFERENCE_STEP)
    points = module_from_progress(module, *scheme_progress(module, scheme, step, at)).points  # (nodes, 3, N, 8, 3)
    velocity = np.einsum("gs,gsnkc->gnkc", weights, points)
    position = points[np.arange(nodes), -offset]
    longeron, batten = properties.longeron_mass_per_length, properties.batten_mass_per_length
    rods = [(pair, longeron) for pair in LONGERON_SEGMENTS] + [(pair, share * batten) for pair, share in BATTENS]
    mass = np.zeros(nodes)
    height_moment = np.zeros(nodes)  # sum of mass x z
    for (start, end), per_length in rods:
        p_pos, q_pos = position[..., _I[start], :], position[..., _I[end], :]
        p_vel, q_vel = velocity[..., _I[start], :], velocity[..., _I[end], :]
        rod_mass = per_length * np.linalg.norm(q_pos[0] - p_pos[0], axis=-1)  # per square, rigid
        mass += np.sum(rod_mass * np.sum(p_vel * p_vel + p_vel * q_vel + q_vel * q_vel, axis=-1), axis=-1) / 3
        height_moment += np.sum(rod_mass * (p_pos[..., 2] + q_pos[..., 2]) / 2, axis=-1)
    # Connectors sit at fixed fractions of the diagonal batten from D to C.
    c_pos, d_pos = position[..., _I["C"], :], position[..., _I["D"], :]
    c_vel, d_vel = velocity[..., _I["C"], :], velocity[..., _I["D"], :]
    batten_length = np.linalg.norm(c_pos[0] - d_pos[0], axis=-1)
    for sign in (-1.0, 1.0):
        fraction = (1 + sign * module.joint_spacing / batten_length) / 2
        speed = d_vel + fraction[:, None] * (c_vel - d_vel)
        mass += properties.connector_mass_kg * np.sum(speed * speed, axis=(-1, -2))
        height_moment += properties.connector_mass_kg * np.sum(d_pos[..., 2] + fraction * (c_pos - d_pos)[..., 2], axis=-1)
    release = scheme[step]
    inertia = CubicSpline(grid, np.stack([mass, properties.gravity_m_s2 * height_moment], axis=-1), axis=0)
    folds = {kind: sum(square_folds(module.squares[sq - 1], kind, properties) for sq in squares)
             for kind, squares in (("full", release.full), ("partial", release.partial))}
    return ReleaseStepModel(step, tuple(sorted(release.squares)), folds["full"], folds["partial"], inertia,
                            properties.fold_law, properties.hinge_damping_nms_per_rad)
