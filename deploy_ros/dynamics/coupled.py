"""Release dynamics with one degree of freedom per released square, coupled as the structure is.

Each released square k has its own fold progress p_k (0 held, 1 flat); squares outside the step
stay where the scheme has them. The squares couple through the z-stacking (square k stands on
the L2 edge of square k+1, so an outer square's motion carries every inner one vertically), the
tension-only cords (dynamics.loads.diagonal_cords) and, in a ground test, the cord retractor on
the outermost square. Every point of every square moves with x(p) = local_k(p_k) + z offsets of
the squares outside it, so the kinetic energy is T = 1/2 xdot' W xdot with W the constant mass
weights (loads.square_mass: rods, sheet, connectors), and Lagrange's equations read
M(p) pddot = Q - J' W (d2x/dp2 : pdot pdot), M = J' W J, J = dx/dp, with Q every load of
dynamics.loads (folds, battens, damping, weight and offload, drag, retractor, cords).
Each square is one symmetric body: its eight half-strips share its coordinate and its properties
(a scatter is per square, never per arm), so a strip stays continuous across its mid-plane.
A released square latches at p_k = 1 and stays flat; one whose path meets another square (the
clearance of kinematics.clearance closing to zero) stops there, inelastically, and the step has
jammed; the step has latched when all have latched. With one released square this is the
one-DOF model of .model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from ..kinematics.clearance import CONTACT_TOLERANCE, square_pair_margins
from ..kinematics.module import Module, module_from_progress, scheme_progress
from ..kinematics.strip import POINT_NAMES
from .environment import FLIGHT, Environment
from .integrate import DENSE_SAMPLE_S, HORIZON_S, SquareLatches
from .loads import (FoldDrive, PanelDrag, Retractor, Weight, cord_terms, diagonal_cords, fold_drive, module_points,
                    panel_drag, retractor, square_mass, weight_of, with_connectors)
from .properties import PrototypeProperties

_F = POINT_NAMES.index("F")
GRID_NODES = 257
"""Progress values each square's local points are sampled at for their spline."""
CONTACT_SCAN = 64
"""Configurations per unit of progress at which a history is scanned for contact before bisecting a crossing."""


@dataclass(frozen=True)
class CoupledStepModel:
    """One release step with a coordinate per released square (per half-strip of one arm)."""

    module: Module
    released: tuple[int, ...]  # 0-based square index of each coordinate
    kinds: tuple[str, ...]  # "full" or "partial" per coordinate
    base_points: np.ndarray  # (N, 10, 3) every square with connectors at the step's start
    splines: tuple  # per coordinate: CubicSpline of its square's points, (10, 3), the others at start
    masses: tuple  # per square: loads.SquareMass
    drives: tuple[FoldDrive, ...]  # per coordinate
    weight: Weight
    drag: PanelDrag
    cords: tuple  # loads.Cord
    retractor: Retractor | None

    @property
    def dof(self) -> int:
        return len(self.released)

    def __post_init__(self):
        # Plain arrays for the thousands of right-hand-side calls: spline pieces and the block
        # diagonal of every square's weights over its 30 coordinates.
        object.__setattr__(self, "_pieces", [(spline.x, np.moveaxis(spline.c, 0, 1)) for spline in self.splines])
        blocks = [np.kron(part.weights, np.eye(3)) for part in self.masses]
        size = sum(b.shape[0] for b in blocks)
        matrix = np.zeros((size, size))
        for k, block in enumerate(blocks):
            matrix[k * block.shape[0]:(k + 1) * block.shape[0], k * block.shape[0]:(k + 1) * block.shape[0]] = block
        object.__setattr__(self, "_weight_matrix", matrix)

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

    def derivatives(self, p: np.ndarray, p_dot: np.ndarray, free: np.ndarray, formed: np.ndarray):
        """(pddot of the free coordinates (the others held: latched, jammed or at the star), power
        the hinge damping takes, power the drag takes); `formed`: per coordinate, whether the
        folds it forms have snapped."""
        points, jac, curv = self.kinematics(p)
        flat_jac = jac.reshape(self.dof, -1)
        weighted = flat_jac @ self._weight_matrix
        mass = weighted @ flat_jac.T
        drag = self.drag.force(points, jac, p_dot)
        force = self.weight.force(flat_jac) + drag + cord_terms(self.cords, self.module, points, jac)[1]
        if self.retractor is not None:
            force += self.retractor.terms(points, jac)[1]
        force -= weighted @ (p_dot * p_dot @ curv.reshape(self.dof, -1))
        damping = 0.0
        for a, drive in enumerate(self.drives):
            elastic, resisting = drive.force(p[a], p_dot[a], bool(formed[a]))
            force[a] += elastic + resisting
            damping -= resisting * p_dot[a]
        result = np.zeros(self.dof)
        if free.any():
            result[free] = np.linalg.solve(mass[np.ix_(free, free)], force[free])
        return result, damping, -float(drag @ p_dot)

    def acceleration(self, p: np.ndarray, p_dot: np.ndarray, free: np.ndarray, formed: np.ndarray) -> np.ndarray:
        """pddot (see derivatives)."""
        return self.derivatives(p, p_dot, free, formed)[0]

    def mass_matrix(self, p: np.ndarray) -> np.ndarray:
        """M(p) = J' W J (dof, dof)."""
        flat_jac = self.kinematics(p)[1].reshape(self.dof, -1)
        return flat_jac @ self._weight_matrix @ flat_jac.T

    def kinetic(self, p: np.ndarray, p_dot: np.ndarray) -> float:
        return 0.5 * float(p_dot @ self.mass_matrix(p) @ p_dot)

    def held(self, p: np.ndarray, p_dot: np.ndarray, a: int, free: np.ndarray) -> np.ndarray:
        """The rates just after coordinate `a` is stopped by an inelastic impulse on it alone (a
        latch, a contact, the star): the free coordinates keep their generalized momentum,
        M_ff pdot_f' = M_ff pdot_f + M_fa pdot_a, so the kinetic energy can only fall (Carnot)."""
        rates = np.array(p_dot, dtype=float)
        others = free.copy()
        others[a] = False
        if others.any():
            mass = self.mass_matrix(p)
            rates[others] += np.linalg.solve(mass[np.ix_(others, others)], mass[others, a] * rates[a])
        rates[a] = 0.0
        return rates

    def potentials(self, p: np.ndarray, formed: np.ndarray) -> dict[str, float]:
        """Every stored energy (J) at p: gravity, offload, retractor, cords, folds, forming folds, battens."""
        points, jac, _ = self.kinematics(p)
        gravity, offload = self.weight.potentials(points)
        stored = {"gravity": gravity, "offload": offload,
                  "retractor": self.retractor.terms(points, jac)[0] if self.retractor is not None else 0.0,
                  "cords": cord_terms(self.cords, self.module, points, jac)[0]}
        for a, drive in enumerate(self.drives):
            for kind, value in drive.stored(p[a], bool(formed[a])).items():
                stored[kind] = stored.get(kind, 0.0) + value
        return stored

    def energy(self, p: np.ndarray, p_dot: np.ndarray, formed: np.ndarray | None = None) -> float:
        """Kinetic + stored energy (J): conserved without damping and drag."""
        formed = np.zeros(self.dof, dtype=bool) if formed is None else formed
        return self.kinetic(p, p_dot) + sum(self.potentials(p, formed).values())

    def margins(self, p: np.ndarray) -> np.ndarray:
        """Clearance margin (m) of every released square against every other square, (..., dof):
        the least over the pairs it is in (kinematics.clearance.square_pair_margins)."""
        p = np.atleast_2d(p)
        points = np.array([self.kinematics(q)[0][:, :len(POINT_NAMES)] for q in p])
        pair_margins, pairs = square_pair_margins(self.module, points)
        return np.stack([pair_margins[:, [m for m, pair in enumerate(pairs) if k + 1 in pair]].min(axis=1)
                         for k in self.released], axis=-1)


def build_coupled_model(module: Module, scheme, step: int, properties: PrototypeProperties,
                        environment: Environment = FLIGHT, square_properties=None, cords: bool = True,
                        nodes: int = GRID_NODES) -> CoupledStepModel:
    """The model of release step `step` in `environment`: a coordinate per square it releases;
    `square_properties` (one PrototypeProperties per square, None: `properties` for all) gives
    each square's structure its own properties, `properties` the test rig's (offload, drag
    coefficient, retractor) and the cords; `cords` adds the tension-only cords."""
    if not 0 <= step < len(scheme):
        raise ValueError(f"step must be in [0, {len(scheme) - 1}], got {step}")
    per_square = tuple(square_properties) if square_properties is not None else (properties,) * module.n
    if len(per_square) != module.n:
        raise ValueError(f"square_properties must give one entry per square ({module.n}), got {len(per_square)}")
    partial, full = scheme_progress(module, scheme, step, 0.0)
    release = scheme[step]
    released = tuple(sorted(sq - 1 for sq in release.squares))
    kinds = tuple("full" if k + 1 in release.full else "partial" for k in released)
    grid = np.linspace(0.0, 1.0, nodes)
    base_points = module_points(module, partial, full)
    splines = []
    for k, kind in zip(released, kinds):
        moving_partial, moving_full = np.repeat(partial[None], nodes, 0), np.repeat(full[None], nodes, 0)
        (moving_partial if kind == "partial" else moving_full)[:, k] = grid
        points = with_connectors(module, module_from_progress(module, moving_partial, moving_full).points)
        splines.append(CubicSpline(grid, points[:, k], axis=0))
    flat = module_points(module, np.ones(module.n), np.ones(module.n))
    masses = tuple(square_mass(module.squares[k], module.section, per_square[k], flat[k]) for k in range(module.n))
    drives = tuple(fold_drive(module, [k + 1] if kind == "full" else [], [k + 1] if kind == "partial" else [],
                              per_square[k]) for k, kind in zip(released, kinds))
    weight = weight_of(environment, properties, masses)
    return CoupledStepModel(module, released, kinds, base_points, tuple(splines), masses, drives, weight,
                            panel_drag(module, flat, environment, properties),
                            diagonal_cords(module, properties) if cords else (),
                            retractor(module, properties) if environment.retractor else None)


@dataclass(frozen=True)
class CoupledHistory(SquareLatches):
    """p_a(t), pdot_a(t) of every coordinate of a release step from release (t = 0).

    latch_s: per coordinate, when it latched (inf: it did not); jammed: per coordinate, whether
    it stopped against another square; absorbed: (t, what, coordinate, J) of every kinetic
    energy a latch, a contact or a return to the star took, and of every snap; dissipated_j:
    the work the hinge damping and the drag took."""

    t: np.ndarray
    p: np.ndarray  # (samples, dof)
    p_dot: np.ndarray
    latch_s: tuple[float, ...]
    jammed: tuple[bool, ...]
    absorbed: tuple[tuple[float, str, int, float], ...] = ()
    dissipated_j: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "_curve", CubicHermiteSpline(self.t, self.p, self.p_dot, axis=0))

    def progress(self, elapsed_s) -> np.ndarray:
        """(..., dof) progress at times since release, held at the end of the history."""
        elapsed = np.clip(np.asarray(elapsed_s, dtype=float), 0.0, self.t[-1])
        return np.clip(self._curve(elapsed), 0.0, 1.0)

    def rate(self, elapsed_s) -> np.ndarray:
        """(..., dof) dp/dt at times since release."""
        return self._curve(np.clip(np.asarray(elapsed_s, dtype=float), 0.0, self.t[-1]), 1)


def _first_contact(model: CoupledStepModel, sol, t0: float, t1: float, moving: np.ndarray, dof: int):
    """(time, coordinates that stop) of the first contact of a moving coordinate in (t0, t1], or
    None: the history scanned at CONTACT_SCAN configurations per unit progress, a crossing of a
    margin from clear to interfering bisected in time until the progress is within the clearance's
    CONTACT_TOLERANCE (the coordinates then stop on the clear side)."""
    travel = float(np.max(np.abs(sol(t1)[:dof] - sol(t0)[:dof])))
    times = np.linspace(t0, t1, max(2, int(math.ceil(travel * CONTACT_SCAN)) + 1))
    margins = model.margins(np.array([sol(t)[:dof] for t in times]))
    closing = (margins[1:] < 0) & (margins[:-1] >= 0) & moving
    hits = np.argwhere(closing)
    if not hits.size:
        return None
    first = int(hits[:, 0].min())
    low, high = float(times[first]), float(times[first + 1])
    while np.max(np.abs(sol(high)[:dof] - sol(low)[:dof])) > CONTACT_TOLERANCE:
        middle = 0.5 * (low + high)
        inside = (model.margins(sol(middle)[:dof])[0] < 0) & moving
        low, high = (low, middle) if inside.any() else (middle, high)
    return low, (model.margins(sol(high)[:dof])[0] < 0) & moving


def _step_events(model: CoupledStepModel, free: np.ndarray, formed: np.ndarray) -> tuple[list, list]:
    """The terminal events of the free coordinates (reaching 1, falling back to 0, reaching the
    snap of a fold still to form) and, for each, (coordinate, "latch" | "star" | "snap")."""
    events, owners = [], []
    for a in np.flatnonzero(free):
        def reach(_t, state, a=a):
            return state[a] - 1.0
        def fall(_t, state, a=a):
            return state[a] + 1e-12
        reach.terminal, reach.direction = True, 1.0
        fall.terminal, fall.direction = True, -1.0
        events += [reach, fall]
        owners += [(a, "latch"), (a, "star")]
        snap = model.drives[a].snap_progress
        if snap is not None and not formed[a]:
            def snaps(_t, state, a=a, snap=snap):
                return state[a] - snap
            snaps.terminal, snaps.direction = True, 1.0
            events.append(snaps)
            owners.append((a, "snap"))
    return events, owners


def integrate_coupled(model: CoupledStepModel, rtol: float = 1e-8, horizon_s: float = HORIZON_S,
                      solver: str = "LSODA", contact: bool = True) -> CoupledHistory:
    """Integrate from rest at the star: a coordinate reaching 1 latches (held flat from then on),
    one falling back to 0 rests there while its net drive does not open it, one whose square
    meets another (`contact`) stops there; folds a partial phase forms snap at the peak. The step
    ends when every coordinate is latched or at rest, or at the horizon. LSODA switches to a stiff
    method while a cord is taut."""
    dof = model.dof
    y = np.zeros(2 * dof + 2)  # p, dp/dt, and the work the hinge damping and the drag have taken
    free = np.ones(dof, dtype=bool)
    formed = np.zeros(dof, dtype=bool)
    jammed = np.zeros(dof, dtype=bool)
    latch = [math.inf] * dof
    absorbed = []
    t0, times, states = 0.0, [np.zeros(1)], [y[None, :]]

    def rhs(_t, state):
        rates = state[dof:2 * dof]
        accel, damping, drag = model.derivatives(state[:dof], rates, free, formed)
        return np.concatenate([np.where(free, rates, 0.0), accel, [damping, drag]])

    def stop(a: int, p_value: float, what: str, t: float):
        rates = y[dof:2 * dof]
        before = model.kinetic(y[:dof], rates)
        y[a] = p_value
        y[dof:2 * dof] = model.held(y[:dof], rates, a, free)
        absorbed.append((t, what, a, before - model.kinetic(y[:dof], y[dof:2 * dof])))
        free[a] = False

    while free.any() and t0 < horizon_s:
        events, owners = _step_events(model, free, formed)
        sol = solve_ivp(rhs, (t0, horizon_s), y, method=solver, rtol=rtol, atol=rtol * 1e-2, events=events,
                        dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"{solver} failed: {sol.message}")
        t_end, hit = float(sol.t[-1]), [k for k, e in enumerate(sol.t_events) if e.size]
        found = _first_contact(model, sol.sol, t0, t_end, free.copy(), dof) if contact else None
        if found is not None:
            t_end, stops = found
            hit = []
        grid = np.append(np.arange(t0, t_end, DENSE_SAMPLE_S)[1:], t_end)
        times.append(grid)
        states.append(sol.sol(grid).T)
        t0, y = t_end, sol.sol(t_end).copy()
        if found is not None:
            for a in np.flatnonzero(stops):
                jammed[a] = True
                stop(a, float(y[a]), "contact", t0)
        elif sol.status != 1:
            break
        for index in hit:
            a, what = owners[index]
            if what == "snap":
                before = sum(model.potentials(y[:dof], formed).values())
                formed[a] = True
                absorbed.append((t0, "snap", a, before - sum(model.potentials(y[:dof], formed).values())))
            elif what == "latch":
                latch[a] = t0
                stop(a, 1.0, "latch", t0)
            else:
                stop(a, 0.0, "star", t0)
        at_rest = ~free & (y[:dof] <= 0.0) & ~jammed
        if at_rest.any():  # a square back at the star opens again where its drive does
            trial = free | at_rest
            reopen = at_rest & (model.acceleration(y[:dof], y[dof:2 * dof], trial, formed) > 0)
            free |= reopen
        states[-1][-1] = y
    t = np.concatenate(times)
    state = np.concatenate(states)
    return CoupledHistory(t, state[:, :dof], state[:, dof:2 * dof], tuple(latch), tuple(bool(j) for j in jammed),
                          tuple(absorbed), (float(state[-1, -2]), float(state[-1, -1])))
