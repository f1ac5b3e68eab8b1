"""Release dynamics with one degree of freedom per released square, coupled as the structure is.

Each released square k has its own fold progress p_k (0 held, 1 flat); squares outside the step
stay where the scheme has them. The squares couple through the z-stacking (square k stands on
the L2 edge of square k+1, so an outer square's motion carries every inner one vertically), the
tension-only cords (O to D of square 1, and between the connectors of adjacent squares: stiff
springs once longer than their rest length, the longer of their flat length and their distance
in the kinematic star, where the kinematics already stretches some by millimetres that the
cords' and connectors' compliance must take without preload) and, optionally, the cord retractor, which pulls the
outermost square's outer connector outward along the diagonal. Every point of every square moves
with x(p) = local_k(p_k) + z offsets of the squares outside it, so the kinetic energy is
T = 1/2 xdot' W xdot with W the constant mass weights of the rods (uniform rod P-Q: mass/6 of
[[2, 1], [1, 2]]) and connectors, and Lagrange's equations read
M(p) pddot = Q - J' W (d2x/dp2 : pdot pdot), M = J' W J, J = dx/dp.
A released square latches at p_k = 1 and stays flat; the step has latched when all have. With
one released square, no cord taut and no retractor this is the one-DOF model of .model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from ..kinematics.module import (Module, attachment_distance, connectors, cord_attachment, cord_lengths,
                                 joint_distances, module_from_progress, scheme_progress)
from ..kinematics.strip import POINT_NAMES, SQRT2
from .integrate import DENSE_SAMPLE_S, HORIZON_S
from .model import full_fold_rotation, partial_fold_rotation, square_folds, square_rods
from .properties import PrototypeProperties

_I = {name: i for i, name in enumerate(POINT_NAMES)}
_C, _D, _F = _I["C"], _I["D"], _I["F"]
INNER, OUTER = len(POINT_NAMES), len(POINT_NAMES) + 1
"""Indices of the two strip-cord connectors, appended to each square's key points."""
GRID_NODES = 257
"""Progress values each square's local points are sampled at for their spline."""
CORDS_PER_HALF_STRIP = 0.5
"""Each diagonal cord lies on the diagonal plane, shared by the two half-strips that meet there."""


def _weights(rods, properties: PrototypeProperties, points: np.ndarray):
    """(W, lumped masses) of one square's key points and connectors (`points`, flat, (10, 3)) with
    its `rods` (model.square_rods): T = 1/2 sum W_ij v_i . v_j, and the masses gravity acts on at each point."""
    size = len(POINT_NAMES) + 2
    weights, lumped = np.zeros((size, size)), np.zeros(size)
    for (start, end), per_length in rods:
        i, j = _I[start], _I[end]
        mass = per_length * float(np.linalg.norm(points[j] - points[i]))
        weights[np.ix_([i, j], [i, j])] += mass / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
        lumped[[i, j]] += mass / 2
    for index in (INNER, OUTER):
        weights[index, index] += properties.connector_mass_kg
        lumped[index] += properties.connector_mass_kg
    return weights, lumped


def _with_connectors(module: Module, points: np.ndarray) -> np.ndarray:
    """Key points (..., 8, 3) with the inner and outer connector appended (..., 10, 3)."""
    inner, outer = connectors(module, points)
    return np.concatenate([points, inner[..., None, :], outer[..., None, :]], axis=-2)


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


@dataclass(frozen=True)
class CoupledStepModel:
    """One release step with a coordinate per released square (per half-strip of one arm)."""

    module: Module
    released: tuple[int, ...]  # 0-based square index of each coordinate
    kinds: tuple[str, ...]  # "full" or "partial" per coordinate
    base_points: np.ndarray  # (N, 10, 3) every square with connectors at the step's start
    splines: tuple  # per coordinate: CubicSpline of its square's points, (10, 3), the others at start
    weights: tuple  # per square: (W, lumped masses)
    folds: tuple[float, ...]  # longeron folds per coordinate
    properties: PrototypeProperties
    cords: tuple  # (kind "od" or "jd", pair index, flat length m, stiffness N/m) per cord
    retractor: Retractor | None

    @property
    def dof(self) -> int:
        return len(self.released)

    def __post_init__(self):
        # Plain arrays for the thousands of right-hand-side calls: spline pieces and the block
        # diagonal of every square's weights over its 30 coordinates.
        object.__setattr__(self, "_pieces", [(spline.x, np.moveaxis(spline.c, 0, 1)) for spline in self.splines])
        blocks = [np.kron(weights, np.eye(3)) for weights, _ in self.weights]
        size = sum(b.shape[0] for b in blocks)
        matrix = np.zeros((size, size))
        for k, block in enumerate(blocks):
            matrix[k * block.shape[0]:(k + 1) * block.shape[0], k * block.shape[0]:(k + 1) * block.shape[0]] = block
        object.__setattr__(self, "_weight_matrix", matrix)
        object.__setattr__(self, "_lumped_z", np.concatenate([np.kron(lumped, [0.0, 0.0, 1.0]) for _, lumped in self.weights]))
        object.__setattr__(self, "_law", self.properties.fold_law(self.module.section))

    def _own(self, a: int, p: float):
        """(value, first, second derivative) of coordinate a's square points at p."""
        x, coefficients = self._pieces[a]
        index = min(max(int(np.searchsorted(x, p, side="right")) - 1, 0), len(x) - 2)
        h = p - x[index]
        c3, c2, c1, c0 = coefficients[index]
        return ((c3 * h + c2) * h + c1) * h + c0, (3 * c3 * h + 2 * c2) * h + c1, 6 * c3 * h + 2 * c2

    def kinematics(self, p: np.ndarray):
        """(points (N, 10, 3), J (dof, N, 10, 3), curvature terms (dof, N, 10, 3)) at p: the
        positions, dx/dp_a and d2x/dp_a^2 (every cross derivative vanishes: the z offsets add)."""
        p = np.clip(np.asarray(p, dtype=float), 0.0, 1.0)
        points = self.base_points.copy()
        jac = np.zeros((self.dof, *points.shape))
        curv = np.zeros_like(jac)
        for a, k in enumerate(self.released):
            value, first, second = self._own(a, float(p[a]))
            delta = value - self.base_points[k]
            points[k] += delta
            points[:k, :, 2] += delta[_F, 2]  # the squares inside stand on its L2 edge
            for derivative, target in ((first, jac), (second, curv)):
                target[a, k] = derivative
                target[a, :k, :, 2] = derivative[_F, 2]
        return points, jac, curv

    def _cord_terms(self, points, jac):
        """(potential, generalized force (dof,)) of the taut cords and the retractor."""
        energy, force = 0.0, np.zeros(self.dof)
        origin = cord_attachment(self.module)
        for kind, pair, length, stiffness in self.cords:
            if kind == "od":
                vector, rate = points[0, _D] - origin, jac[:, 0, _D]
            else:
                vector = points[pair + 1, INNER] - points[pair, OUTER]
                rate = jac[:, pair + 1, INNER] - jac[:, pair, OUTER]
            distance = float(np.linalg.norm(vector))
            stretch = distance - length
            if stretch > 0:
                energy += 0.5 * stiffness * stretch * stretch
                force -= stiffness * stretch * (rate @ vector) / distance
        if self.retractor is not None:
            radius = SQRT2 * points[-1, OUTER, 0]
            energy += CORDS_PER_HALF_STRIP * self.retractor.potential(radius)
            force += CORDS_PER_HALF_STRIP * self.retractor.tension(radius) * SQRT2 * jac[:, -1, OUTER, 0]
        return energy, force

    def _fold_rows(self, a: int, p: float):
        rotation = full_fold_rotation if self.kinds[a] == "full" else partial_fold_rotation
        return rotation(min(max(p, 0.0), 1.0))

    def acceleration(self, p: np.ndarray, p_dot: np.ndarray, free: np.ndarray) -> np.ndarray:
        """pddot of the free coordinates (the others held: latched or at the star)."""
        points, jac, curv = self.kinematics(p)
        flat_jac = jac.reshape(self.dof, -1)
        weighted = flat_jac @ self._weight_matrix
        mass = weighted @ flat_jac.T
        bias = weighted @ (p_dot * p_dot @ curv.reshape(self.dof, -1))
        gravity = self.properties.gravity_m_s2 * (flat_jac @ self._lumped_z)
        _, force = self._cord_terms(points, jac)
        force = force - gravity - bias
        law, damping = self._law, self.properties.hinge_damping_nms_per_rad
        for a in range(self.dof):
            beta, slope = self._fold_rows(a, p[a])
            force[a] += self.folds[a] * (law.moment(beta) * -slope - damping * slope * slope * p_dot[a])
        result = np.zeros(self.dof)
        if free.any():
            result[free] = np.linalg.solve(mass[np.ix_(free, free)], force[free])
        return result

    def energy(self, p: np.ndarray, p_dot: np.ndarray) -> float:
        """Kinetic + gravity + fold + cord + retractor energy (J): conserved without damping."""
        points, jac, _ = self.kinematics(p)
        velocity = p_dot @ jac.reshape(self.dof, -1)
        kinetic = 0.5 * velocity @ self._weight_matrix @ velocity
        potential = self.properties.gravity_m_s2 * float(points.reshape(-1) @ self._lumped_z)
        law = self._law
        stored = sum(self.folds[a] * law.released_energy(self._fold_rows(a, p[a])[0]) for a in range(self.dof))
        return kinetic + potential + stored + self._cord_terms(points, jac)[0]


def build_coupled_model(module: Module, scheme, step: int, properties: PrototypeProperties,
                        cords: bool = True, retractor: bool = False, nodes: int = GRID_NODES) -> CoupledStepModel:
    """The model of release step `step`: a coordinate per square it releases; `cords` adds the
    tension-only cords, `retractor` the retractor's pull (properties give both)."""
    if not 0 <= step < len(scheme):
        raise ValueError(f"step must be in [0, {len(scheme) - 1}], got {step}")
    partial, full = scheme_progress(module, scheme, step, 0.0)
    release = scheme[step]
    released = tuple(sorted(sq - 1 for sq in release.squares))
    kinds = tuple("full" if k + 1 in release.full else "partial" for k in released)
    grid = np.linspace(0.0, 1.0, nodes)
    base_points = _with_connectors(module, module_from_progress(module, partial, full).points)
    splines = []
    for k, kind in zip(released, kinds):
        moving_partial, moving_full = np.repeat(partial[None], nodes, 0), np.repeat(full[None], nodes, 0)
        (moving_partial if kind == "partial" else moving_full)[:, k] = grid
        points = _with_connectors(module, module_from_progress(module, moving_partial, moving_full).points)
        splines.append(CubicSpline(grid, points[:, k], axis=0))
    n = module.n
    flat = _with_connectors(module, module_from_progress(module, np.ones(n), np.ones(n)).points)
    weights = tuple(_weights(square_rods(module.squares[k], module.section, properties), properties, flat[k])
                    for k in range(n))
    folds = tuple(square_folds(module.squares[k], kind, module.section) for k, kind in zip(released, kinds))
    terms = []
    if cords:
        folded = module_from_progress(module, np.zeros(n), np.zeros(n)).points
        for kind, flat_lengths, star_lengths in (("od", [cord_lengths(module)[0]], [attachment_distance(module, folded)]),
                                                 ("jd", cord_lengths(module)[1], joint_distances(module, folded))):
            for pair, (length, star) in enumerate(zip(flat_lengths, star_lengths)):
                rest = max(float(length), float(star))
                terms.append((kind, pair, rest, CORDS_PER_HALF_STRIP * properties.cord_axial_stiffness_n / rest))
    pull = None
    if retractor:
        folded = _with_connectors(module, module_from_progress(module, np.zeros(n), np.zeros(n)).points)
        pull = Retractor(properties.retractor_tension_star_n, properties.retractor_tension_flat_n,
                         float(SQRT2 * folded[-1, OUTER, 0]), float(SQRT2 * flat[-1, OUTER, 0]))
    return CoupledStepModel(module, released, kinds, base_points, tuple(splines), weights, folds, properties,
                            tuple(terms), pull)


@dataclass(frozen=True)
class CoupledHistory:
    """p_a(t), pdot_a(t) of every coordinate of a release step from release (t = 0)."""

    t: np.ndarray
    p: np.ndarray  # (samples, dof)
    p_dot: np.ndarray
    latch_s: tuple[float, ...]  # per coordinate; inf where it did not latch

    def __post_init__(self):
        object.__setattr__(self, "_curve", CubicHermiteSpline(self.t, self.p, self.p_dot, axis=0))

    @property
    def latched(self) -> bool:
        return all(math.isfinite(t) for t in self.latch_s)

    @property
    def time_to_latch_s(self) -> float:
        """When the last of the step's squares latched; inf if one did not."""
        return max(self.latch_s)

    def progress(self, elapsed_s) -> np.ndarray:
        """(..., dof) progress at times since release, held at the end of the history."""
        elapsed = np.clip(np.asarray(elapsed_s, dtype=float), 0.0, self.t[-1])
        return np.clip(self._curve(elapsed), 0.0, 1.0)


def integrate_coupled(model: CoupledStepModel, rtol: float = 1e-8, horizon_s: float = HORIZON_S,
                      solver: str = "LSODA") -> CoupledHistory:
    """Integrate from rest at the star: a coordinate reaching 1 latches (held flat from then on),
    one falling back to 0 rests there while its net drive does not open it; the step ends when
    every coordinate is latched or at rest, or at the horizon. LSODA switches to a stiff method
    while a cord is taut."""
    dof = model.dof
    y = np.zeros(2 * dof)
    free = np.ones(dof, dtype=bool)
    latch = [math.inf] * dof
    t0, times, states = 0.0, [np.zeros(1)], [y[None, :]]

    def rhs(_t, state):
        accel = model.acceleration(state[:dof], state[dof:], free)
        return np.concatenate([np.where(free, state[dof:], 0.0), accel])

    while free.any() and t0 < horizon_s:
        events = []
        for a in np.flatnonzero(free):
            def reach(_t, state, a=a):
                return state[a] - 1.0
            def fall(_t, state, a=a):
                return state[a] + 1e-12
            reach.terminal, reach.direction = True, 1.0
            fall.terminal, fall.direction = True, -1.0
            events += [reach, fall]
        sol = solve_ivp(rhs, (t0, horizon_s), y, method=solver, rtol=rtol, atol=rtol * 1e-2, events=events,
                        dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"{solver} failed: {sol.message}")
        grid = np.append(np.arange(t0, sol.t[-1], DENSE_SAMPLE_S)[1:], sol.t[-1])
        times.append(grid)
        states.append(sol.sol(grid).T)
        t0, y = float(sol.t[-1]), sol.y[:, -1].copy()
        if sol.status != 1:
            break
        for index, hit in enumerate(sol.t_events):
            if hit.size:
                a = np.flatnonzero(free)[index // 2]
                y[a], y[dof + a] = (1.0, 0.0) if index % 2 == 0 else (0.0, 0.0)
                if index % 2 == 0:
                    latch[a] = t0
                free[a] = False
        at_rest = ~free & (y[:dof] <= 0.0)
        if at_rest.any():  # a square back at the star opens again where its drive does
            trial = free | at_rest
            reopen = at_rest & (model.acceleration(y[:dof], y[dof:], trial) > 0)
            free |= reopen
        states[-1][-1] = y
    t = np.concatenate(times)
    state = np.concatenate(states)
    return CoupledHistory(t, state[:, :dof], state[:, dof:], tuple(latch))
