"""Selectable kinematics methods: the default is exact everywhere, the reference is right, and the
predictor never returns a failed configuration whichever method is chosen."""
import mpmath
import numpy as np
import pytest

from deploy_ros.kinematics import methods as km
from deploy_ros.kinematics import strip as ks
from deploy_ros.kinematics.reference import reference_full
from strip_samples import random_strip_size

# The admissible domain's corners: the flat latch, roundoff-small rotations, the end of partial.
EDGE_PHI = np.concatenate([[0.0, 5e-324, 1e-300], np.logspace(-16, -1, 16), [np.pi / 2 - 1e-12, np.pi / 2]])


def admissible_geometries(n, seed=11):
    """Random strips over Fig. 3's region, with its edges: fold at the centre, fold at the L2 tip."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        L1, b, half_l2 = random_strip_size(rng)
        d = half_l2 * (0.0 if k % 5 == 0 else 1.0 if k % 5 == 1 else rng.uniform())
        if k % 3 == 0 and d > 0:
            yield ks.StripGeometry(L1, b, rng.uniform(0, d * 0.999), d)
        else:
            yield ks.StripGeometry.with_single_fold(L1, b, d)


GEOMETRIES = list(admissible_geometries(25))


def test_default_method_never_fails_anywhere_in_the_admissible_domain():
    default = km.METHODS[km.DEFAULT_METHOD]
    assert default.failure_zone is None
    for geom in GEOMETRIES:
        phi = np.concatenate([EDGE_PHI, np.random.default_rng(3).uniform(0, np.pi / 2, 40)])
        reference, size = reference_full(geom, phi)
        result = default.solve(geom, phi)
        assert result.ok.all()
        assert np.max(abs(result.points - reference)) <= 1e-12 * max(geom.L1, 1.0), geom


def test_half_angle_kernel_is_the_strip_closed_form():
    for geom in GEOMETRIES[:10]:
        phi = np.linspace(0, np.pi / 2, 301)
        assert np.max(abs(km.half_angle_points(geom, phi) - ks.full_from_phi(geom, phi).points)) < 1e-15 * 4 * geom.L1


def test_reference_is_a_root_of_the_rigid_constraints_in_high_precision():
    """Independent of the closed form's derivation: mpmath.findroot on the Cartesian constraints."""
    geom = ks.StripGeometry.with_single_fold(1.7, 0.2, 0.45)
    for phi in (0.05, 0.6, 1.3):
        reference, _ = reference_full(geom, phi)
        with mpmath.workdps(40):
            b, d2 = mpmath.mpf(geom.b), mpmath.mpf(geom.d2)
            lc, le = mpmath.mpf(geom.L1) / 2 - d2, mpmath.mpf(geom.L1) / 2 - b - d2
            cf, sf = mpmath.cos(phi), mpmath.sin(phi)

            def equations(xa, xc, zc, xd, zd):
                bc = (xc - xa, xc - d2, zc)
                ed = (xd - xa + b * cf, xd - d2, zd - b * sf)
                axis = (-cf, 0, sf)
                normal = (axis[1] * ed[2] - axis[2] * ed[1], axis[2] * ed[0] - axis[0] * ed[2],
                          axis[0] * ed[1] - axis[1] * ed[0])
                return [sum(u * v for u, v in zip(axis, bc)), sum(u * v for u, v in zip(axis, ed)),
                        sum(v * v for v in bc) - lc ** 2, sum(v * v for v in ed) - le ** 2,
                        sum(u * v for u, v in zip(bc, normal))]

            start = [reference[0, 0], reference[2, 0], reference[2, 2], reference[3, 0], reference[3, 2]]
            root = mpmath.findroot(equations, start, tol=mpmath.mpf(10) ** -35)
        assert max(abs(float(v) - s) for v, s in zip(root, start)) <= 2.3e-16


@pytest.mark.parametrize("name", [*km.METHODS, km.BASELINE.name])
def test_predictor_never_returns_a_failed_configuration(name):
    """Entries a method flags, gets non-finite, or that lie in its failure zone come from the default."""
    geom = ks.StripGeometry.with_single_fold(1.3, 0.2, 0.9 * 0.45)
    phi = np.concatenate([EDGE_PHI, np.linspace(0, np.pi / 2, 13)])
    reference, _ = reference_full(geom, phi)
    prediction = km.predict_points(geom, phi, name)
    assert np.max(abs(prediction.points - reference)) < km.FAILURE_ERROR_M
    chosen = km.method(name)
    zone = chosen.zone(geom, km.path_inputs(geom, phi))
    assert prediction.fell_back[zone].all()
    if name == km.DEFAULT_METHOD:
        assert not prediction.fell_back.any()


def test_predictor_falls_back_where_the_tan_division_breaks_and_newton_stalls():
    geom = ks.StripGeometry.with_single_fold(1.7, 0.2, 0.5 * 0.65)
    phi = np.array([0.0, 1e-3, 0.8])
    raw = km.BASELINE.solve(geom, phi)
    assert not np.isfinite(raw.points[0]).all()  # 0/0 of Eq. 11 at the latch
    newton = km.METHODS["newton-rigid"].solve(geom, phi)
    assert not newton.ok[0] and newton.ok[2]  # the double root at flat, fine mid-phase
    for name in ("paper-fsolve", "newton-rigid"):
        prediction = km.predict_points(geom, phi, name)
        assert prediction.fell_back[0] and np.isfinite(prediction.points).all()


def test_tables_converge_at_fourth_order_in_their_spacing():
    geom = ks.StripGeometry.with_single_fold(1.7, 0.2, 0.585)
    phi = np.random.default_rng(5).uniform(0, np.pi / 2, 500)
    reference, _ = reference_full(geom, phi)
    errors = [np.max(abs(km.METHODS[f"table-phi-{n}"].solve(geom, phi).points - reference)) for n in km.TABLE_ENTRIES]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert errors[0] < km.FAILURE_ERROR_M and errors[-1] < 1e-12
    assert np.all(ratios > 40), ratios  # 4x the entries: ~256x smaller interpolation error


def test_bad_input_is_refused_with_the_parameter_named():
    geom = GEOMETRIES[2]
    with pytest.raises(ValueError, match="unknown kinematics method 'newton'"):
        km.predict_points(geom, 0.3, "newton")
    for name in ("closed-form-half-angle", "scipy-root", "table-phi-33"):
        with pytest.raises(ks.GeometryError, match="phi"):
            km.METHODS[name].solve(geom, np.array([0.1, -0.01]))
    for name in ("closed-form-size", "newton-size", "table-size-257"):
        with pytest.raises(ks.GeometryError, match="d/d_f"):
            km.METHODS[name].solve(geom, np.array([1.01]))
    with pytest.raises(ks.GeometryError, match="phi"):
        km.half_angle_points(geom, np.nan)
