"""The module model reproduces the paper's qualitative conclusions (Sec. III.C) by itself."""
from dataclasses import replace

import numpy as np
import pytest

from deploy_ros.kinematics.analysis import (attachment_trace, joint_excess, max_height_ratio,
                                            with_fold_location)
from deploy_ros.kinematics.structure_file import load_structure, parse_scheme
from deploy_ros.kinematics.constraints import invariant_residuals
from deploy_ros.kinematics.module import (Module, ReleaseStep, SquareLoop, cord_lengths, module_state,
                                          scheme_from_groups)
from deploy_ros.kinematics.strip import GeometryError

MODULE, SCHEME = load_structure()
FIG10_HEIGHTS = (0.0, 0.25, 0.5, 0.75, 1.0)  # h/b of the attachment point O
ONE_AT_A_TIME = parse_scheme("1|2|3")
TWO_STEP = parse_scheme("1|2,3")


def test_default_prototype_is_three_squares_of_1p7_m_released_in_two_steps():
    assert MODULE.n == 3
    assert MODULE.squares[-1].L1 == pytest.approx(1.7)
    assert SCHEME == TWO_STEP


def test_every_strip_keeps_its_invariants_and_the_module_ends_flat():
    tau = np.linspace(0, 1, 21)
    for step in range(len(SCHEME)):
        state = module_state(MODULE, SCHEME, step, tau)
        for k, sq in enumerate(MODULE.squares):
            # Stacking mirrors and translates each strip in z: every invariant but the anchor z_A = 0 holds.
            residuals = invariant_residuals(sq.geometry, state.points[:, k])
            del residuals["z_A = 0"]
            assert max(float(np.max(abs(r))) for r in residuals.values()) < 1e-12
    flat = module_state(MODULE, SCHEME, len(SCHEME), 0.0)
    assert np.max(abs(flat.points[..., 2])) < 1e-12
    assert np.allclose(flat.size, 1.0)


def test_phases_are_continuous_across_release_steps():
    for step in range(len(SCHEME) - 1):
        end = module_state(MODULE, SCHEME, step, 1.0).points
        start = module_state(MODULE, SCHEME, step + 1, 0.0).points
        assert np.max(abs(end - start)) < 1e-12


def test_max_height_grows_as_the_fold_moves_towards_the_strip_centre():
    fractions = np.linspace(0.0, 1.0, 11)
    ratios = np.array([max_height_ratio(with_fold_location(MODULE, f), SCHEME) for f in fractions])
    assert np.all(np.diff(ratios) < 0)
    assert ratios[0] > 2.0  # fold at the centre: more than double the folded height (paper Sec. III.C)
    assert ratios[-1] == pytest.approx(1.0, abs=1e-9)  # fold at the tip: no out-of-plane rise


def test_joint_distance_excess_grows_towards_the_centre_and_with_joint_spacing():
    b = MODULE.folded_height
    spacing = [0.2 * np.sqrt(2) * b, 0.8 * np.sqrt(2) * b]
    for js in spacing:
        excess = [joint_excess(with_fold_location(MODULE, f, js), SCHEME) for f in (0.0, 0.25, 0.5, 0.75)]
        assert np.all(np.diff(excess) < 0)
    for f in (0.0, 0.5, 0.9):
        small, large = (joint_excess(with_fold_location(MODULE, f, js), SCHEME) for js in spacing)
        assert large > small


@pytest.mark.parametrize("h_over_b", FIG10_HEIGHTS)
def test_one_square_at_a_time_is_incompatible_with_a_fixed_centre_cord(h_over_b):
    module = replace(MODULE, attachment_height=h_over_b * MODULE.folded_height)
    trace = attachment_trace(module, ONE_AT_A_TIME)
    if h_over_b < 0.5:
        assert trace.max_excess > 0.01  # OD overstretches the cord by more than 10 mm
    # In every case, once the cord is taut the innermost point is dragged away from it again.
    assert trace.centre_travel() > 0.01


def test_two_step_with_cord_at_the_top_rises_monotonically_to_the_cord_then_stays():
    module = replace(MODULE, attachment_height=MODULE.folded_height)  # h/b = 1
    trace = attachment_trace(module, TWO_STEP, samples_per_step=201)
    first, rest = trace.od[:201], trace.od[201:]  # step 1, then step 2
    assert np.all(np.diff(first) > 0)
    assert first[-1] == pytest.approx(trace.cord, abs=1e-12)
    assert np.max(abs(rest - trace.cord)) < 1e-12
    assert trace.max_excess <= 1e-12


def test_cords_have_their_flat_lengths():
    od, jd = cord_lengths(MODULE)
    sq1 = MODULE.squares[0]
    assert od == pytest.approx(np.hypot(np.sqrt(2) * (sq1.L1 - 2 * sq1.b) / 2, MODULE.attachment_height))
    gaps = [(MODULE.squares[k + 1].geometry.L2 - MODULE.squares[k].L1) / 2 for k in range(MODULE.n - 1)]
    # Flat, neighbouring diagonal battens lie on one line, one strip width plus the gap apart.
    assert jd == pytest.approx(np.sqrt(2) * (0.2 + np.array(gaps)) - MODULE.joint_spacing)


@pytest.mark.parametrize("groups, message", [
    ([[1], [2]], "square 3 is never released"),
    ([[1, 2], [2, 3]], "released in steps 1 and 2"),
    ([[1], [4], [2, 3]], "unknown square 4"),
])
def test_bad_schemes_are_refused(groups, message):
    with pytest.raises(GeometryError, match=message):
        MODULE.check_scheme(scheme_from_groups(groups))


def test_partial_release_of_an_inner_fold_then_full_release():
    inner = MODULE.squares[0]
    squares = (replace(inner, d_inner=0.05),) + MODULE.squares[1:]
    module = replace(MODULE, squares=squares)
    scheme = (ReleaseStep(full=frozenset(), partial=frozenset({1})),
              ReleaseStep(full=frozenset({1})), ReleaseStep(full=frozenset({2, 3})))
    tau = np.linspace(0, 1, 11)
    state = module_state(module, scheme, 0, tau)
    assert np.degrees(state.inner_fold[0, 0]) == pytest.approx(135)
    assert np.degrees(state.inner_fold[-1, 0]) == pytest.approx(180)
    assert np.max(abs(module_state(module, scheme, 0, 1.0).points - module_state(module, scheme, 1, 0.0).points)) < 1e-12
    with pytest.raises(GeometryError, match="inner fold that no step releases"):
        module.check_scheme(scheme[1:])


def test_squares_that_cannot_lie_flat_are_refused_with_the_overlap():
    # Flat, square 1's L1 longeron and square 2's L2 longeron stand 10 mm apart; their flanges need 28.7 mm.
    with pytest.raises(GeometryError, match=r"squares 1 and 2 overlap by 18\.7 mm when flat"):
        Module((SquareLoop(1.0, 0.2, 0.2), SquareLoop(1.42, 0.2, 0.3)), 0.1, 0.2, MODULE.section)
    assert MODULE.section.reach_m == pytest.approx(0.0143471, abs=1e-7)  # 2 R sin(alpha/2), R = 10 mm
