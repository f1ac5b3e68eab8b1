"""Rigid-panel constraints of the half-strip: invariants every configuration must satisfy, and a
general Newton solver on them (the paper's route, with its equations completed and corrected).

The paper's full-deployment set (Eq. 9) lacks |ED| = L2/2 - d2, without which one degree of freedom
is left free, and its |CD| = sqrt(2) b holds only at a tangency: |CD| is at its minimum over the
twist between the two end-longeron segments, so that equation's gradient vanishes at every
solution and Newton on it converges only linearly. The "rigid" set replaces it by coplanarity of
the end panel BCDE, which is regular wherever the end segment ED has length.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .strip import POINT_NAMES, SQRT2, StripGeometry, StripState, _assemble

_I = {name: i for i, name in enumerate(POINT_NAMES)}


def _p(points: np.ndarray, name: str) -> np.ndarray:
    return points[..., _I[name], :]


def _dot(u, v):
    return np.sum(u * v, axis=-1)


def _norm(u):
    return np.sqrt(_dot(u, u))


def invariant_residuals(geom: StripGeometry, points: np.ndarray) -> dict[str, np.ndarray]:
    """Every rigid-panel invariant as a residual that is 0 for a valid configuration (metres).

    Lengths of every longeron segment and batten, folds orthogonal to the longerons, symmetry
    planes, flat rigid panels. Orthogonality and planarity residuals are scaled to metres. With
    the outer fold beyond L2's tip, E is where it crosses the diagonal batten (D-E-C) and the
    whole L2 longeron lies on the panel inside the fold.
    """
    if geom.beyond_tip:
        return _beyond_tip_residuals(geom, points)
    A, B, C, D, E, F, Bp, Ep = (_p(points, n) for n in POINT_NAMES)
    s = geom.d2 - geom.d1
    res = {
        "|AB'| = d1": _norm(Bp - A) - geom.d1,
        "|B'B| = d2 - d1": _norm(B - Bp) - s,
        "|BC| = L1/2 - d2": _norm(C - B) - geom.lc,
        "|FE'| = d1": _norm(Ep - F) - geom.d1,
        "|E'E| = d2 - d1": _norm(E - Ep) - s,
        "|ED| = L2/2 - d2": _norm(D - E) - geom.le,
        "|CD| = sqrt2 b": _norm(D - C) - SQRT2 * geom.b,
        "|AF| = b": _norm(F - A) - geom.b,
        "|B'E'| = b": _norm(Ep - Bp) - geom.b,
        "|BE| = b": _norm(E - B) - geom.b,
        **_symmetry_residuals(A, F, Bp, Ep),
        "C, D on y = x": np.maximum(abs(C[..., 0] - C[..., 1]), abs(D[..., 0] - D[..., 1])) / SQRT2,
    }
    fold_in = (Ep - Bp) / geom.b
    fold_out = (E - B) / geom.b
    for name, fold, seg, length in (
        ("B'E' ⊥ AB'", fold_in, Bp - A, geom.d1),
        ("B'E' ⊥ B'B", fold_in, B - Bp, s),
        ("BE ⊥ B'B", fold_out, B - Bp, s),
        ("BE ⊥ BC", fold_out, C - B, geom.lc),
        ("BE ⊥ ED", fold_out, D - E, geom.le),
    ):
        res[name] = _dot(fold, seg) if length > 0 else np.zeros(points.shape[:-2])
    for name, corners in (("ABEF flat", (A, Bp, Ep, F)), ("B'BEE' flat", (Bp, B, E, Ep)), ("BCDE flat", (B, C, D, E))):
        res[name] = _flatness(geom, *corners)
    return res


def _symmetry_residuals(A, F, Bp, l2_point) -> dict[str, np.ndarray]:
    """A, F on the mid-plane, the longerons leaving it normal to it (to B' and to `l2_point` on L2), z_A = 0."""
    return {"y_A = y_F = 0": np.maximum(abs(A[..., 1]), abs(F[..., 1])),
            "AB', FE' normal to y = 0": np.maximum(_norm((Bp - A) * [1, 0, 1]), _norm((l2_point - F) * [1, 0, 1])),
            "z_A = 0": abs(A[..., 2])}


def _flatness(geom: StripGeometry, p, q, r, t) -> np.ndarray:
    """How far four points are from one plane (scaled to metres)."""
    return _dot(q - p, np.cross(r - p, t - p)) / max(geom.L1, 1.0) ** 2


def _beyond_tip_residuals(geom: StripGeometry, points: np.ndarray) -> dict[str, np.ndarray]:
    """The invariants of a strip whose outer fold crosses the diagonal batten (StripMembers BEYOND_TIP*)."""
    A, B, C, D, E, F, Bp, Ep = (_p(points, n) for n in POINT_NAMES)
    s, half_l2 = geom.d2 - geom.d1, geom.L2 / 2
    inner_l2 = F if geom.single_fold else Ep  # where L2 leaves the panel that holds its tip
    res = {
        "|AB'| = d1": _norm(Bp - A) - geom.d1,
        "|B'B| = d2 - d1": _norm(B - Bp) - s,
        "|BC| = L1/2 - d2": _norm(C - B) - geom.lc,
        "|BE| = L1/2 - d2 (fold line to the batten)": _norm(E - B) - geom.lc,
        "|L2| to its tip": _norm(D - inner_l2) - (half_l2 if geom.single_fold else half_l2 - geom.d1),
        "|DE| = batten to the fold": _norm(E - D) - geom.batten_crossing,
        "|EC| = batten beyond the fold": _norm(C - E) - (SQRT2 * geom.b - geom.batten_crossing),
        "|AF| = b": _norm(F - A) - geom.b,
        **_symmetry_residuals(A, F, Bp, D if geom.single_fold else Ep),
        "C, E on y = x": np.maximum(abs(C[..., 0] - C[..., 1]), abs(E[..., 0] - E[..., 1])) / SQRT2,
        "BE ⊥ BC": _dot((E - B) / geom.lc, C - B),
    }
    if geom.single_fold:
        res["ABEDF flat"] = np.maximum(abs(_flatness(geom, A, B, E, F)), abs(_flatness(geom, A, B, D, F)))
    else:
        res["|B'E'| = b"] = _norm(Ep - Bp) - geom.b
        res["BE ⊥ B'B"] = _dot((E - B) / geom.lc, B - Bp)
        res["AB'E'F flat"] = _flatness(geom, A, Bp, Ep, F)
        res["B'BEDE' flat"] = np.maximum(abs(_flatness(geom, Bp, B, E, Ep)), abs(_flatness(geom, Bp, B, D, Ep)))
    return res


def max_invariant_error(geom: StripGeometry, points: np.ndarray) -> float:
    """Largest absolute invariant residual over all configurations (metres)."""
    return max(float(np.max(abs(r))) for r in invariant_residuals(geom, points).values())


@dataclass(frozen=True)
class NewtonResult:
    """Solver output: the configuration, iterations used and which entries converged."""

    state: StripState
    iterations: int
    converged: np.ndarray


def _full_points(geom: StripGeometry, phi: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Key points from the full-phase unknowns x = (x_A, x_C, z_C, x_D, z_D)."""
    xa, xc, zc, xd, zd = np.moveaxis(x, -1, 0)
    zero = np.zeros_like(xa)
    fold_axis = np.stack([-np.cos(phi), zero, np.sin(phi)], axis=-1)
    y_dir = np.broadcast_to(np.array([0.0, 1.0, 0.0]), phi.shape + (3,))
    # Build A..F with a placeholder end direction, then put C and D at the unknowns.
    points = _assemble(xa, y_dir, fold_axis, y_dir, geom)
    points[..., _I["C"], :] = np.stack([xc, xc, zc], axis=-1)
    points[..., _I["D"], :] = np.stack([xd, xd, zd], axis=-1)
    return points


def _full_system(geom: StripGeometry, phi: np.ndarray, x: np.ndarray, equations: str):
    """Residuals g(x) and Jacobian dg/dx of the full-phase constraint set."""
    xa, xc, zc, xd, zd = np.moveaxis(x, -1, 0)
    b, d2, lc, le = geom.b, geom.d2, geom.lc, geom.le
    cf, sf = np.cos(phi), np.sin(phi)
    # B = (xa, d2, 0); E = B + b u with u = (-cf, 0, sf).
    bcx, bcy, bcz = xc - xa, xc - d2, zc
    edx, edy, edz = xd - xa + b * cf, xd - d2, zd - b * sf
    zeros = np.zeros_like(xa)
    g = [
        -cf * bcx + sf * bcz,  # BE . BC / b
        -cf * edx + sf * edz,  # BE . ED / b
        bcx**2 + bcy**2 + bcz**2 - lc**2,
        edx**2 + edy**2 + edz**2 - le**2,
    ]
    jac = [
        [cf, -cf, sf, zeros, zeros],
        [cf, zeros, zeros, -cf, sf],
        [-2 * bcx, 2 * (bcx + bcy), 2 * bcz, zeros, zeros],
        [-2 * edx, zeros, zeros, 2 * (edx + edy), 2 * edz],
    ]
    if equations == "paper":
        cdx, cdz = xc - xd, zc - zd
        g.append(2 * cdx**2 + cdz**2 - 2 * b**2)
        jac.append([zeros, 4 * cdx, 2 * cdz, -4 * cdx, -2 * cdz])
    elif equations == "rigid":
        # Triple product T = BC . (u x ED) with u the fold axis: the end panel stays flat.
        # dT/dBC = u x ED = w, dT/dED = BC x u = v.
        ux, uz = -cf, sf
        wx, wy, wz = -uz * edy, uz * edx - ux * edz, ux * edy
        vx, vy, vz = bcy * uz, bcz * ux - bcx * uz, -bcy * ux
        g.append(bcx * wx + bcy * wy + bcz * wz)
        jac.append([-wx - vx, wx + wy, wz, vx + vy, vz])
    else:
        raise ValueError(f"equations must be 'rigid' or 'paper', got {equations!r}")
    g = np.stack(g, axis=-1)
    jac = np.stack([np.stack(row, axis=-1) for row in jac], axis=-2)
    return g, jac


def _solve_batched(jac: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Newton steps for a batch of square systems; singular ones get a least-squares step."""
    try:
        return np.linalg.solve(jac, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        flat_j = jac.reshape(-1, *jac.shape[-2:])
        flat_r = rhs.reshape(-1, rhs.shape[-1])
        return np.stack([np.linalg.lstsq(j, r, rcond=None)[0] for j, r in zip(flat_j, flat_r)]).reshape(rhs.shape)


def solve_full_newton(geom: StripGeometry, phi, equations: str = "rigid", tol: float = 1e-13,
                      max_iter: int = 30, substeps: int = 8) -> NewtonResult:
    """Full deployment at rotation phi by Newton's method on the Cartesian constraint equations.

    Path-following from the end of partial deployment (phi = pi/2, where every point is known
    from the partial phase) in `substeps` geometric steps of phi, each solved by Newton from the
    previous one. A cold start can land on the other root, and near the flat latch the two roots
    (psi ~ 0.41 phi and psi ~ -2.41 phi) close in on each other, so the steps shrink with phi. Entries that do not converge are flagged, not hidden;
    `iterations` is the largest count any substep needed.
    """
    phi = np.asarray(phi, dtype=float)
    if np.any(~np.isfinite(phi) | (phi < 0) | (phi > np.pi / 2)):
        raise ValueError("phi must be finite and in [0, pi/2] rad")
    x = np.broadcast_to(np.array([geom.d2, geom.d2 + geom.lc / SQRT2, 0.0,
                                  geom.d2 + geom.le / SQRT2, geom.b]), phi.shape + (5,)).copy()
    scale = max(geom.L1, 1.0)
    worst = 0
    floor = np.maximum(phi, 1e-3 * np.pi / 2)
    for k in range(1, substeps + 1):
        target = phi if k == substeps else np.pi / 2 * (floor / (np.pi / 2)) ** (k / substeps)
        converged = np.zeros(phi.shape, dtype=bool)
        for iteration in range(1, max_iter + 1):
            g, jac = _full_system(geom, target, x, equations)
            step = np.where(converged[..., None], 0.0, _solve_batched(jac, g))
            x = x - step
            converged = converged | (np.max(abs(step), axis=-1) < tol * scale)
            if np.all(converged):
                break
        worst = max(worst, iteration)
    points = _full_points(geom, phi, x)
    A, B, C = _p(points, "A"), _p(points, "B"), _p(points, "C")
    cos_fold = _dot(A - B, C - B) / (_norm(A - B) * _norm(C - B))
    outer = np.arccos(np.clip(cos_fold, -1, 1))
    size = x[..., 1] / geom.flat_xc
    state = StripState(points, np.full(phi.shape, np.pi), outer, phi, size)
    worst_residual = np.max(np.stack([abs(r) for r in invariant_residuals(geom, points).values()]), axis=0)
    # The linkage has a mirror branch (end panel folded down, psi < 0) that satisfies every
    # invariant too; the fold keeps its sense, so the tip C may not drop below the fold line.
    upward = (C - B)[..., 2] >= -VERIFY_TOL * scale
    verified = converged & upward & (worst_residual < VERIFY_TOL * scale) & (outer >= 0.75 * np.pi - 1e-9)
    return NewtonResult(state, worst, verified)


VERIFY_TOL = 1e-10
"""Largest invariant residual (relative to max(L1, 1 m)) of a solution counted as converged."""
