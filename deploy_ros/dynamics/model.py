"""Reduced-order model of one release step: one degree of freedom for the released group.

The coordinate is the group's common fold progress p (0 held, 1 flat), the path parameter of
deploy_ros.kinematics.module (full phase phi = pi/2 (1 - p), partial theta = pi/4 (1 + p)). With
the panels between folds rigid, T = m(p) pdot^2 / 2, where the generalized mass m(p) sums each
rod's kinetic energy from the kinematic velocities d(points)/dp of its ends (a uniform rod between
P and Q moving rigidly has T = mass (|P'|^2 + P'.Q' + |Q'|^2) pdot^2 / 6), plus the connectors.
d(points)/dp comes from second-order central differences of the closed-form module kinematics.
Lagrange's equation gives m pddot + m'(p) pdot^2 / 2 = Q(p, pdot) with Q the fold moments through
d(beta)/dp, the bent diagonal battens' elastic moment (dynamics.batten), hinge damping and gravity.
A step whose path jams (kinematics.clearance.contact_progress) stops there: the strips in contact
take the motion inelastically (integrate). Everything is per half-strip: the 1/8-symmetric model of
each square (4-fold and mirror symmetry), since the other seven halves add equal terms to m and Q.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..kinematics.clearance import contact_progress
from ..kinematics.module import Module, connectors, module_from_progress, scheme_progress
from ..kinematics.methods import psi_rate
from ..kinematics.section import LongeronSection
from ..kinematics.strip import POINT_NAMES, phi_from_psi, psi_from_phi, strip_members
from .batten import batten_bending
from .properties import FoldMomentLaw, PrototypeProperties

_I = {name: i for i, name in enumerate(POINT_NAMES)}
TRANSVERSE_BATTEN_SHARE = 0.5
"""A half-strip owns half the transverse batten AF on the strip's mid-plane (the mirror half-strip the rest)."""


def square_rods(square, section: LongeronSection, properties: PrototypeProperties) -> list[tuple[tuple[str, str], float]]:
    """Every rod of one half-strip of `square` with its mass per length: the longeron segments,
    the diagonal batten (one or two segments) and its share of the transverse batten."""
    members = strip_members(square.geometry)
    longeron, batten = properties.longeron_mass_per_length(section), properties.batten_mass_per_length
    return ([(pair, longeron) for pair in members.longerons] + [(pair, batten) for pair in members.diagonal_batten]
            + [(("A", "F"), TRANSVERSE_BATTEN_SHARE * batten)])


def longeron_folds(beyond_l1_m: float, beyond_l2_m: float, section: LongeronSection) -> float:
    """Longeron folds a fold line drives: one per longeron whose end lies half a fold arc (the
    flange's transverse radius times the star rotation, ref. 4) or more beyond the line, in
    proportion where less (LongeronSection.fold_share): a fold at the tip of a longeron forms
    half there, and the diagonal batten takes the rest (dynamics.batten)."""
    return section.fold_share(beyond_l1_m) + section.fold_share(beyond_l2_m)


def square_folds(square, kind: str, section: LongeronSection) -> float:
    """Longeron folds of one half-strip of `square` (a SquareLoop) released in phase `kind`
    ("full": the constrained fold BE; "partial": the inner fold B'E', with B'B = E'E beyond it)."""
    geometry = square.geometry
    if kind == "full":
        return longeron_folds(geometry.lc, geometry.le, section)
    spacing = geometry.d2 - geometry.d1
    return longeron_folds(spacing, spacing, section)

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
    batten_stiffness: float = 0.0  # N m/rad of the released squares' bent diagonal battens (dynamics.batten)
    contact_progress: float | None = None  # where the step's path jams (kinematics.clearance), None if clear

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
        if self.batten_stiffness:
            beta, slope = full_fold_rotation(p)
            force -= self.batten_stiffness * beta * slope
        return (force - 0.5 * dm * p_dot * p_dot) / m

    def energy(self, p: float, p_dot: float) -> float:
        """Kinetic + gravity + stored fold energy (J): conserved without damping."""
        m, v, _, _ = self._inertia_at(min(max(p, 0.0), 1.0))
        stored = sum(count * self.law.released_energy(beta) for count, beta, _ in self.fold_rotations(p))
        if self.batten_stiffness:
            stored += 0.5 * self.batten_stiffness * full_fold_rotation(p)[0] ** 2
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
    mass = np.zeros(nodes)
    height_moment = np.zeros(nodes)  # sum of mass x z
    for k, square in enumerate(module.squares):
        for (start, end), per_length in square_rods(square, module.section, properties):
            p_pos, q_pos = position[..., k, _I[start], :], position[..., k, _I[end], :]
            p_vel, q_vel = velocity[..., k, _I[start], :], velocity[..., k, _I[end], :]
            rod_mass = per_length * float(np.linalg.norm(q_pos[0] - p_pos[0]))  # rigid
            mass += rod_mass * np.sum(p_vel * p_vel + p_vel * q_vel + q_vel * q_vel, axis=-1) / 3
            height_moment += rod_mass * (p_pos[..., 2] + q_pos[..., 2]) / 2
    # The connectors are an affine mean of the key points, so their velocities are the same mean of the points'.
    for place, speed in zip(connectors(module, position), connectors(module, velocity)):
        mass += properties.connector_mass_kg * np.sum(speed * speed, axis=(-1, -2))
        height_moment += properties.connector_mass_kg * np.sum(place[..., 2], axis=-1)
    release = scheme[step]
    inertia = CubicSpline(grid, np.stack([mass, properties.gravity_m_s2 * height_moment], axis=-1), axis=0)
    folds = {kind: sum(square_folds(module.squares[sq - 1], kind, module.section) for sq in squares)
             for kind, squares in (("full", release.full), ("partial", release.partial))}
    battens = sum(batten_bending(module.squares[sq - 1].geometry, module.section, properties).stiffness_nm_per_rad
                  for sq in release.full)
    return ReleaseStepModel(step, tuple(sorted(release.squares)), folds["full"], folds["partial"], inertia,
                            properties.fold_law(module.section), properties.hinge_damping_nms_per_rad,
                            battens, contact_progress(module, scheme, step))
