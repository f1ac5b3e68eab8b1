"""Every term of a release step's dynamics, each in one place: the one-DOF model (.model) samples
them along its shared path, the per-square model (.coupled) evaluates them as it integrates.

Points are a module's key points with its two strip-cord connectors appended (with_connectors,
(..., N, 10, 3)); everything is per half-strip (the 1/8-symmetric model of each square). With
J = dx/dp (dof, N, 10, 3) for coordinates p, a load's generalized force is J' F. The terms:
- mass: the rods (longeron segments, diagonal batten, half the transverse batten), the sheet over
  the panels (consistent triangle mass: W_ii = m/6, W_ij = m/12) and the connectors, as constant
  weights W (T = 1/2 xdot' W xdot) and the masses gravity acts on at each point (rod and triangle
  masses lumped equally at their corners: exact for a potential linear in z);
- weight and offload: gravity along -z, and a constant-force offload lifting a share of every
  element's weight (dynamics.environment);
- drag: quadratic, on each panel normal to it, F = -1/2 rho C_d A |v_n| v_n n from the normal
  velocity of the centroid of each of DRAG_SUBDIVISION-fold subdivided panel triangles (a plate
  turning about an edge has a normal velocity linear across it, which one centroid per panel
  triangle would under-count by up to half);
- retractor: the cord retractor pulling the outermost square's outer connector outward along the
  diagonal, its tension linear in that connector's radius;
- cords: tension-only springs of EA/L once longer than their rest length (.coupled only: with one
  shared progress no cord goes taut);
- folds: the longeron folds a coordinate opens (the fold law's opening branch), the outer fold BE
  a partial phase forms (the forming branch up to the snap, then the fold's plateau), hinge
  damping on each, and the diagonal battens bent by BE's rotation (dynamics.batten).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kinematics.module import (Module, attachment_distance, connectors, cord_attachment, cord_lengths,
                                 joint_distances, module_from_progress)
from ..kinematics.methods import psi_rate
from ..kinematics.section import LongeronSection
from ..kinematics.strip import POINT_NAMES, SQRT2, phi_from_psi, psi_from_phi, strip_members
from .batten import batten_bending
from .environment import Environment
from .properties import FoldMomentLaw, PrototypeProperties

INDEX = {name: i for i, name in enumerate(POINT_NAMES)}
INNER, OUTER = len(POINT_NAMES), len(POINT_NAMES) + 1
"""Indices of the inner and outer strip-cord connector, appended to each square's key points."""
POINTS_PER_SQUARE = len(POINT_NAMES) + 2
TRANSVERSE_BATTEN_SHARE = 0.5
"""A half-strip owns half the transverse batten AF on the strip's mid-plane (the mirror half-strip the rest)."""
CORDS_PER_HALF_STRIP = 0.5
"""Each diagonal cord lies on the diagonal plane, shared by the two half-strips that meet there."""
DRAG_SUBDIVISION = 3
"""Each panel triangle is split 4^3 = 64 times for the drag: the edge-hinged plate's drag moment within 0.4 %."""


def with_connectors(module: Module, points: np.ndarray) -> np.ndarray:
    """Key points (..., N, 8, 3) with the inner and outer connector appended (..., N, 10, 3)."""
    inner, outer = connectors(module, points)
    return np.concatenate([points, inner[..., None, :], outer[..., None, :]], axis=-2)


def module_points(module: Module, partial, full) -> np.ndarray:
    """with_connectors of the module at per-square progress (..., N)."""
    return with_connectors(module, module_from_progress(module, partial, full).points)


def square_rods(square, section: LongeronSection, properties: PrototypeProperties) -> list[tuple[tuple[str, str], float]]:
    """Every rod of one half-strip of `square` with its mass per length: the longeron segments,
    the diagonal batten (one or two segments) and its share of the transverse batten."""
    members = strip_members(square.geometry)
    longeron, batten = properties.longeron_mass_per_length(section), properties.batten_mass_per_length
    return ([(pair, longeron) for pair in members.longerons] + [(pair, batten) for pair in members.diagonal_batten]
            + [(("A", "F"), TRANSVERSE_BATTEN_SHARE * batten)])


def sheet_triangles(square) -> tuple[tuple[int, int, int], ...]:
    """The panels of one half-strip as triangles of key-point indices (the sheet covers them)."""
    return tuple(tuple(INDEX[name] for name in fan) for fan in strip_members(square.geometry).fans)


def _area(points: np.ndarray, triangle) -> float:
    a, b, c = (points[i] for i in triangle)
    return 0.5 * float(np.linalg.norm(np.cross(b - a, c - a)))


@dataclass(frozen=True)
class SquareMass:
    """One half-strip's inertia: T = 1/2 sum W_ij v_i . v_j over its points and connectors, the
    masses gravity acts on at each point, and the mass (kg) of rods, sheet and connectors."""

    weights: np.ndarray  # (10, 10)
    lumped: np.ndarray  # (10,)
    rods_kg: float
    sheet_kg: float
    connectors_kg: float


def square_mass(square, section: LongeronSection, properties: PrototypeProperties, flat: np.ndarray) -> SquareMass:
    """The inertia of one half-strip of `square` from its flat points (10, 3): rigid rods (uniform
    rod P-Q: mass/6 [[2, 1], [1, 2]]), the sheet's triangles (mass/12 [[2, 1, 1], [1, 2, 1],
    [1, 1, 2]]) and the two connectors as point masses."""
    weights, lumped = np.zeros((POINTS_PER_SQUARE,) * 2), np.zeros(POINTS_PER_SQUARE)
    rods = sheet = 0.0
    for (start, end), per_length in square_rods(square, section, properties):
        i, j = INDEX[start], INDEX[end]
        mass = per_length * float(np.linalg.norm(flat[j] - flat[i]))
        weights[np.ix_([i, j], [i, j])] += mass / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
        lumped[[i, j]] += mass / 2
        rods += mass
    for triangle in sheet_triangles(square):
        mass = properties.sheet_areal_density_kg_m2 * _area(flat, triangle)
        weights[np.ix_(triangle, triangle)] += mass / 12 * (np.ones((3, 3)) + np.eye(3))
        lumped[list(triangle)] += mass / 3
        sheet += mass
    for index in (INNER, OUTER):
        weights[index, index] += properties.connector_mass_kg
        lumped[index] += properties.connector_mass_kg
    return SquareMass(weights, lumped, rods, sheet, 2 * properties.connector_mass_kg)


@dataclass(frozen=True)
class Weight:
    """Gravity along -z on every lumped mass, and the offload lifting `offload` of it."""

    gravity_m_s2: float
    offload: float
    lumped_z: np.ndarray  # (N * 10 * 3,): lumped masses on the z components of the flattened points

    def potentials(self, points: np.ndarray) -> tuple[float, float]:
        """(gravity, offload) potential energy (J) of flattened module points."""
        height_moment = float(points.reshape(-1) @ self.lumped_z)
        return self.gravity_m_s2 * height_moment, -self.offload * self.gravity_m_s2 * height_moment

    def force(self, flat_jac: np.ndarray) -> np.ndarray:
        """Generalized force (dof,) of weight and offload together for J flattened (dof, N * 10 * 3)."""
        return -(1.0 - self.offload) * self.gravity_m_s2 * (flat_jac @ self.lumped_z)


def weight_of(environment: Environment, properties: PrototypeProperties, masses) -> Weight:
    """The Weight of squares of `masses` (SquareMass each) in `environment`."""
    return Weight(environment.gravity_m_s2, properties.offload_fraction if environment.offload else 0.0,
                  np.concatenate([np.kron(part.lumped, [0.0, 0.0, 1.0]) for part in masses]))


@dataclass(frozen=True)
class PanelDrag:
    """Quadratic drag on the panels: per sub-triangle, its area (m^2), the corners of its panel
    triangle (point indices into the flattened (N * 10) points) and its centroid's barycentric
    weights on those corners."""

    coefficient: float  # 1/2 rho C_d (kg/m^3)
    corners: np.ndarray  # (triangles, 3)
    areas: np.ndarray  # (triangles,) of each sub-triangle of the triangle
    barycentric: np.ndarray  # (sub, 3)

    def _normal_rates(self, points: np.ndarray, jac: np.ndarray) -> np.ndarray:
        """d(normal velocity)/dp of every sub-triangle's centroid (dof, triangles, sub)."""
        flat = points.reshape(-1, 3)
        a, b, c = (flat[self.corners[:, k]] for k in range(3))
        normal = np.cross(b - a, c - a)
        normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
        rates = jac.reshape(jac.shape[0], -1, 3)[:, self.corners]  # (dof, triangles, 3 corners, 3)
        corner_normal = np.einsum("dtkc,tc->dtk", rates, normal)
        return corner_normal @ self.barycentric.T

    def force(self, points: np.ndarray, jac: np.ndarray, p_dot: np.ndarray) -> np.ndarray:
        """Generalized drag force (dof,) at rates p_dot."""
        if not self.coefficient or not self.corners.size:
            return np.zeros(jac.shape[0])
        rates = self._normal_rates(points, jac)
        normal_velocity = np.einsum("d,dts->ts", p_dot, rates)
        pressure = -self.coefficient * np.abs(normal_velocity) * normal_velocity * self.areas[:, None]
        return np.einsum("ts,dts->d", pressure, rates)


def panel_drag(module: Module, masses_flat: np.ndarray, environment: Environment,
               properties: PrototypeProperties, subdivision: int = DRAG_SUBDIVISION) -> PanelDrag:
    """The drag of every square's panels in `environment` (flat points (N, 10, 3) give the areas)."""
    corners, areas = [], []
    for k, square in enumerate(module.squares):
        for triangle in sheet_triangles(square):
            area = _area(masses_flat[k], triangle)
            if area > 0:
                corners.append([k * POINTS_PER_SQUARE + i for i in triangle])
                areas.append(area)
    barycentric = subdivided_centroids(subdivision)
    return PanelDrag(0.5 * environment.air_density_kg_m3 * properties.drag_coefficient,
                     np.array(corners, dtype=int).reshape(-1, 3), np.array(areas) / len(barycentric), barycentric)


def subdivided_centroids(levels: int) -> np.ndarray:
    """Barycentric coordinates (4^levels, 3) of the centroids of a triangle split `levels` times
    at its edge midpoints (equal areas)."""
    triangles = [np.eye(3)]
    for _ in range(levels):
        split = []
        for t in triangles:
            ab, bc, ca = (t[0] + t[1]) / 2, (t[1] + t[2]) / 2, (t[2] + t[0]) / 2
            split += [np.array([t[0], ab, ca]), np.array([ab, t[1], bc]), np.array([ca, bc, t[2]]),
                      np.array([ab, bc, ca])]
        triangles = split
    return np.array([t.mean(axis=0) for t in triangles])


@dataclass(frozen=True)
class Retractor:
    """The cord retractor's pull on each diagonal cord, linear in the outermost outer connector's
    radius r between its star value (tension_star_n) and its flat value (tension_flat_n)."""

    tension_star_n: float
    tension_flat_n: float
    radius_star_m: float
    radius_flat_m: float

    def _s(self, r: float) -> float:
        return (self.radius_flat_m - r) / (self.radius_flat_m - self.radius_star_m)

    def tension(self, r: float) -> float:
        """Cord tension (N) at outer-connector radius r."""
        return self.tension_flat_n + (self.tension_star_n - self.tension_flat_n) * self._s(r)

    def potential(self, r: float) -> float:
        """V with dV/dr = -tension (J, zero at flat): the retractor's stored energy."""
        s = self._s(r)
        span = self.radius_flat_m - self.radius_star_m
        return span * (self.tension_flat_n * s + 0.5 * (self.tension_star_n - self.tension_flat_n) * s * s)

    @staticmethod
    def radius(points: np.ndarray) -> float:
        """Radius of the outermost square's outer connector (on the diagonal plane x = y)."""
        return float(SQRT2 * points[-1, OUTER, 0])

    def pull(self, points: np.ndarray) -> np.ndarray:
        """The force (N, 3) one half-strip's share of the retractor puts on that connector."""
        return CORDS_PER_HALF_STRIP * self.tension(self.radius(points)) * np.array([1.0, 1.0, 0.0]) / SQRT2

    def terms(self, points: np.ndarray, jac: np.ndarray) -> tuple[float, np.ndarray]:
        """(potential, generalized force (dof,)) per half-strip."""
        radius = self.radius(points)
        return (CORDS_PER_HALF_STRIP * self.potential(radius),
                CORDS_PER_HALF_STRIP * self.tension(radius) * SQRT2 * jac[:, -1, OUTER, 0])


def retractor(module: Module, properties: PrototypeProperties) -> Retractor:
    """The retractor of `module` with the properties' tensions, between its star and flat radii."""
    n = module.n
    star, flat = (module_points(module, np.full(n, value), np.full(n, value)) for value in (0.0, 1.0))
    return Retractor(properties.retractor_tension_star_n, properties.retractor_tension_flat_n,
                     Retractor.radius(star), Retractor.radius(flat))


@dataclass(frozen=True)
class Cord:
    """A tension-only diagonal cord: "od" from the attachment point O to D of square 1, or "jd"
    from the outer connector of square `pair` to the inner one of square `pair` + 1."""

    kind: str
    pair: int
    rest_length_m: float
    stiffness_n_per_m: float  # the half-strip's share

    def vector(self, points: np.ndarray, origin: np.ndarray) -> np.ndarray:
        """The cord's vector from its inner end to its outer end."""
        if self.kind == "od":
            return points[0, INDEX["D"]] - origin
        return points[self.pair + 1, INNER] - points[self.pair, OUTER]

    def rate(self, jac: np.ndarray) -> np.ndarray:
        """d(vector)/dp (dof, 3)."""
        if self.kind == "od":
            return jac[:, 0, INDEX["D"]]
        return jac[:, self.pair + 1, INNER] - jac[:, self.pair, OUTER]

    def tension(self, points: np.ndarray, origin: np.ndarray) -> float:
        """Tension (N) of the half-strip's share: 0 while slack."""
        return self.stiffness_n_per_m * max(float(np.linalg.norm(self.vector(points, origin))) - self.rest_length_m, 0.0)


def diagonal_cords(module: Module, properties: PrototypeProperties) -> tuple[Cord, ...]:
    """The module's cords, each resting at the longer of its flat length and its distance in the
    kinematic star (which already stretches some by millimetres: the cords' and connectors'
    compliance takes that without preload)."""
    n = module.n
    folded = module_from_progress(module, np.zeros(n), np.zeros(n)).points
    od_flat, jd_flat = cord_lengths(module)
    cords = []
    for kind, flat_lengths, star_lengths in (("od", [od_flat], [attachment_distance(module, folded)]),
                                             ("jd", jd_flat, joint_distances(module, folded))):
        for pair, (length, star) in enumerate(zip(flat_lengths, star_lengths)):
            rest = max(float(length), float(star))
            cords.append(Cord(kind, pair, rest, CORDS_PER_HALF_STRIP * properties.cord_axial_stiffness_n / rest))
    return tuple(cords)


def cord_terms(cords, module: Module, points: np.ndarray, jac: np.ndarray) -> tuple[float, np.ndarray]:
    """(stored energy, generalized force (dof,)) of the taut cords."""
    energy, force = 0.0, np.zeros(jac.shape[0])
    origin = cord_attachment(module)
    for cord in cords:
        vector = cord.vector(points, origin)
        distance = float(np.linalg.norm(vector))
        stretch = distance - cord.rest_length_m
        if stretch > 0:
            energy += 0.5 * cord.stiffness_n_per_m * stretch * stretch
            force -= cord.stiffness_n_per_m * stretch * (cord.rate(jac) @ vector) / distance
    return energy, force


# --- folds and battens -----------------------------------------------------------------------

def full_fold_rotation(p: float) -> tuple[float, float]:
    """(beta, d beta/dp) of the outer fold BE in the full phase: beta = psi at phi = pi/2 (1 - p), exact."""
    phi = 0.5 * math.pi * (1.0 - p)
    return float(psi_from_phi(phi)), -0.5 * math.pi * float(psi_rate(phi))


def partial_fold_rotation(p: float) -> tuple[float, float]:
    """(beta, d beta/dp) of the inner fold B'E' in the partial phase: 45 deg to straight."""
    return 0.25 * math.pi * (1.0 - p), -0.25 * math.pi


def forming_fold_rotation(p: float) -> tuple[float, float]:
    """(beta, d beta/dp) of the outer fold BE in the partial phase: it forms from straight to 45
    deg while B'E' opens (rigid panels conserve the total fold rotation)."""
    return 0.25 * math.pi * p, 0.25 * math.pi


def full_phase_kink_progress(law: FoldMomentLaw) -> float:
    """Progress where an opening outer fold leaves the plateau for the straight branch."""
    return 1.0 - 2.0 * float(phi_from_psi(law.kink_rotation)) / math.pi


def longeron_folds(beyond_l1_m: float, beyond_l2_m: float, section: LongeronSection) -> float:
    """Longeron folds a fold line drives: one per longeron whose end lies half a fold arc (the
    flange's transverse radius times the star rotation, ref. 4) or more beyond the line, in
    proportion where less (LongeronSection.fold_share): a fold at the tip of a longeron forms
    half there, and the diagonal batten takes the rest (dynamics.batten)."""
    return section.fold_share(beyond_l1_m) + section.fold_share(beyond_l2_m)


def outer_folds(square, section: LongeronSection) -> float:
    """Longeron folds at the outer fold BE of one half-strip of `square`."""
    return longeron_folds(square.geometry.lc, square.geometry.le, section)


def inner_folds(square, section: LongeronSection) -> float:
    """Longeron folds at the inner fold B'E' (B'B = E'E beyond it)."""
    spacing = square.geometry.d2 - square.geometry.d1
    return longeron_folds(spacing, spacing, section)


@dataclass(frozen=True)
class FoldDrive:
    """The folds and battens of the squares one coordinate moves (per half-strip), by phase:
    full: BE folds opening and the battens BE's rotation bends; partial: B'E' folds opening, BE
    folds forming and their battens. `snap_loss_j` is what the forming folds' snap takes."""

    law: FoldMomentLaw
    damping: float
    full: float = 0.0
    full_batten: float = 0.0  # N m/rad
    partial: float = 0.0
    forming: float = 0.0
    partial_batten: float = 0.0

    @property
    def snap_progress(self) -> float | None:
        """Progress where the forming folds reach the peak and snap (None: none form)."""
        return 4.0 * self.law.snap_rotation_rad / math.pi if self.forming else None

    @property
    def snap_loss_j(self) -> float:
        """Energy the forming folds lose at their snap: the straight branch's energy at the peak
        less the formed fold's at the same rotation."""
        beta = self.law.snap_rotation_rad
        return self.forming * (0.5 * self.law.stiffness * beta * beta - self.law.released_energy(beta))

    @property
    def kink_progress(self) -> tuple[float, ...]:
        """Progress values where an opening fold leaves the moment plateau (events to locate)."""
        kinks = []
        if self.full:
            kinks.append(full_phase_kink_progress(self.law))
        if self.partial:
            kinks.append(1.0 - 4.0 * self.law.kink_rotation / math.pi)
        return tuple(k for k in kinks if 0.0 < k < 1.0)

    def rows(self, p: float, formed: bool):
        """(what, count or stiffness, beta, d beta/dp) of every fold kind and batten at p."""
        p = min(max(p, 0.0), 1.0)
        rows = []
        if self.full or self.full_batten:
            beta, slope = full_fold_rotation(p)
            rows += [("opening", self.full, beta, slope), ("batten", self.full_batten, beta, slope)]
        if self.partial or self.forming or self.partial_batten:
            beta, slope = partial_fold_rotation(p)
            rows.append(("opening", self.partial, beta, slope))
            beta, slope = forming_fold_rotation(p)
            rows += [("formed" if formed else "forming", self.forming, beta, slope),
                     ("batten", self.partial_batten, beta, slope)]
        return [row for row in rows if row[1]]

    def _moment(self, what: str, amount: float, beta: float) -> float:
        """The moment (N m) resisting a rotation increase of one row: dE/d beta of its stored energy."""
        if what == "batten":
            return amount * beta
        return amount * (self.law.stiffness * beta if what == "forming" else self.law.moment(beta))

    def force(self, p: float, p_dot: float, formed: bool = False) -> tuple[float, float]:
        """(elastic generalized force, damping force) on the coordinate at p, p_dot: each row's
        -dE/d beta d beta/dp, and the hinge damping on every fold's rotation rate."""
        elastic = damping = 0.0
        for what, amount, beta, slope in self.rows(p, formed):
            elastic -= self._moment(what, amount, beta) * slope
            if what != "batten":
                damping -= amount * self.damping * slope * slope * p_dot
        return elastic, damping

    def stored(self, p: float, formed: bool = False) -> dict[str, float]:
        """Stored energy (J) by kind: "folds" (opening and formed), "forming" and "battens"."""
        stored = {"folds": 0.0, "forming": 0.0, "battens": 0.0}
        for what, amount, beta, _ in self.rows(p, formed):
            if what == "batten":
                stored["battens"] += 0.5 * amount * beta * beta
            elif what == "forming":
                stored["forming"] += 0.5 * amount * self.law.stiffness * beta * beta
            else:
                stored["folds"] += amount * self.law.released_energy(beta)
        return stored


def fold_drive(module: Module, squares_full, squares_partial, properties: PrototypeProperties) -> FoldDrive:
    """The FoldDrive of the 1-based squares a coordinate releases in their full or partial phase."""
    section = module.section
    squares = module.squares

    def batten(sq):
        return batten_bending(squares[sq - 1].geometry, section, properties).stiffness_nm_per_rad

    return FoldDrive(properties.fold_law(section), properties.hinge_damping_nms_per_rad,
                     full=sum(outer_folds(squares[sq - 1], section) for sq in squares_full),
                     full_batten=sum(batten(sq) for sq in squares_full),
                     partial=sum(inner_folds(squares[sq - 1], section) for sq in squares_partial),
                     forming=sum(outer_folds(squares[sq - 1], section) for sq in squares_partial),
                     partial_batten=sum(batten(sq) for sq in squares_partial))
