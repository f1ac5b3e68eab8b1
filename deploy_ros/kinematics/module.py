"""Kinematics of a module of N nested square loops deployed by a release scheme.

Each square loop is one half-strip (4-fold and mirror symmetry make it stand for all eight) in a
shared frame: the central axis is x = y = 0 and every strip's half lies between the mid-plane
y = 0 and the diagonal plane y = x. Squares are numbered from the innermost, 1.

Z-folding alternates mountain and valley folds, so adjacent squares stand mirrored in z: the
outermost square keeps its L1 longeron at the bottom, on the fixed outer-edge plane z = 0; going
inwards, each square's L1 longeron stays level, at the strip mid-plane, with the L2 longeron of
the next square out: the shared edge about which the pleat turns (A of square k level with F of
square k+1). Squares released together in pairs cancel each other's vertical motion, which is
why the paper's schemes release even groups. The cords between the strip-cord connectors of
adjacent diagonal battens and from the innermost point D to the attachment point O on the
central axis are tension-only, with the length they have when the module is flat: the model
reports how far each distance would exceed its cord, which is where the real structure would
buckle or stall.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.structure import DEPLOYED, FOLDED, FULL, PARTIAL
from ..model.validation import is_finite_number
from .section import LongeronSection
from .strip import (POINT_NAMES, SQRT2, GeometryError, StripGeometry, StripState, full_from_phi,
                    partial_from_theta)

_A, _C, _D, _E, _F = (POINT_NAMES.index(name) for name in "ACDEF")
FLAT_ROUNDOFF_M = 1e-9
"""An overlap this small in the flat module is floating point, not penetration."""


@dataclass(frozen=True)
class SquareLoop:
    """One square loop: longer longeron L1, strip width b, constrained fold at d_outer from the
    strip centre, and optionally an inner fold at d_inner released in an earlier step."""

    L1: float
    b: float
    d_outer: float
    d_inner: float | None = None

    @property
    def geometry(self) -> StripGeometry:
        """The strip geometry of this square's strips."""
        if self.d_inner is None:
            return StripGeometry.with_single_fold(self.L1, self.b, self.d_outer)
        return StripGeometry(self.L1, self.b, self.d_inner, self.d_outer)

    @property
    def has_inner_fold(self) -> bool:
        return self.d_inner is not None


@dataclass(frozen=True)
class ReleaseStep:
    """One release: squares whose inner fold opens (partial) and whose last fold opens (full)."""

    full: frozenset[int]
    partial: frozenset[int] = frozenset()

    @property
    def squares(self) -> frozenset[int]:
        return self.full | self.partial


def scheme_from_groups(groups) -> tuple[ReleaseStep, ...]:
    """A scheme of full releases only, e.g. [[1], [2, 3]] for "1|2,3"."""
    return tuple(ReleaseStep(frozenset(int(s) for s in group)) for group in groups)


@dataclass(frozen=True)
class Module:
    """N nested square loops (innermost first), connector spacing, cord attachment height and
    the longerons' cross-section.

    joint_spacing: j_s, distance between the two strip-cord connectors on each diagonal batten.
    attachment_height: z of the attachment point O on the central axis above the outer-edge
    plane (b = the top of the folded structure when all strips have width b).
    A module must lie flat without penetration: flat, the L1 longeron of square k and the L2
    longeron of square k+1 run side by side at the gap between the squares, which must hold the
    reach of both longerons' flanges (deploy_ros.kinematics.section).
    """

    squares: tuple[SquareLoop, ...]
    joint_spacing: float
    attachment_height: float
    section: LongeronSection

    def __post_init__(self):
        if not self.squares:
            raise GeometryError("a module needs at least one square loop")
        geoms = [sq.geometry for sq in self.squares]  # validates each strip
        for k, overlap in enumerate(self.flat_overlaps_m):
            if overlap > FLAT_ROUNDOFF_M:
                gap = (geoms[k + 1].L2 - geoms[k].L1) / 2
                raise GeometryError(
                    f"squares {k + 1} and {k + 2} overlap by {overlap * 1000:.1f} mm when flat: the L1 longeron of "
                    f"square {k + 1} and the L2 longeron of square {k + 2} are {gap * 1000:.1f} mm apart, and their "
                    f"flanges reach {self.section.reach_m * 1000:.1f} mm each (2 x reach needed): the structure "
                    "cannot lie flat")
        b_min = min(g.b for g in geoms)
        if not 0 < self.joint_spacing < SQRT2 * b_min:
            raise GeometryError(
                f"joint_spacing must be in (0, sqrt(2) b) = (0, {SQRT2 * b_min:g}) m, got {self.joint_spacing}")
        for k, geom in enumerate(geoms):
            inner_connector = (SQRT2 * geom.b - self.joint_spacing) / 2
            if geom.batten_crossing >= inner_connector:
                raise GeometryError(
                    f"square {k + 1}: its fold crosses the diagonal batten {geom.batten_crossing * 1000:.1f} mm from "
                    f"the L2 tip, at or past the inner strip-cord connector ({inner_connector * 1000:.1f} mm): "
                    "a connector must stay on the diagonal plane")
        if not is_finite_number(self.attachment_height):
            raise GeometryError(f"attachment_height must be finite, got {self.attachment_height}")

    @property
    def flat_overlaps_m(self) -> np.ndarray:
        """How far each pair of neighbouring squares' longerons overlap when flat (m; <= 0: clear), (N-1,)."""
        geoms = [sq.geometry for sq in self.squares]
        gaps = np.array([(geoms[k + 1].L2 - geoms[k].L1) / 2 for k in range(len(geoms) - 1)])
        return 2 * self.section.reach_m - gaps

    @property
    def n(self) -> int:
        return len(self.squares)

    @property
    def folded_height(self) -> float:
        """Height of the folded (star) module: its widest strip standing vertical."""
        return max(sq.b for sq in self.squares)

    def check_scheme(self, scheme) -> None:
        """Refuse a scheme that leaves a square unreleased, releases one twice or names an unknown one."""
        known = set(range(1, self.n + 1))
        full_seen: dict[int, int] = {}
        partial_seen: dict[int, int] = {}
        for j, step in enumerate(scheme):
            if not step.squares:
                raise GeometryError(f"release step {j + 1} releases nothing")
            for sq in sorted(step.squares - known):
                raise GeometryError(f"release step {j + 1}: unknown square {sq} (squares are 1..{self.n})")
            for sq in sorted(step.full & step.partial):
                raise GeometryError(f"release step {j + 1}: square {sq} cannot open both folds in one step")
            for seen, names in ((full_seen, step.full), (partial_seen, step.partial)):
                for sq in names:
                    if sq in seen:
                        raise GeometryError(f"square {sq} is released in steps {seen[sq] + 1} and {j + 1}")
                    seen[sq] = j
        for sq in sorted(known - set(full_seen)):
            raise GeometryError(f"square {sq} is never released")
        for sq in range(1, self.n + 1):
            has_inner = self.squares[sq - 1].has_inner_fold
            if has_inner and sq not in partial_seen:
                raise GeometryError(f"square {sq} has an inner fold that no step releases")
            if not has_inner and sq in partial_seen:
                raise GeometryError(f"square {sq} has no inner fold to release partially")
            if has_inner and partial_seen[sq] >= full_seen[sq]:
                raise GeometryError(f"square {sq}: its inner fold must open in a step before its last fold")


@dataclass(frozen=True)
class ModuleState:
    """Configuration of the module for an array of progress values within one step.

    points[..., k, i, :]: key point i of square k+1 in the module frame (m); the other arrays,
    phases included, are (..., N).
    """

    points: np.ndarray
    inner_fold: np.ndarray
    outer_fold: np.ndarray
    phi: np.ndarray
    size: np.ndarray
    phases: np.ndarray


def _square_state(square: SquareLoop, partial_progress: np.ndarray, full_progress: np.ndarray):
    """Local state and phase (elementwise) of one square from its fold progress (0 held, 1 flat)."""
    geom = square.geometry
    full = full_from_phi(geom, np.pi / 2 * (1 - full_progress))
    phase = np.where(full_progress >= 1, DEPLOYED, np.where(full_progress > 0, FULL, FOLDED))
    if not square.has_inner_fold:
        return full, phase
    partial = partial_from_theta(geom, np.pi / 4 * (1 + partial_progress))
    use_full = full_progress > 0
    merged = {name: np.where(use_full[(...,) + (None,) * (getattr(full, name).ndim - use_full.ndim)],
                             getattr(full, name), getattr(partial, name))
              for name in ("points", "inner_fold", "outer_fold", "phi", "size")}
    phase = np.where(use_full, phase, np.where(partial_progress > 0, PARTIAL, FOLDED))
    return StripState(**merged), phase


def scheme_progress(module: Module, scheme, step: int, tau) -> tuple[np.ndarray, np.ndarray]:
    """Per-square (partial, full) fold progress during release step `step` at progress tau.

    Arrays of shape tau.shape + (N,). step = -1 is the folded star, len(scheme) the flat module.
    Squares released together open with the same progress (the nominal kinematic path).
    """
    module.check_scheme(scheme)
    if not -1 <= step <= len(scheme):
        raise GeometryError(f"step must be in [-1, {len(scheme)}], got {step}")
    tau = np.asarray(tau, dtype=float)
    if np.any(~np.isfinite(tau) | (tau < 0) | (tau > 1)):
        raise GeometryError("progress tau must be in [0, 1]")
    partial_steps, full_steps = _release_steps(module, scheme)

    def progress(release_step):
        return np.where(release_step < step, 1.0, np.where(release_step == step, tau[..., None], 0.0))

    return progress(np.array(partial_steps)), progress(np.array(full_steps))


def _release_steps(module: Module, scheme) -> tuple[list[int], list[int]]:
    """For each square, the index of the step releasing its inner fold and its last fold."""
    never = len(scheme) + 1
    partial, full = [never] * module.n, [never] * module.n
    for j, step in enumerate(scheme):
        for sq in step.partial:
            partial[sq - 1] = j
        for sq in step.full:
            full[sq - 1] = j
    return partial, full


def module_from_progress(module: Module, partial_progress, full_progress) -> ModuleState:
    """Module configuration from per-square fold progress arrays (..., N), each in [0, 1].

    A square's last fold opens only after its inner fold (if any) has opened fully.
    """
    partial_progress, full_progress = np.broadcast_arrays(np.asarray(partial_progress, dtype=float),
                                                          np.asarray(full_progress, dtype=float))
    for name, value in (("partial", partial_progress), ("full", full_progress)):
        if value.shape[-1:] != (module.n,) or np.any(~np.isfinite(value) | (value < 0) | (value > 1)):
            raise GeometryError(f"{name} progress must be finite, in [0, 1], with {module.n} squares on the last axis")
    states, phases = [], []
    for k, square in enumerate(module.squares):
        state, phase = _square_state(square, partial_progress[..., k], full_progress[..., k])
        states.append(state)
        phases.append(phase)
    points = np.stack([s.points for s in states], axis=-3)
    _stack_vertically(module, points)
    stacked = {name: np.stack([getattr(s, name) for s in states], axis=-1)
               for name in ("inner_fold", "outer_fold", "phi", "size")}
    return ModuleState(points, phases=np.stack(phases, axis=-1), **stacked)


def module_state(module: Module, scheme, step: int, tau) -> ModuleState:
    """Module configuration during release step `step` (0-based) at nominal progress tau in [0, 1].

    step = -1 gives the folded star (before any release); step = len(scheme) the flat module.
    """
    return module_from_progress(module, *scheme_progress(module, scheme, step, tau))


def release_progress(module: Module, scheme, step: int, released) -> tuple[np.ndarray, np.ndarray]:
    """Per-square (partial, full) fold progress (..., N) during release step `step` with each
    square it releases (ascending) at its own progress, released (..., squares)."""
    released = np.asarray(released, dtype=float)
    partial, full = (np.broadcast_to(v, released.shape[:-1] + (module.n,)).copy()
                     for v in scheme_progress(module, scheme, step, 0.0))
    for column, square in enumerate(sorted(scheme[step].squares)):
        (full if square in scheme[step].full else partial)[..., square - 1] = released[..., column]
    return partial, full


def _stack_vertically(module: Module, points: np.ndarray) -> None:
    """Place each square in z (in place): alternate orientation, A level with the next F."""
    n = module.n
    level = np.zeros(points.shape[:-3])  # z of the outer edge: square n's L1 longeron at A
    for k in range(n - 1, -1, -1):
        sign = 1.0 if (n - 1 - k) % 2 == 0 else -1.0
        z_local = points[..., k, :, 2]
        offset = level - sign * z_local[..., _A]
        points[..., k, :, 2] = offset[..., None] + sign * z_local
        level = points[..., k, _F, 2]


def cord_attachment(module: Module) -> np.ndarray:
    """The attachment point O on the central axis."""
    return np.array([0.0, 0.0, module.attachment_height])


def connectors(module: Module, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inner (near D) and outer (near C) strip-cord connectors of every square, (..., N, 3): at
    (batten length -/+ j_s) / 2 from D along the diagonal batten, which runs D-C, or D-E-C where
    the fold crosses it (the connectors then lie on E-C, as Module requires)."""
    crossing = np.array([sq.geometry.batten_crossing for sq in module.squares])
    length = np.array([SQRT2 * sq.b for sq in module.squares])
    start = np.where((crossing > 0)[:, None], points[..., _E, :], points[..., _D, :])
    run = points[..., _C, :] - start
    inner = start + run * ((length - module.joint_spacing) / 2 - crossing)[:, None] / (length - crossing)[:, None]
    outer = start + run * ((length + module.joint_spacing) / 2 - crossing)[:, None] / (length - crossing)[:, None]
    return inner, outer


def joint_distances(module: Module, points: np.ndarray) -> np.ndarray:
    """j_d: distance between the outer connector of square k and the inner one of k+1, (..., N-1)."""
    inner, outer = connectors(module, points)
    return np.linalg.norm(inner[..., 1:, :] - outer[..., :-1, :], axis=-1)


def attachment_distance(module: Module, points: np.ndarray) -> np.ndarray:
    """OD: distance from the attachment point O to the innermost point D of square 1."""
    return np.linalg.norm(points[..., 0, _D, :] - cord_attachment(module), axis=-1)


def module_height(points: np.ndarray) -> np.ndarray:
    """Deployment envelope height of the module (max z - min z over all its strips)."""
    z = points[..., 2]
    return z.max(axis=(-1, -2)) - z.min(axis=(-1, -2))


def cord_lengths(module: Module) -> tuple[float, np.ndarray]:
    """Lengths of the O cord and of the inter-square cords: their distances in the flat module."""
    flat = module_from_progress(module, np.ones(module.n), np.ones(module.n)).points  # inner folds open too
    return float(attachment_distance(module, flat)), joint_distances(module, flat)


@dataclass(frozen=True)
class StepExtremes:
    """Extremes of one release step over its nominal path."""

    max_height: float
    max_od: float
    max_joint_distance: np.ndarray  # per adjacent pair, (N-1,)


def scheme_extremes(module: Module, scheme, samples: int = 201) -> list[StepExtremes]:
    """Height, OD and joint-distance extremes of every release step of a scheme."""
    tau = np.linspace(0.0, 1.0, samples)
    result = []
    for step in range(len(scheme)):
        points = module_state(module, scheme, step, tau).points
        jd = joint_distances(module, points)
        result.append(StepExtremes(float(module_height(points).max()),
                                   float(attachment_distance(module, points).max()),
                                   jd.max(axis=0) if jd.size else np.zeros(0)))
    return result
