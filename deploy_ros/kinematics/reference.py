"""High-precision reference configurations (mpmath) that every method's error is measured against.

The full-phase closed form evaluated with REFERENCE_DIGITS significant digits, then rounded to
double: its error is below half an ulp of each coordinate. The closed form itself is checked
against an mpmath root of the rigid constraint equations in test/physics/test_kinematic_methods.py.
"""
from __future__ import annotations

import mpmath
import numpy as np

from .strip import StripGeometry

REFERENCE_DIGITS = 40


def reference_full(geom: StripGeometry, phi) -> tuple[np.ndarray, np.ndarray]:
    """(points (..., 8, 3), d/d_f (...)) at rotations phi, exact to double rounding."""
    phi = np.asarray(phi, dtype=float)
    points = np.empty(phi.shape + (8, 3))
    size = np.empty(phi.shape)
    with mpmath.workdps(REFERENCE_DIGITS):
        b, d1, d2 = mpmath.mpf(geom.b), mpmath.mpf(geom.d1), mpmath.mpf(geom.d2)
        half_l1 = mpmath.mpf(geom.L1) / 2
        lc, le = half_l1 - d2, half_l1 - b - d2
        ratio = mpmath.sqrt(2) - 1
        for index in np.ndindex(phi.shape):
            f = mpmath.mpf(float(phi[index]))
            psi = 2 * mpmath.atan(ratio * mpmath.tan(f / 2))
            cf, sf, cp, sp = mpmath.cos(f), mpmath.sin(f), mpmath.cos(psi), mpmath.sin(psi)
            x_a = d2 + lc * cf
            a = (x_a, 0, 0)
            b_pt = (x_a, d2, 0)
            end = (sp * sf, cp, sp * cf)
            axis = (-b * cf, 0, b * sf)
            e = tuple(p + q for p, q in zip(b_pt, axis))
            c = tuple(p + lc * q for p, q in zip(b_pt, end))
            d = tuple(p + le * q for p, q in zip(e, end))
            f_pt = tuple(p + q for p, q in zip(a, axis))
            b_prime = (x_a, d1, 0)
            e_prime = tuple(p + q for p, q in zip(b_prime, axis))
            points[index] = [[float(v) for v in p] for p in (a, b_pt, c, d, e, f_pt, b_prime, e_prime)]
            size[index] = float(c[0] / half_l1)
    return points, size
