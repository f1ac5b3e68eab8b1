"""Reduced-order release dynamics: inertia from the kinematics, energy balance, latching, gravity."""
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import simpson

from deploy_ros.dynamics import integrate as di
from deploy_ros.dynamics.environment import FLIGHT, GROUND
from deploy_ros.dynamics.loads import sheet_triangles, square_rods
from deploy_ros.dynamics.model import build_step_model
from deploy_ros.dynamics.properties import PROTOTYPE, PrototypeProperties, property_table
from deploy_ros.dynamics.levels import level_timing
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.kinematics.module import module_state
from deploy_ros.kinematics.strip import POINT_NAMES

MODULE, SCHEME = load_structure()
UNDAMPED = replace(PROTOTYPE, hinge_damping_nms_per_rad=0.0)


def test_generalized_mass_is_the_kinetic_energy_of_every_rod_sheet_and_connector():
    """m(p) against rods sampled along their length and the sheet over the panels at its
    triangles' edge midpoints (both exact for the quadratic |v|^2; velocities by a separate
    central difference)."""
    step, p, h = 1, 0.37, 1e-4
    model = build_step_model(MODULE, SCHEME, step, PROTOTYPE)
    before, here, after = (module_state(MODULE, SCHEME, step, q).points for q in (p - h, p, p + h))
    velocity = (after - before) / (2 * h)
    index = {name: i for i, name in enumerate(POINT_NAMES)}
    along = np.linspace(0, 1, 3)[:, None]  # Simpson: exact for the quadratic |v|^2
    expected = 0.0
    for k in range(MODULE.n):
        for (start, end), per_length in square_rods(MODULE.squares[k], MODULE.section, PROTOTYPE):
            i, j = index[start], index[end]
            length = np.linalg.norm(here[k, j] - here[k, i])
            speed2 = np.sum(((1 - along) * velocity[k, i] + along * velocity[k, j]) ** 2, axis=-1)
            expected += per_length * length * simpson(speed2, x=along[:, 0])
        for triangle in sheet_triangles(MODULE.squares[k]):
            a, b, c = (here[k, i] for i in triangle)
            area = 0.5 * np.linalg.norm(np.cross(b - a, c - a))
            v = [velocity[k, i] for i in triangle]
            midpoints = [(v[0] + v[1]) / 2, (v[1] + v[2]) / 2, (v[2] + v[0]) / 2]
            expected += PROTOTYPE.sheet_areal_density_kg_m2 * area * sum(np.sum(m * m) for m in midpoints) / 3
        c, d, vc, vd = here[k, 2], here[k, 3], velocity[k, 2], velocity[k, 3]
        for sign in (-1, 1):
            fraction = (1 + sign * MODULE.joint_spacing / np.linalg.norm(c - d)) / 2
            expected += PROTOTYPE.connector_mass_kg * np.sum((vd + fraction * (vc - vd)) ** 2)
    assert model.mass(p) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("step", [0, 1])
def test_without_damping_the_folds_energy_becomes_kinetic_energy_at_the_latch(step):
    model = build_step_model(MODULE, SCHEME, step, UNDAMPED)
    history = di.REFERENCE_DYNAMICS.integrate(model)
    assert history.latched
    energy = [model.energy(p, v) for p, v in zip(history.p, history.p_dot)]
    assert np.ptp(energy) < 1e-8 * energy[0]
    stored = model.potentials(0.0)["folds"]
    kinetic = 0.5 * model.mass(1.0) * history.p_dot[-1] ** 2
    assert kinetic == pytest.approx(stored, rel=1e-8)


def test_release_history_reports_latch_time_and_peak_rate():
    model = build_step_model(MODULE, SCHEME, 0, PROTOTYPE)
    reference = di.REFERENCE_DYNAMICS.integrate(model)
    events = di.integrate_with_events(model, "RK45", rtol=1e-8, atol=1e-10)
    assert events.latched and 0.05 < reference.time_to_latch_s < 5.0
    assert events.time_to_latch_s == pytest.approx(reference.time_to_latch_s, abs=1e-6)
    assert 0 < events.peak_fold_rate_rad_s == pytest.approx(reference.peak_fold_rate_rad_s, rel=1e-5)
    assert np.all(np.diff(events.p) >= 0) and events.progress(10.0) == 1.0 and events.progress(0.0) == 0.0
    for dt in (1e-3, 1e-2):
        fixed = di.integrate_fixed_step(model, dt)
        late = fixed.time_to_latch_s - reference.time_to_latch_s
        assert 0 <= late <= dt + 1e-12  # noticed at the first step end past the latch


def test_without_its_offload_gravity_holds_the_inner_square_and_the_offload_lets_it_go():
    """Unloaded, the inner square's tip would have to rise against the full weight first: the
    release does not start, the star being a hard stop. The nominal offload carries 90 % of the
    weight, and it opens, slowed by the air; the outer pair, which the weight helps, still latches."""
    unloaded = replace(PROTOTYPE, offload_fraction=0.0)
    held = build_step_model(MODULE, SCHEME, 0, unloaded, GROUND.without_retractor())
    test = di.integrate_with_events(held)
    assert not test.latched and test.time_to_latch_s == np.inf
    assert np.all(test.progress(np.linspace(0, di.HORIZON_S, 11)) == 0.0)
    assert di.integrate_fixed_step(held, 1e-3).progress(1.0) == 0.0
    assert di.integrate_with_events(build_step_model(MODULE, SCHEME, 1, unloaded, GROUND.without_retractor())).latched
    space, ground = (di.integrate_with_events(build_step_model(MODULE, SCHEME, 0, PROTOTYPE, where))
                     for where in (FLIGHT, GROUND.without_retractor()))
    assert ground.latched and ground.time_to_latch_s > space.time_to_latch_s


def test_timing_profile_runs_from_release_to_latch():
    timing = level_timing("one-dof", MODULE, SCHEME)
    for j in range(len(SCHEME)):
        duration = timing.duration_s(j)
        t = np.linspace(0, duration, 50)
        progress = [timing.progress(j, v) for v in t]
        assert progress[0] == 0 and progress[-1] == 1 and np.all(np.diff(progress) >= -1e-12)
        assert timing.progress(j, duration + 5) == 1


def test_properties_are_documented_and_bad_values_refused():
    rows = property_table(MODULE.section)
    assert {"batten_thickness_m", "fold_propagation_moment"} <= {r["name"] for r in rows}
    assert all(r["source"] in ("paper", "nominal", "derived") and r["unit"] for r in rows)
    assert next(r for r in rows if r["name"] == "batten_thickness_m")["source"] == "paper"
    with pytest.raises(ValueError, match="laminate_thickness_m"):
        PrototypeProperties(laminate_thickness_m=-1e-6)
    with pytest.raises(ValueError, match="peak_to_propagation_moment"):
        PrototypeProperties(peak_to_propagation_moment=0.5)
    with pytest.raises(ValueError, match="unknown dynamics method"):
        di.dynamics_method("euler")
    with pytest.raises(ValueError, match="dt"):
        di.integrate_fixed_step(build_step_model(MODULE, SCHEME, 0, PROTOTYPE), 0.0)
    with pytest.raises(ValueError, match="step"):
        build_step_model(MODULE, SCHEME, 2, PROTOTYPE)
