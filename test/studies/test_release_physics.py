"""The release model's physics proved by its invariants: the energy balance of every release at
every level with dynamics, the partial phase's fold transfer, the drag and the sheet, strip
continuity, the retractor's pull on the path, and the fold location set by the hairpin."""
from dataclasses import replace

import numpy as np
import pytest

from deploy_ros.benchmark.fidelity import strip_continuity_m
from deploy_ros.dynamics.energy import release_balance
from deploy_ros.dynamics.environment import FLIGHT, GROUND
from deploy_ros.dynamics.levels import ONE_DOF, REFERENCE, predict, predict_step
from deploy_ros.dynamics.loads import PanelDrag, module_points, sheet_triangles, square_mass, subdivided_centroids
from deploy_ros.dynamics.properties import PROTOTYPE
from deploy_ros.kinematics.module import ReleaseStep, module_from_progress, release_progress
from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, load_structure, structure_section
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.planning.placement import HAIRPIN_CLAMP_RANGE_M, hairpin_fraction, unbent_fraction, with_set_fold

MODULE, SCHEME = load_structure()
TIGHT, _ = load_structure("config/prototype_1p7m_tight.yaml")
ENVIRONMENTS = (FLIGHT, GROUND, GROUND.without_retractor())
BALANCE_TOLERANCE = 2e-6
"""Relative residual of a release's energy balance: the integrators run at rtol 1e-8."""


@pytest.fixture(scope="module")
def predictions():
    """Every release of the default structure at both dynamics levels in every environment."""
    return {(level, where.label): predict(level, MODULE, SCHEME, PROTOTYPE, where)
            for level in (ONE_DOF, REFERENCE) for where in ENVIRONMENTS}


def test_every_release_balances_its_energy_at_every_level_and_in_every_environment(predictions):
    """The work of the folds, battens, gravity, offload, retractor, cords, damping and drag is the
    kinetic energy the latches take, to the integrators' tolerance; each term has the sign its
    physics gives it."""
    for (level, where), steps in predictions.items():
        for step in steps:
            balance = release_balance(step)
            assert balance.relative_residual < BALANCE_TOLERANCE, (level, where, step.squares, balance.as_dict())
            work = balance.work_j
            assert work["folds"] > 0 and work["damping"] < 0 and balance.absorbed_j["latch"] > 0
            assert work["drag"] < 0 if where != "flight" else work["drag"] == 0
            assert work["gravity"] == pytest.approx(-work["offload"] / PROTOTYPE.offload_fraction) if where != "flight" \
                else work["gravity"] == 0
            assert (work["retractor"] > 0) == (where == "ground" and 3 in step.squares)


def test_a_jammed_release_balances_with_the_energy_the_contact_takes():
    for level in (ONE_DOF, REFERENCE):
        step = predict_step(level, TIGHT, SCHEME, 0, PROTOTYPE, FLIGHT)
        balance = release_balance(step)
        assert step.jammed and balance.absorbed_j["contact"] > 0 and "latch" not in balance.absorbed_j
        assert balance.relative_residual < BALANCE_TOLERANCE


def _with_inner_fold():
    """The default module with an inner fold on square 1, released partially first."""
    squares = (replace(MODULE.squares[0], d_inner=0.05),) + MODULE.squares[1:]
    scheme = (ReleaseStep(full=frozenset(), partial=frozenset({1})), ReleaseStep(full=frozenset({1})),
              ReleaseStep(full=frozenset({2, 3})))
    return replace(MODULE, squares=squares), scheme


@pytest.mark.parametrize("level", [ONE_DOF, REFERENCE])
def test_a_partial_release_alone_stalls_at_the_barrier_of_the_fold_it_forms(level):
    """While B'E' opens, BE forms: with rigid panels the fold transfers, and forming it needs the
    peak moment, four times the plateau the opening fold drives with. The release rocks on the
    straight branch and stops short of the snap; with a peak of 1.5 plateaus it snaps, loses the
    drop from the peak, and then coasts on equal plateaus without reaching the latch."""
    module, scheme = _with_inner_fold()
    stalled = predict_step(level, module, scheme, 0, PROTOTYPE, FLIGHT)
    snap_progress = 4 * PROTOTYPE.snap_rotation_rad / np.pi
    assert not stalled.latched and np.max(stalled.history.p) < snap_progress
    balance = release_balance(stalled)
    assert balance.work_j["forming"] < 0 < balance.work_j["folds"] and "snap" not in balance.absorbed_j
    assert balance.relative_residual < BALANCE_TOLERANCE
    snapping = predict_step(level, module, scheme, 0, replace(PROTOTYPE, peak_to_propagation_moment=1.5), FLIGHT)
    balance = release_balance(snapping)
    assert not snapping.latched and np.max(snapping.history.p) > snap_progress
    assert balance.absorbed_j["snap"] > 0 and balance.relative_residual < BALANCE_TOLERANCE


def test_the_drag_of_a_plate_turning_about_its_edge_converges_to_the_integral():
    """1/2 rho C_d omega^2 L b^4 / 4 about the edge; one centroid per triangle gives two thirds of it."""
    b, length = 0.2, 0.85
    corners = np.array([[0, 0, 0], [length, 0, 0], [length, b, 0], [0, b, 0]], dtype=float)
    rate = np.zeros((1, 4, 3))
    rate[0, :, 2] = corners[:, 1]  # turning about the x axis: normal velocity y
    exact = -0.5 * length * b ** 4 / 4
    ratios = []
    for levels in (0, 3):
        centroids = subdivided_centroids(levels)
        drag = PanelDrag(0.5, np.array([[0, 1, 2], [0, 2, 3]]), np.full(2, b * length / 2) / len(centroids), centroids)
        ratios.append(drag.force(corners, rate, np.ones(1))[0] / exact)
    assert ratios[0] == pytest.approx(2 / 3) and ratios[1] == pytest.approx(1, abs=6e-3)


def test_the_sheet_is_its_areal_density_over_the_panels():
    flat = module_points(MODULE, np.ones(MODULE.n), np.ones(MODULE.n))
    for k, square in enumerate(MODULE.squares):
        mass = square_mass(square, MODULE.section, PROTOTYPE, flat[k])
        area = (square.L1 + square.geometry.L2) / 2 * square.b / 2  # half a trapezoid
        assert mass.sheet_kg == pytest.approx(PROTOTYPE.sheet_areal_density_kg_m2 * area, rel=1e-9)
        assert len(sheet_triangles(square)) >= 4
    without = predict_step(ONE_DOF, MODULE, SCHEME, 0, replace(PROTOTYPE, sheet_areal_density_kg_m2=1e-9))
    with_sheet = predict_step(ONE_DOF, MODULE, SCHEME, 0)
    assert with_sheet.time_to_latch_s > without.time_to_latch_s


def test_every_strip_stays_continuous_under_a_per_square_scatter():
    """Each square is one symmetric body: its eight half-strips share its progress and its
    properties, so A and F of a strip's two halves coincide on the mid-plane. Two halves at
    different progress (what per-arm properties did) are torn apart by centimetres."""
    scatter = tuple(replace(PROTOTYPE, laminate_thickness_m=PROTOTYPE.laminate_thickness_m * f) for f in (0.95, 1.0, 1.05))
    step = predict_step(REFERENCE, MODULE, SCHEME, 1, PROTOTYPE, FLIGHT, square_properties=scatter)
    plain = predict_step(REFERENCE, MODULE, SCHEME, 1, PROTOTYPE, FLIGHT)
    assert step.latch_s != plain.latch_s  # the scatter acts
    partial, full = np.zeros((200, 3)), np.zeros((200, 3))
    full[:, 0] = 1.0
    full[:, 1:] = step.progress(np.linspace(0, step.duration_s, 200))
    points = module_from_progress(MODULE, partial, full).points
    assert strip_continuity_m(points) <= 1e-12
    lagging = full.copy()
    lagging[:, 1:] = np.clip(lagging[:, 1:] - 0.1, 0, 1)
    assert strip_continuity_m(points, module_from_progress(MODULE, partial, lagging).points) > 0.01


@pytest.fixture(scope="module")
def pull_sweep(predictions):
    """Release 2 at the reference in a ground test at a few folded tensions (flat a third of it)."""
    sweep = {tension: predict_step(REFERENCE, MODULE, SCHEME, 1, replace(
        PROTOTYPE, retractor_tension_star_n=tension, retractor_tension_flat_n=tension / 3), GROUND)
        for tension in (0.0, 0.25, 0.5, 0.66, 0.67)}
    return sweep | {PROTOTYPE.retractor_tension_star_n: predictions[REFERENCE, "ground"][1]}


def test_the_retractor_pull_invalidates_the_path_over_most_of_its_range(predictions, pull_sweep):
    """The outer connector's pull, newtons on folds that carry millinewton-metres: the moment it
    puts across square 3's fold beyond the fold axis grows with the tension and passes the
    longerons' peak fold moment well inside 0-4 N; without the retractor nothing is checked."""
    ground = {level: predictions[level, "ground"][1] for level in (ONE_DOF, REFERENCE)}
    for step in ground.values():
        assert not step.credible and not step.pull.valid
        outer = next(square for square in step.pull.squares if square.square == 3)
        assert outer.fold_moment_ratio > 1 and outer.fold_inplane_nm > outer.fold_twist_nm
    assert all(predictions[REFERENCE, label][1].pull is None for label in ("flight", "ground, retractor off"))
    ratios = [pull_sweep[tension].pull.worst_ratio for tension in (0.0, 0.5, 3.0)]
    assert ratios[0] == 0.0 and ratios[1] < 1.0 < ratios[2]


def test_the_hairpin_sets_a_fold_location_below_1_and_release_1_is_continuous_through_the_tip():
    """The configured placement is the hairpin whose inner edge is half a fold arc and the
    placement tolerance inside the L2 tip (clamp 6.9 mm); release 1's latch runs smoothly through
    a fold at the tip, where the batten takes half."""
    tolerance = PlanningLimits.from_parameters(structure_section(DEFAULT_STRUCTURE)["planning"]).hairpin_placement_tolerance_m
    clamp = MODULE.section.star_fold_arc_m / 2 + tolerance
    assert clamp == pytest.approx(6.9e-3, abs=0.05e-3) and HAIRPIN_CLAMP_RANGE_M[0] < clamp < HAIRPIN_CLAMP_RANGE_M[1]
    for square in MODULE.squares:
        assert hairpin_fraction(square, clamp) == pytest.approx(unbent_fraction(square, MODULE, tolerance))
        assert square.d_outer / (square.geometry.L2 / 2) == pytest.approx(hairpin_fraction(square, clamp), abs=1e-5)
    fractions = np.array([0.95, 0.98, 0.99, 0.999, 1.0, 1.001])
    latch = np.array([predict_step(ONE_DOF, with_set_fold(MODULE, [1], f), SCHEME, 0).time_to_latch_s for f in fractions])
    assert np.all(np.diff(latch) < 0)  # the bent batten adds drive as the fold moves out
    assert abs(latch[4] - latch[3]) < 0.01 and abs(latch[5] - latch[4]) < 0.01  # no jump at the tip


def test_the_documented_pull_figures_are_the_measured_ones(pull_sweep):
    """docs/fidelity.md, "Retractor and the path"."""
    nominal = {square.square: square for square in pull_sweep[3.0].pull.squares}
    peak = pull_sweep[3.0].pull.peak_moment_nm
    assert peak == pytest.approx(8.3e-3, abs=0.05e-3)
    assert nominal[3].fold_moment_nm == pytest.approx(37.9e-3, abs=0.1e-3)
    assert nominal[3].fold_moment_ratio == pytest.approx(4.54, abs=0.01)
    assert nominal[3].batten_moment_ratio == pytest.approx(0.63, abs=0.01)
    assert nominal[2].fold_moment_ratio == pytest.approx(1.00, abs=0.01)
    assert nominal[3].fold_inplane_nm / MODULE.squares[2].b == pytest.approx(0.19, abs=0.005)  # the axial couple, N
    assert nominal[3].fold_twist_nm / peak == pytest.approx(0.17, abs=0.01)
    assert pull_sweep[0.66].pull.valid and not pull_sweep[0.67].pull.valid
    for tension, latch in ((0.5, (0.330, 0.345)), (0.25, (0.398, 0.412)), (0.0, (0.530, 0.633))):
        assert pull_sweep[tension].latch_s == pytest.approx(latch, abs=1e-3)


def test_the_documented_sheet_fold_and_partial_phase_figures_are_the_measured_ones():
    """docs/fidelity.md, "The physics under the figures"."""
    flat = module_points(MODULE, np.ones(MODULE.n), np.ones(MODULE.n))
    masses = [square_mass(sq, MODULE.section, PROTOTYPE, flat[k]) for k, sq in enumerate(MODULE.squares)]
    assert [m.sheet_kg * 1e3 for m in masses] == pytest.approx([1.50, 3.00, 4.50], abs=0.005)
    assert [m.rods_kg * 1e3 for m in masses] == pytest.approx([4.15, 6.17, 8.18], abs=0.005)
    bare = predict(REFERENCE, MODULE, SCHEME, replace(PROTOTYPE, sheet_areal_density_kg_m2=1e-12))
    sheet = predict(REFERENCE, MODULE, SCHEME)
    assert bare[0].time_to_latch_s == pytest.approx(0.351, abs=1e-3)
    assert sheet[0].time_to_latch_s / bare[0].time_to_latch_s - 1 == pytest.approx(0.097, abs=0.001)
    assert bare[1].latch_s[1] == pytest.approx(0.604, abs=1e-3)
    assert sheet[1].latch_s[1] / bare[1].latch_s[1] - 1 == pytest.approx(0.20, abs=0.005)
    assert sheet[1].latch_s[1] - sheet[1].latch_s[0] == pytest.approx(0.264, abs=1e-3)
    added_mass = 1.225 * np.pi * (MODULE.squares[2].b / 2) ** 2  # kg per metre of strip, normal to it
    strip = (masses[2].rods_kg + masses[2].sheet_kg) / (MODULE.squares[2].L1 / 2)
    assert added_mass == pytest.approx(0.038, abs=0.001) and added_mass / strip == pytest.approx(2.6, abs=0.05)
    for fraction, latch in ((0.95, 0.386), (0.98, 0.368), (0.99, 0.292), (0.999, 0.227), (1.0, 0.221), (1.001, 0.215)):
        assert predict_step(ONE_DOF, with_set_fold(MODULE, [1], fraction), SCHEME, 0).time_to_latch_s == \
            pytest.approx(latch, abs=1e-3)
    module, scheme = _with_inner_fold()
    stalled = predict_step(ONE_DOF, module, scheme, 0)
    assert float(stalled.history.p[-1]) == pytest.approx(0.016, abs=5e-4)
    assert float(np.max(stalled.history.p)) == pytest.approx(0.031, abs=5e-4)
    snapping = predict_step(ONE_DOF, module, scheme, 0, replace(PROTOTYPE, peak_to_propagation_moment=1.5))
    assert float(np.max(snapping.history.p)) == pytest.approx(0.96, abs=0.005)


def test_the_documented_energy_figures_are_the_measured_ones(predictions):
    """docs/fidelity.md, "Energy balance"."""
    first, second = (release_balance(step) for step in predictions[REFERENCE, "flight"])
    assert first.work_j["folds"] == pytest.approx(3.249e-3, abs=1e-6)
    assert first.work_j["damping"] == pytest.approx(-0.076e-3, abs=1e-6)
    assert first.absorbed_j["latch"] == pytest.approx(3.172e-3, abs=1e-6)
    assert second.work_j["folds"] == pytest.approx(6.497e-3, abs=1e-6)
    assert second.work_j["damping"] == pytest.approx(-0.114e-3, abs=1e-6)
    assert second.absorbed_j["latch"] == pytest.approx(6.383e-3, abs=1e-6)
    ground = release_balance(predictions[REFERENCE, "ground"][1]).work_j
    for name, value in (("gravity", 29.3e-3), ("offload", -26.3e-3), ("retractor", 47.2e-3), ("drag", -39.5e-3)):
        assert ground[name] == pytest.approx(value, abs=0.05e-3), name
    assert ground["retractor"] / ground["folds"] == pytest.approx(7.3, abs=0.05)


def test_the_documented_lead_and_lag_of_release_2_is_the_measured_one(predictions):
    """docs/fidelity.md: squares 2 and 3 of release 2 apart (flight, reference), what a plant on
    the one-progress path leaves out."""
    step = predictions[REFERENCE, "flight"][1]
    t = np.linspace(0.0, step.duration_s, 2000)
    progress = step.progress(t)
    state = module_from_progress(MODULE, *release_progress(MODULE, SCHEME, 1, progress))
    assert np.abs(progress[:, 0] - progress[:, 1]).max() == pytest.approx(0.20, abs=0.005)
    assert np.degrees(np.abs(state.outer_fold[:, 1] - state.outer_fold[:, 2])).max() == pytest.approx(7.7, abs=0.05)
    assert np.degrees(np.abs(state.phi[:, 1] - state.phi[:, 2])).max() == pytest.approx(18, abs=0.5)
