"""The half-strip model keeps every rigid-panel invariant, for random admissible geometries."""
import numpy as np
import pytest

from deploy_ros.kinematics import strip as ks
from deploy_ros.kinematics.constraints import invariant_residuals, solve_full_newton
from strip_samples import random_strip_size

TOL = 1e-12


def random_geometries(n, seed=7):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        L1, b, half_l2 = random_strip_size(rng)
        d1, d2 = np.sort(rng.uniform(0, half_l2, 2))
        if rng.random() < 0.2:
            d1 = 0.0  # the two symmetric inner folds merged at the centre
        if rng.random() < 0.2:
            d2 = half_l2  # outer fold at the tip of the shorter longeron
        yield ks.StripGeometry(L1, b, d1, d2)


GEOMETRIES = list(random_geometries(60))


def beyond_tip_geometries(n, seed=11):
    """Strips whose outer fold crosses the diagonal batten, with and without an inner fold."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        L1, b, half_l2 = random_strip_size(rng)
        d2 = half_l2 + rng.uniform(0.01, 0.99) * b
        if k % 2:
            yield ks.StripGeometry.with_single_fold(L1, b, d2)
        else:
            yield ks.StripGeometry(L1, b, rng.uniform(0, half_l2 * 0.99), d2)


BEYOND_TIP = list(beyond_tip_geometries(20))


@pytest.mark.parametrize("geom", BEYOND_TIP)
def test_every_invariant_holds_with_the_fold_beyond_the_tip(geom):
    """Beyond L2's tip the fold crosses the batten at E: its lengths, E and C on the diagonal
    plane, L2 straight on the inner panel, panels flat; both phases, and they join."""
    assert geom.beyond_tip
    phi = np.linspace(0, np.pi / 2, 41)
    states = [ks.full_from_phi(geom, phi)]
    if not geom.single_fold:
        states.append(ks.partial_from_theta(geom, np.linspace(np.pi / 4, np.pi / 2, 41)))
        end, start = ks.partial_from_theta(geom, np.pi / 2), ks.full_from_phi(geom, np.pi / 2)
        assert np.max(abs(end.points - start.points)) < TOL
    for state in states:
        worst = {name: float(np.max(abs(r))) for name, r in invariant_residuals(geom, state.points).items()}
        assert max(worst.values()) < TOL * max(geom.L1, 1), worst


def test_moving_the_fold_across_the_tip_is_continuous():
    """At the tip the crossing E is at D from both sides: the two layouts meet."""
    L1, b = 1.3, 0.2
    tip = (L1 - 2 * b) / 2
    phi = np.linspace(0, np.pi / 2, 17)
    inside = ks.full_from_phi(ks.StripGeometry.with_single_fold(L1, b, tip * (1 - 1e-9)), phi).points
    beyond = ks.full_from_phi(ks.StripGeometry.with_single_fold(L1, b, tip * (1 + 1e-9)), phi).points
    assert np.max(abs(inside - beyond)) < 1e-8


@pytest.mark.parametrize("geom", GEOMETRIES[:30])
def test_every_invariant_holds_in_both_phases(geom):
    theta = np.linspace(np.pi / 4, np.pi / 2, 41)
    phi = np.linspace(0, np.pi / 2, 41)
    for state in (ks.partial_from_theta(geom, theta), ks.full_from_phi(geom, phi)):
        residuals = invariant_residuals(geom, state.points)
        worst = {name: float(np.max(abs(r))) for name, r in residuals.items()}
        assert max(worst.values()) < TOL * max(geom.L1, 1), worst


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_partial_ends_where_full_starts(geom):
    end = ks.partial_from_theta(geom, np.pi / 2)
    start = ks.full_from_phi(geom, np.pi / 2)
    assert np.max(abs(end.points - start.points)) < TOL
    assert end.size == pytest.approx(start.size, abs=TOL)
    assert np.degrees(end.outer_fold) == pytest.approx(ks.STAR_FOLD_DEG, abs=1e-9)


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_end_points_star_and_flat_square(geom):
    star = ks.partial_from_theta(geom, np.pi / 4)
    assert np.degrees(star.inner_fold) == pytest.approx(135.0, abs=1e-9)
    assert np.degrees(star.outer_fold) == pytest.approx(180.0, abs=1e-9)
    assert star.size == pytest.approx(geom.star_size, abs=TOL)
    # In the star the strip stands vertical and everything beyond B'E' lies on the diagonal plane.
    pts = star.points
    for name in ("B'", "B", "C", "D", "E", "E'"):
        p = pts[ks.POINT_NAMES.index(name)]
        assert p[0] == pytest.approx(p[1], abs=TOL), name
    flat = ks.full_from_phi(geom, 0.0)
    assert flat.size == pytest.approx(1.0, abs=TOL)
    assert np.degrees(flat.outer_fold) == pytest.approx(180.0, abs=1e-9)
    assert np.max(abs(flat.points[:, 2])) < TOL  # flat in z = 0
    c = flat.points[ks.POINT_NAMES.index("C")]
    assert 2 * np.sqrt(2) * c[0] == pytest.approx(np.sqrt(2) * geom.L1, abs=TOL)  # d_f is the square's diagonal


def test_full_fold_angle_against_phi_does_not_depend_on_fold_location():
    phi = np.linspace(0, np.pi / 2, 91)
    curves = np.array([ks.full_from_phi(g, phi).outer_fold for g in GEOMETRIES])
    assert np.max(np.ptp(curves, axis=0)) < 1e-13
    # ... and it runs monotonically from 135 deg (end of partial) to 180 deg (flat).
    assert np.all(np.diff(curves[0]) < 0)


def test_partial_fold_angles_against_theta_do_not_depend_on_fold_location():
    theta = np.linspace(np.pi / 4, np.pi / 2, 46)
    inner = np.array([ks.partial_from_theta(g, theta).inner_fold for g in GEOMETRIES])
    outer = np.array([ks.partial_from_theta(g, theta).outer_fold for g in GEOMETRIES])
    assert np.max(np.ptp(inner, axis=0)) == 0 and np.max(np.ptp(outer, axis=0)) == 0


@pytest.mark.parametrize("geom", GEOMETRIES[:20])
def test_size_and_angle_parameterizations_agree(geom):
    phi = np.linspace(0, np.pi / 2, 25)
    by_phi = ks.full_from_phi(geom, phi)
    by_size = ks.full_from_size(geom, by_phi.size)
    by_angle = ks.full_from_angle(geom, by_phi.outer_fold)
    # Near the flat latch d/d_f stops changing with the angle, so the size route loses digits
    # there (intrinsically: d(size)/d(psi) -> 0); compare its points, which stay well-conditioned.
    assert np.max(abs(by_size.points - by_phi.points)) < 1e-7
    assert np.max(abs(by_angle.points - by_phi.points)) < TOL
    theta = np.linspace(np.pi / 4, np.pi / 2, 25)
    part = ks.partial_from_theta(geom, theta)
    assert np.max(abs(ks.partial_from_size(geom, part.size).points - part.points)) < 1e-7
    assert np.max(abs(ks.partial_from_angle(geom, part.inner_fold).points - part.points)) < TOL


@pytest.mark.parametrize("geom", GEOMETRIES[:20])
def test_newton_on_the_rigid_constraints_matches_the_closed_form_or_says_it_failed(geom):
    phi = np.linspace(0.0, np.pi / 2, 37)
    result = solve_full_newton(geom, phi)
    error = np.max(abs(result.state.points - ks.full_from_phi(geom, phi).points), axis=(-1, -2))
    # Never a wrong answer reported as good (near the flat double root only ~sqrt(eps) precision).
    assert np.all(error[result.converged & (phi >= 0.2)] < 1e-11)
    assert np.all(error[result.converged] < 1e-7)
    # Away from the flat latch and with an end segment ED of some length it always succeeds.
    if geom.le > 0.2 * geom.b:
        assert result.converged[phi >= 0.2].all()


def test_newton_degrades_at_the_flat_latch_where_the_constraints_bifurcate():
    """At phi = 0 the end-panel angle is a double root (cos psi = 1): Newton slows to linear
    convergence and says so instead of claiming full precision."""
    geom = GEOMETRIES[0]
    geom = ks.StripGeometry(1.7, 0.2, 0.1, 0.4)
    result = solve_full_newton(geom, np.array([0.0, 0.3]))
    assert list(result.converged) == [False, True]
    error = np.max(abs(result.state.points - ks.full_from_phi(geom, [0.0, 0.3]).points), axis=(-1, -2))
    assert 1e-12 < error[0] < 1e-5 and error[1] < 1e-12


def test_newton_on_the_papers_cd_equation_converges_only_linearly():
    """Eq. 9c |CD| = sqrt(2) b is a tangency: Newton on it stalls where the rigid set converges."""
    geom = ks.StripGeometry(1.7, 0.2, 0.1, 0.4)
    phi = np.linspace(0.2, 1.4, 7)
    paper = solve_full_newton(geom, phi, equations="paper", max_iter=25)
    rigid = solve_full_newton(geom, phi, equations="rigid", max_iter=25)
    assert rigid.converged.all()
    assert not paper.converged.any()
    assert np.max(abs(paper.state.points - rigid.state.points)) > 1e-10


@pytest.mark.parametrize("kwargs, param", [
    (dict(L1=1.0, b=0.6, d1=0.0, d2=0.1), "b"),
    (dict(L1=1.0, b=0.1, d1=0.3, d2=0.2), "d2"),
    (dict(L1=1.0, b=0.1, d1=0.1, d2=0.5), "d2"),  # at L1/2: the fold would leave the strip
    (dict(L1=-1.0, b=0.1, d1=0.0, d2=0.1), "L1"),
    (dict(L1=float("nan"), b=0.1, d1=0.0, d2=0.1), "L1"),
    (dict(L1=1.0, b=0.1, d1=-0.01, d2=0.1), "d1"),
    (dict(L1=1.0, b=float("inf"), d1=0.0, d2=0.1), "b"),
])
def test_inadmissible_geometry_is_refused_naming_the_parameter(kwargs, param):
    with pytest.raises(ks.GeometryError, match=rf"^{param}\b"):
        ks.StripGeometry(**kwargs)


def test_out_of_range_parameters_are_refused_not_extrapolated():
    geom = GEOMETRIES[1]
    with pytest.raises(ks.GeometryError, match="d/d_f"):
        ks.full_from_size(geom, 1.0001)
    with pytest.raises(ks.GeometryError, match="d/d_f"):
        ks.partial_from_size(geom, [geom.star_size, np.nan])
    with pytest.raises(ks.GeometryError, match="phi"):
        ks.full_from_phi(geom, -1e-3)
    with pytest.raises(ks.GeometryError, match="fold angle"):
        ks.partial_from_angle(geom, np.radians(134.0))
    single = ks.StripGeometry.with_single_fold(1.0, 0.1, 0.2)
    with pytest.raises(ks.GeometryError, match="no partial phase"):
        ks.partial_from_theta(single, np.pi / 3)


def test_vectorized_over_any_parameter_shape():
    geom = GEOMETRIES[2]
    phi = np.random.default_rng(1).uniform(0, np.pi / 2, (3, 4, 5))
    state = ks.full_from_phi(geom, phi)
    assert state.points.shape == (3, 4, 5, 8, 3)
    assert state.size.shape == (3, 4, 5)
    single = ks.full_from_phi(geom, phi[1, 2, 3])
    assert np.array_equal(single.points, state.points[1, 2, 3])
