"""Rigid-panel kinematics of one half-strip: partial and full deployment in closed form.

Frame (the paper's half-strip frame): strip mid-plane y = 0, diagonal plane y = x, central axis
x = y = 0, z up. While folded the strip stands vertical: the longer longeron (length L1) runs
through A, B', B, C at z = 0 and the shorter one (L2 = L1 - 2b) through F, E', E, D at z = b.
B'E' is the inner fold at distance d1 from the mid-plane, BE the outer fold at d2, CD the
diagonal batten (length sqrt(2) b) that lies on the diagonal plane.

Derivation (docs/kinematics.md has it in full):
- Partial deployment keeps the strip vertical. With theta the direction of segment B'B from +x,
  B on the diagonal gives x_A = d1 + s (sin theta - cos theta), s = d2 - d1. The inner fold's
  interior angle is 90 deg + theta (135 deg star, 180 deg flat), the outer one 225 deg - theta.
- Full deployment rotates the flat panel ABEF by phi about the L1 longeron. The end panel BCDE
  turns about the fold BE by psi (interior fold angle 180 deg - psi). C and D on the diagonal
  plane give cos(psi) - sin(psi) sin(phi) = cos(phi), solved exactly by
  tan(phi / 2) = (1 + sqrt 2) tan(psi / 2), and then x_A = d2 + lc cos(phi), x_C = d2 + lc cos(psi).
  Neither relation involves d1, d2 or L1: the fold-angle path is independent of fold location.
Every function is vectorized over its parameter array (numpy broadcasting).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from deploy_ros.model.validation import is_finite_number

SQRT2 = math.sqrt(2.0)
TAN_HALF_RATIO = SQRT2 - 1.0
"""tan(psi/2) = (sqrt 2 - 1) tan(phi/2): the full-deployment fold-rotation relation."""

POINT_NAMES = ("A", "B", "C", "D", "E", "F", "B'", "E'")
"""Order of the key points along axis -2 of every points array."""

STAR_FOLD_DEG = 135.0
FLAT_FOLD_DEG = 180.0


class GeometryError(ValueError):
    """Inadmissible geometry or an out-of-range deployment parameter; names the parameter."""


def _check_finite(name: str, value: float) -> float:
    value = float(value)
    if not is_finite_number(value):
        raise GeometryError(f"{name} must be a finite number, got {value}")
    return value


RANGE_ROUNDOFF = 1e-12
"""Relative slack at a range boundary for values that round-tripped through floating point."""


@dataclass(frozen=True)
class StripGeometry:
    """One trapezoidal strip: longer longeron L1, width b, fold distances d1 < d2 from the centre.

    The paper's admissible region (Fig. 3) is 0 <= d1 < d2 <= L2/2: both folds cross both
    longerons orthogonally and neither crosses the diagonal batten. The outer fold may also lie
    beyond the shorter longeron's tip, L2/2 < d2 < L1/2 (`beyond_tip`): it then crosses the L1
    longeron and the diagonal batten, which bends there (deploy_ros.kinematics.batten), and the
    whole L2 longeron stays on the inner side of the fold. The inner fold always crosses both
    longerons (d1 < L2/2). A strip held by one constraint only (`single_fold`) has d1 = d2 and no
    partial phase.
    """

    L1: float
    b: float
    d1: float
    d2: float
    single_fold: bool = False

    @classmethod
    def with_single_fold(cls, L1: float, b: float, d: float) -> "StripGeometry":
        """A strip whose only constrained fold is at d in [0, L1/2)."""
        return cls(L1, b, d, d, single_fold=True)

    def __post_init__(self):
        L1 = _check_finite("L1", self.L1)
        b = _check_finite("b", self.b)
        d1 = _check_finite("d1", self.d1)
        d2 = _check_finite("d2", self.d2)
        if L1 <= 0:
            raise GeometryError(f"L1 must be > 0 m, got {L1}")
        if not 0 < b < L1 / 2:
            raise GeometryError(f"b must be in (0, L1/2) = (0, {L1 / 2:g}) m so that L2 = L1 - 2b > 0, got {b}")
        half_l2 = (L1 - 2 * b) / 2 * (1 + RANGE_ROUNDOFF)  # a fold at the tip, up to roundoff
        half_l1 = L1 / 2
        if self.single_fold:
            if not (0 <= d2 < half_l1 and d1 == d2):
                raise GeometryError(f"the fold must be in [0, L1/2) = [0, {half_l1:g}) m, got {d2}")
            return
        if not 0 <= d1 < half_l2:
            raise GeometryError(f"d1 must be in [0, L2/2) = [0, {half_l2:g}) m, got {d1}")
        if not d1 < d2 < half_l1:
            raise GeometryError(f"d2 must be in (d1, L1/2) = ({d1:g}, {half_l1:g}) m, got {d2}")

    @property
    def L2(self) -> float:
        """Shorter longeron length."""
        return self.L1 - 2 * self.b

    @property
    def lc(self) -> float:
        """Length of the end segment BC of the L1 longeron."""
        return self.L1 / 2 - self.d2

    @property
    def le(self) -> float:
        """Length of the end segment ED of the L2 longeron; negative when the fold lies beyond
        L2's tip (by that much)."""
        return self.L2 / 2 - self.d2

    @property
    def beyond_tip(self) -> bool:
        """Whether the outer fold crosses the diagonal batten instead of the L2 longeron."""
        return self.le < -RANGE_ROUNDOFF * self.L1

    @property
    def fold_line_length(self) -> float:
        """|BE|: b, or where the fold crosses the batten, the part of the width it still spans."""
        return min(self.b, self.lc)

    @property
    def batten_crossing(self) -> float:
        """Distance along the diagonal batten from D to where the outer fold crosses it (0 when it does not)."""
        return SQRT2 * max(-self.le, 0.0)

    @property
    def flat_xc(self) -> float:
        """x of the strip tip C when flat: d_f = 2 sqrt(2) flat_xc = sqrt(2) L1."""
        return self.L1 / 2

    # Phase ranges of the normalized deployed size d/d_f = x_C / (L1/2).
    @property
    def star_size(self) -> float:
        """d/d_f in the star shape (start of partial deployment)."""
        return (self.d1 + (self.d2 - self.d1 + self.lc) / SQRT2) / self.flat_xc

    @property
    def partial_end_size(self) -> float:
        """d/d_f at the end of partial deployment = start of full deployment."""
        return (self.d2 + self.lc / SQRT2) / self.flat_xc


@dataclass(frozen=True)
class StripMembers:
    """The members of a half-strip between its key points: the longerons segment by segment (L1
    then L2; a repeated point pads a segment that does not exist), the diagonal batten from D to C
    in two segments (one zero-length unless the outer fold crosses it), and the flat panels as
    polygons. Which points bound which member depends on where the outer fold lies."""

    longerons: tuple[tuple[str, str], ...]
    diagonal_batten: tuple[tuple[str, str], ...]
    panels: tuple[tuple[str, ...], ...]

    @property
    def fans(self) -> tuple[tuple[str, str, str], ...]:
        """The panels as triangles, each polygon fanned from its first point."""
        return tuple((poly[0], poly[k], poly[k + 1]) for poly in self.panels for k in range(1, len(poly) - 1))

    @property
    def triangles(self) -> tuple[tuple[str, str, str], ...]:
        """The fans padded to PANEL_TRIANGLES by repeating the last one (one shape for every layout)."""
        fans = self.fans
        return fans + (fans[-1],) * (PANEL_TRIANGLES - len(fans))


PANEL_TRIANGLES = 6
"""Triangles every half-strip's panels are given as (the most any layout needs)."""
INSIDE_TIP = StripMembers(
    longerons=(("A", "B'"), ("B'", "B"), ("B", "C"), ("F", "E'"), ("E'", "E"), ("E", "D")),
    diagonal_batten=(("D", "C"), ("C", "C")),
    panels=(("A", "B'", "E'", "F"), ("B'", "B", "E", "E'"), ("B", "C", "D", "E")))
"""The paper's admissible region: the outer fold BE crosses both longerons; the batten CD is on the end panel."""
BEYOND_TIP = StripMembers(
    longerons=(("A", "B'"), ("B'", "B"), ("B", "C"), ("F", "E'"), ("E'", "D"), ("D", "D")),
    diagonal_batten=(("D", "E"), ("E", "C")),
    panels=(("A", "B'", "E'", "F"), ("B'", "B", "E", "D", "E'"), ("B", "C", "E")))
"""Outer fold beyond L2's tip, inner fold inside it: the batten bends at E, where the fold crosses it."""
BEYOND_TIP_SINGLE_FOLD = StripMembers(
    longerons=(("A", "B"), ("B", "B"), ("B", "C"), ("F", "D"), ("D", "D"), ("D", "D")),
    diagonal_batten=(("D", "E"), ("E", "C")),
    panels=(("A", "B", "E", "D", "F"), ("B", "C", "E")))
"""The only fold beyond L2's tip: all of L2 lies on the panel ABEDF."""


def strip_members(geom: StripGeometry) -> StripMembers:
    """The member layout of a strip geometry."""
    if not geom.beyond_tip:
        return INSIDE_TIP
    return BEYOND_TIP_SINGLE_FOLD if geom.single_fold else BEYOND_TIP


def member_index(members, kind: str) -> np.ndarray:
    """Indices into POINT_NAMES of one kind of member ("longerons", "diagonal_batten",
    "triangles") of each square's layout in `members`: (squares, members, points per member)."""
    return np.array([[[POINT_NAMES.index(name) for name in item] for item in getattr(layout, kind)]
                     for layout in members])


def gather(points: np.ndarray, index: np.ndarray) -> np.ndarray:
    """The points (..., N, 8, 3) of the members `index` (N, M, P) gives: (..., N, M, P, 3)."""
    return points[..., np.arange(index.shape[0])[:, None, None], index, :]


@dataclass(frozen=True)
class StripState:
    """Configuration of one half-strip for an array of parameter values.

    points[..., i, :] is POINT_NAMES[i] in metres; angles in radians; size is d/d_f.
    """

    points: np.ndarray
    inner_fold: np.ndarray  # interior angle at B'E'
    outer_fold: np.ndarray  # interior angle at BE
    phi: np.ndarray  # rotation of panel ABEF about the L1 longeron: pi/2 folded, 0 flat
    size: np.ndarray


def _assemble(xa, b_dir, fold_axis, t_end, geom: StripGeometry):
    """Key points from x_A, the B'B direction, the fold axis (unit, from B towards the L2 side)
    and the end panel's longeron direction. The fold line BE ends on L2 or, beyond L2's tip, on
    the diagonal batten (E is that crossing; D, L2's tip, then stays on the inner panel)."""
    shape = np.shape(xa)
    zero = np.zeros(shape)
    d1, d2, b = geom.d1, geom.d2, geom.b
    a = np.stack([xa, zero, zero], axis=-1)
    b_prime = np.stack([xa, np.full(shape, d1), zero], axis=-1)
    b_pt = b_prime + (d2 - d1) * b_dir
    c = b_pt + geom.lc * t_end
    e = b_pt + geom.fold_line_length * fold_axis
    l2_at_d1 = b_prime + b * fold_axis
    if geom.beyond_tip:
        d = l2_at_d1 + (geom.L2 / 2 - d1) * b_dir
        e_prime = e if geom.single_fold else l2_at_d1
    else:
        d = e + geom.le * t_end
        e_prime = l2_at_d1
    return np.stack([a, b_pt, c, d, e, a + b * fold_axis, b_prime, e_prime], axis=-2)


def _check_range(name: str, values: np.ndarray, low: float, high: float, unit: str) -> np.ndarray:
    """Refuse NaN, infinity and values outside [low, high]; clip only floating-point roundoff."""
    values = np.asarray(values, dtype=float)
    slack = RANGE_ROUNDOFF * max(1.0, abs(low), abs(high))
    bad = ~np.isfinite(values) | (values < low - slack) | (values > high + slack)
    if np.any(bad):
        first = values[bad].flat[0]
        raise GeometryError(f"{name} must be in [{low:.12g}, {high:.12g}]{unit}, got {first}")
    return np.clip(values, low, high)


def partial_from_theta(geom: StripGeometry, theta) -> StripState:
    """Partial deployment for theta in [pi/4, pi/2], the direction of B'B measured from +x."""
    if geom.single_fold:
        raise GeometryError("a single-fold strip has no partial phase (d1 must be < d2)")
    theta = np.asarray(theta, dtype=float)
    s = geom.d2 - geom.d1
    sin_t, cos_t = np.sin(theta), np.cos(theta)
    xa = geom.d1 + s * (sin_t - cos_t)
    shape = theta.shape
    b_dir = np.stack([cos_t, sin_t, np.zeros(shape)], axis=-1)
    up = np.broadcast_to(np.array([0.0, 0.0, 1.0]), shape + (3,))
    diag = np.broadcast_to(np.array([1.0, 1.0, 0.0]) / SQRT2, shape + (3,))
    points = _assemble(xa, b_dir, up, diag, geom)
    size = (geom.d1 + s * sin_t + geom.lc / SQRT2) / geom.flat_xc
    return StripState(points, np.pi / 2 + theta, 1.25 * np.pi - theta, np.full(shape, np.pi / 2), size)


def partial_from_angle(geom: StripGeometry, inner_fold) -> StripState:
    """Partial deployment by the released (inner, B'E') fold's interior angle in [3pi/4, pi]."""
    inner_fold = _check_range("inner fold angle", inner_fold, 0.75 * np.pi, np.pi, " rad")
    return partial_from_theta(geom, inner_fold - np.pi / 2)


def partial_from_size(geom: StripGeometry, size) -> StripState:
    """Partial deployment by d/d_f; stable up to the latch, where d/d_f stops changing."""
    if geom.single_fold:
        raise GeometryError("a single-fold strip has no partial phase (d1 must be < d2)")
    size = _check_range("d/d_f", size, geom.star_size, geom.partial_end_size, " (partial phase)")
    # 1 - sin(theta) = 2 sin^2((pi/2 - theta)/2), measured from the latch: no cancellation near it.
    deficit = (geom.partial_end_size - size) * geom.flat_xc / (geom.d2 - geom.d1)
    theta = np.pi / 2 - 2 * np.arcsin(np.sqrt(np.clip(deficit, 0.0, 1.0) / 2))
    return partial_from_theta(geom, theta)


def psi_from_phi(phi):
    """End-panel rotation psi (180 deg - outer fold angle) for strip rotation phi, exact."""
    return 2 * np.arctan(TAN_HALF_RATIO * np.tan(np.asarray(phi, dtype=float) / 2))


def phi_from_psi(psi):
    """Inverse of psi_from_phi."""
    return 2 * np.arctan(np.tan(np.asarray(psi, dtype=float) / 2) / TAN_HALF_RATIO)


def _full(geom: StripGeometry, phi: np.ndarray, psi: np.ndarray) -> StripState:
    sin_f, cos_f = np.sin(phi), np.cos(phi)
    sin_p, cos_p = np.sin(psi), np.cos(psi)
    xa = geom.d2 + geom.lc * cos_f
    shape = phi.shape
    zero = np.zeros(shape)
    y_dir = np.broadcast_to(np.array([0.0, 1.0, 0.0]), shape + (3,))
    fold_axis = np.stack([-cos_f, zero, sin_f], axis=-1)
    t_end = np.stack([sin_p * sin_f, cos_p, sin_p * cos_f], axis=-1)
    points = _assemble(xa, y_dir, fold_axis, t_end, geom)
    size = (geom.d2 + geom.lc * cos_p) / geom.flat_xc
    return StripState(points, np.full(shape, np.pi), np.pi - psi, phi, size)


def full_from_phi(geom: StripGeometry, phi) -> StripState:
    """Full deployment by the strip rotation phi in [0, pi/2] (pi/2 = end of partial, 0 = flat)."""
    phi = _check_range("phi", phi, 0.0, np.pi / 2, " rad")
    return _full(geom, phi, psi_from_phi(phi))


def full_from_angle(geom: StripGeometry, outer_fold) -> StripState:
    """Full deployment by the released (outer, BE) fold's interior angle in [3pi/4, pi]."""
    outer_fold = _check_range("outer fold angle", outer_fold, 0.75 * np.pi, np.pi, " rad")
    psi = np.pi - outer_fold
    return _full(geom, phi_from_psi(psi), psi)


def full_from_size(geom: StripGeometry, size) -> StripState:
    """Full deployment by d/d_f; stable at the flat latch, where d/d_f stops changing."""
    size = _check_range("d/d_f", size, geom.partial_end_size, 1.0, " (full phase)")
    # 1 - cos(psi) = 2 sin^2(psi/2), measured from flat.
    deficit = (1.0 - size) * geom.flat_xc / geom.lc
    psi = 2 * np.arcsin(np.sqrt(np.clip(deficit, 0.0, 2.0) / 2))
    return _full(geom, phi_from_psi(psi), psi)
