"""One degree of freedom per released square: kinematics, reduction to the one-DOF model, energy."""
from dataclasses import replace

import numpy as np
import pytest

from deploy_ros.dynamics import integrate as di
from deploy_ros.dynamics.coupled import build_coupled_model, integrate_coupled
from deploy_ros.dynamics.environment import FLIGHT, GROUND, Environment
from deploy_ros.dynamics.loads import longeron_folds, outer_folds
from deploy_ros.dynamics.model import build_step_model
from deploy_ros.dynamics.properties import PROTOTYPE
from deploy_ros.dynamics.batten import batten_share
from deploy_ros.kinematics.analysis import with_fold_location
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.kinematics.module import connectors, module_from_progress, scheme_progress

MODULE, SCHEME = load_structure()
UNDAMPED = replace(PROTOTYPE, hinge_damping_nms_per_rad=0.0)
PULLED = Environment("pulled", "the retractor alone: no gravity, no air", 0.0, 0.0, False, True)


def _module_points(step, released_progress):
    partial, full = scheme_progress(MODULE, SCHEME, step, 0.0)
    full = full.copy()
    for column, square in enumerate(sorted(SCHEME[step].squares)):
        full[square - 1] = released_progress[column]
    points = module_from_progress(MODULE, partial, full).points
    inner, outer = connectors(MODULE, points)
    return np.concatenate([points, inner[:, None], outer[:, None]], axis=1)


def test_points_and_their_derivatives_are_the_module_kinematics_with_each_square_its_own_progress():
    model = build_coupled_model(MODULE, SCHEME, 1, PROTOTYPE)
    q, h = np.array([0.3, 0.7]), 1e-5
    points, jac, curv = model.kinematics(q)
    assert np.allclose(points, _module_points(1, q), atol=1e-12)
    for a in range(2):
        step = h * np.eye(2)[a]
        ahead, here, behind = (_module_points(1, q + s) for s in (step, 0 * step, -step))
        assert np.allclose(jac[a], (ahead - behind) / (2 * h), atol=1e-6)
        assert np.allclose(curv[a], (ahead - 2 * here + behind) / h ** 2, atol=1e-3)
    assert np.any(jac[1, 0] != 0)  # square 1 rides on square 3's motion through square 2's edge


@pytest.mark.parametrize("environment", [FLIGHT, GROUND.without_retractor()], ids=lambda e: e.label)
def test_the_symmetric_case_reduces_to_the_one_dof_model(environment):
    """One implementation of every load, evaluated two ways: sampled along the shared path and
    splined (one-DOF), or at each step (per square)."""
    # Squares released together and moved together: the sum of M's entries is the one-DOF m(p).
    together = build_coupled_model(MODULE, SCHEME, 1, PROTOTYPE, environment, cords=False)
    single = build_step_model(MODULE, SCHEME, 1, PROTOTYPE, environment)
    for p in (0.1, 0.5, 0.9):
        points, jac, _ = together.kinematics(np.array([p, p]))
        shared = jac.sum(axis=0).reshape(-1)
        assert shared @ together._weight_matrix @ shared == pytest.approx(float(single.mass(p)), rel=1e-6)
    # One square released, no cord taut: the same latch as the one-DOF reference, weight and drag included.
    alone = integrate_coupled(build_coupled_model(MODULE, SCHEME, 0, PROTOTYPE, environment), rtol=1e-10)
    reference = di.REFERENCE_DYNAMICS.integrate(build_step_model(MODULE, SCHEME, 0, PROTOTYPE, environment))
    assert alone.time_to_latch_s == pytest.approx(reference.time_to_latch_s, abs=1e-6)


def test_squares_two_and_three_deploy_in_turn_and_the_retractor_pulls_them_out_faster():
    free = integrate_coupled(build_coupled_model(MODULE, SCHEME, 1, PROTOTYPE))
    middle, outer = free.latch_s
    assert free.latched and middle < outer  # the middle square leads, as in the paper's FE model
    pulled = integrate_coupled(build_coupled_model(MODULE, SCHEME, 1, PROTOTYPE, PULLED))
    assert pulled.latched and pulled.time_to_latch_s < 0.5 * free.time_to_latch_s
    # In the first step the outer square is held: the retractor's pull ends on its hairpins.
    held = [integrate_coupled(build_coupled_model(MODULE, SCHEME, 0, PROTOTYPE, where)).time_to_latch_s
            for where in (FLIGHT, PULLED)]
    assert held[0] == held[1]


def test_a_latch_stops_its_square_with_an_impulse_that_takes_energy_from_the_others():
    """The middle square's latch is an inelastic impulse on its own coordinate: the outer square,
    which carries it through the z-stacking, keeps its generalized momentum and loses speed, and
    no latch ever hands kinetic energy over (Carnot)."""
    model = build_coupled_model(MODULE, SCHEME, 1, PROTOTYPE)
    history = integrate_coupled(model)
    assert all(energy > 0 for _, what, _, energy in history.absorbed if what == "latch")
    first = min(history.latch_s)
    before, after = (history.p_dot[np.flatnonzero(history.t < first)[-1]], history.p_dot[history.t == first][-1])
    assert after[0] == 0.0 and 0.0 < after[1] < before[1]


@pytest.mark.parametrize("environment", [FLIGHT, PULLED], ids=lambda e: e.name)
def test_energy_is_conserved_without_damping_and_falls_with_it(environment):
    for properties, conserved in ((UNDAMPED, True), (PROTOTYPE, False)):
        model = build_coupled_model(MODULE, SCHEME, 1, properties, environment)
        history = integrate_coupled(model, rtol=1e-9)
        first = min(history.latch_s)  # up to the first latch (a latch takes the square's kinetic energy)
        keep = np.flatnonzero(history.t < first - 1e-3)[::10]
        energy = np.array([model.energy(p, v) for p, v in zip(history.p[keep], history.p_dot[keep])])
        if conserved:
            assert np.ptp(energy) < 1e-6 * abs(energy[0])
        else:
            assert np.all(np.diff(energy) <= 1e-9 * abs(energy[0])) and energy[-1] < energy[0]


def test_a_fold_at_the_tip_of_the_shorter_longeron_forms_half_there_and_bends_the_batten():
    tip, middle = with_fold_location(MODULE, 1.0).squares[-1], with_fold_location(MODULE, 0.5).squares[-1]
    assert tip.geometry.le == 0.0 and outer_folds(tip, MODULE.section) == 1.5
    assert batten_share(tip.geometry, MODULE.section) == 0.5
    assert outer_folds(middle, MODULE.section) == 2.0
    arc = MODULE.section.radius_m * np.pi / 4
    assert longeron_folds(1.0, arc / 4, MODULE.section) == pytest.approx(1.75)
    # The configured hairpins keep the whole fold arc on L2: two full folds per square, no batten bent.
    drives = [build_step_model(MODULE, SCHEME, step, PROTOTYPE).drive for step in (0, 1)]
    assert [drive.full for drive in drives] == pytest.approx([2.0, 4.0])
    assert [drive.full_batten for drive in drives] == [0.0, 0.0]


def test_the_retractor_tension_falls_linearly_to_flat_and_its_potential_is_its_work():
    model = build_coupled_model(MODULE, SCHEME, 1, PROTOTYPE, PULLED)
    pull = model.retractor
    assert pull.tension(pull.radius_star_m) == PROTOTYPE.retractor_tension_star_n
    assert pull.tension(pull.radius_flat_m) == PROTOTYPE.retractor_tension_flat_n
    r, h = 0.5 * (pull.radius_star_m + pull.radius_flat_m), 1e-6
    assert (pull.potential(r + h) - pull.potential(r - h)) / (2 * h) == pytest.approx(-pull.tension(r), rel=1e-8)
