"""Every figure the docs state that the code computes cheaply, read from the doc's text and
compared with what the code computes, to the digits stated (test/doc_text.py): a figure that
changes in the code fails here until the doc follows.

Figures whose computation another module makes anyway are read from the docs there, beside that
computation: the levels' latch times and errors (test_fidelity.py), the pull, sheet, fold-sweep,
partial-phase and energy figures (test_release_physics.py), the dynamics plants' spread
(test_plant.py), the plan's latch bands (test_sensitivity.py).
"""
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from doc_text import ROOT, check, doc_text, figure
from deploy_ros.benchmark import sensitivity as sv
from deploy_ros.dynamics.batten import batten_bending
from deploy_ros.dynamics.environment import FLIGHT, GROUND
from deploy_ros.dynamics.integrate import DEFAULT_DYNAMICS_METHOD, dynamics_method
from deploy_ros.dynamics.levels import predict_step
from deploy_ros.dynamics.loads import CORDS_PER_HALF_STRIP, module_points, outer_folds, retractor
from deploy_ros.dynamics.model import GRID_NODES, build_step_model
from deploy_ros.dynamics.properties import PROPERTY_GUESSES, PROTOTYPE, property_table
from deploy_ros.kinematics.analysis import (attachment_trace, joint_excess, max_height_ratio, overstretch_by_height,
                                            with_fold_location)
from deploy_ros.kinematics.clearance import CONTACT_SAMPLES, contact_progress, sequence_clearance
from deploy_ros.kinematics.module import module_state
from deploy_ros.kinematics.section import LongeronSection
from deploy_ros.kinematics.strip import POINT_NAMES
from deploy_ros.kinematics.structure_file import load_structure, parse_scheme, structure_section
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.planning.placement import (HAIRPIN_CLAMP_RANGE_M, connector_fraction, fold_fraction,
                                           search_placement, with_set_fold)
from deploy_ros.planning.schemes import classify_schemes
from deploy_ros.plotting.paper_figures import PACKAGED_LAYER_PITCH_M, fig12_panels, star_footprint, uncoil_state

KINEMATICS, FIDELITY, PERFORMANCE, README = "docs/kinematics.md", "docs/fidelity.md", "docs/performance.md", "README.md"
CONFIG, TIGHT_CONFIG = "config/prototype_1p7m.yaml", "config/prototype_1p7m_tight.yaml"
MODULE, SCHEME = load_structure(CONFIG)
TIGHT, _ = load_structure(TIGHT_CONFIG)
LIMITS = PlanningLimits.from_parameters(structure_section(CONFIG)["planning"])
TIGHT_LIMITS = PlanningLimits.from_parameters(structure_section(TIGHT_CONFIG)["planning"])
DESIGN = sv.Design(structure_section(CONFIG)["structure"], structure_section(CONFIG)["planning"])
SECTION = MODULE.section
STAR_PSI = math.pi / 4
"""The outer fold's rotation in the hairpin-held star (135 deg interior)."""
MM, MJ, MNM = 1e3, 1e3, 1e3
IDX = {name: i for i, name in enumerate(POINT_NAMES)}


def _section_corners():
    """The TRAC section at every corner of its drawn ranges (sensitivity.Design.input_ranges)."""
    ranges = DESIGN.input_ranges()
    return [LongeronSection(s, a) for s in (ranges["flange_arc_length_m"].low, ranges["flange_arc_length_m"].high)
            for a in (ranges["flange_subtended_angle_rad"].low, ranges["flange_subtended_angle_rad"].high)]


def _gap(module, k: int = 0) -> float:
    """The flat gap between square k+1's L1 and square k+2's L2 (0-based k)."""
    return module.squares[k + 1].geometry.L2 / 2 - module.squares[k].L1 / 2


# --- docs/kinematics.md ------------------------------------------------------------------------


def test_the_module_figures_of_the_height_and_the_connectors():
    check(KINEMATICS, "reaches **h/b = {}**", max_height_ratio(with_fold_location(MODULE, 0.0), SCHEME))
    fractions = [fold_fraction(square) for square in MODULE.squares]
    check(KINEMATICS, "{} at a quarter, {} at half way, {} at three quarters and {} with the folds at the tips "
                      "({} at the configured placement, {}-{} of `L2/2`)",
          *(max_height_ratio(with_fold_location(MODULE, f), SCHEME) for f in (0.25, 0.5, 0.75, 1.0)),
          max_height_ratio(MODULE, SCHEME), min(fractions), max(fractions))
    outer = MODULE.squares[-1]
    check(KINEMATICS, "({} for the outer square with the fold at the centre)", outer.geometry.L2 / 2 / outer.b)
    # the tip's rise le sin(psi) cos(phi) along the full phase, tan(phi/2) = (1 + sqrt 2) tan(psi/2)
    phi = np.linspace(0.0, np.pi / 2, 200_001)
    rise = np.sin(2 * np.arctan(np.tan(phi / 2) / (1 + np.sqrt(2)))) * np.cos(phi)
    check(KINEMATICS, "at most `{} le` (at `phi = {} deg`)", rise.max(), np.degrees(phi[rise.argmax()]))
    two_step = next(r for r in classify_schemes(MODULE, LIMITS) if r.text == "1|2,3")
    check(KINEMATICS, "stretches a cord by {} mm at most, which the planner's cord tolerance (nominal {} mm) accepts "
                      "with {} mm to spare", joint_excess(MODULE, SCHEME), LIMITS.cord_tolerance_m,
          two_step.cord_spare_m, scale=MM)
    # Fig. 11c's grid: the fold from the centre (0) to the tip (1), j_s at 5 % and 95 % of sqrt(2) b
    spacing = np.sqrt(2) * min(square.b for square in MODULE.squares)

    def excess(fraction, share):
        return joint_excess(with_fold_location(MODULE, fraction, share * spacing), SCHEME, samples=61)

    check(KINEMATICS, "raises the worst excess from {} to {} mm (at `j_s` = {} % of its maximum); raising `j_s` from {} % "
                      "to {} % raises it from {} to {} mm at the tip ({} to {} mm at the centre)",
          excess(1, 0.05) * MM, excess(0, 0.05) * MM, 5, 5, 95, excess(1, 0.05) * MM, excess(1, 0.95) * MM,
          excess(0, 0.05) * MM, excess(0, 0.95) * MM)


def test_the_module_figures_of_the_centre_attachment_and_the_schemes_rejected():
    one_at_a_time = parse_scheme("1|2|3")
    b = MODULE.folded_height
    low = overstretch_by_height(MODULE, one_at_a_time, [0.0, 0.25 * b, 0.5 * b])
    check(KINEMATICS, "(`h/b < 0.5`: by {} mm at `h/b = 0`, {} mm at 0.25)", low[0], low[1], scale=MM)
    assert low[2] <= 0.0 < overstretch_by_height(MODULE, one_at_a_time, [0.49 * b])[0]  # "only below 0.5"
    slack = attachment_trace(MODULE, one_at_a_time).centre_travel()
    radius = float(np.hypot(*module_points(MODULE, np.ones(3), np.ones(3))[0, IDX["D"], :2]))
    check(KINEMATICS, "(by {} mm at `h/b = 1`: the next release moves `D` one strip width `b` in `z` at the radius "
                      "`r` = {} m it has flat", slack * MM, radius)
    assert slack == pytest.approx(math.hypot(radius, b) - radius, rel=1e-3)  # the geometry the text gives
    reports = {r.text: r for r in classify_schemes(MODULE, LIMITS)}
    rejected = reports["1|2|3"]
    check(KINEMATICS, "never exceeds its cord (margin {} mm)", rejected.od_margin_m, scale=MM)
    check(KINEMATICS, "only for `h/b < {}` (any overstretch only below {})", rejected.overstretch_below_hb, 0.5)
    centre = next(v for v in rejected.violations if v.startswith("centre cord goes slack"))
    assert f"{slack * MM:.1f} mm" in centre
    check(KINEMATICS, "rejects 1|2|3 for the slack ({} mm)", slack, scale=MM)
    two_step = reports["1|2,3"]
    assert two_step.admissible and not reports["1,2,3"].violations and reports["1,2,3"].policy
    check(KINEMATICS, "(cord stretched {} mm, {} mm within the {} mm tolerance; least flange clearance {} mm)",
          -two_step.jd_margin_m, two_step.cord_spare_m, LIMITS.cord_tolerance_m,
          two_step.placement.least_margin_m, scale=MM)
    check(KINEMATICS, "for the centre-cord slack ({} mm), with overstretch only for O below `h/b = {}`",
          slack * MM, rejected.overstretch_below_hb)


def test_the_finite_width_figures():
    ranges = DESIGN.input_ranges()
    corners = _section_corners()
    arc, angle = ranges["flange_arc_length_m"], ranges["flange_subtended_angle_rad"]
    check(KINEMATICS, "| TRAC flange developed length `s` | {} mm | {}-{} mm |", arc.nominal, arc.low, arc.high, scale=MM)
    check(KINEMATICS, "| flange subtended angle `alpha` | {} rad | {}-{} rad |", angle.nominal, angle.low, angle.high)
    for phrase, size in (("| flange radius `R = s / alpha` | {} mm | {}-{} mm |", lambda s: s.radius_m),
                         ("the farthest the longeron's material stands from its line | **{} mm** | {}-{} mm |",
                          lambda s: s.reach_m),
                         ("(a localized fold's longitudinal radius is the flange's transverse radius, ref. 4) | **{} mm** "
                          "| {}-{} mm |", lambda s: s.star_fold_arc_m)):
        sizes = [size(corner) for corner in corners]
        check(KINEMATICS, phrase, size(SECTION), min(sizes), max(sizes), scale=MM)
    check(KINEMATICS, "| diagonal batten `t x w` | {} x {} mm | t {}-{} mm, w {}-{} mm |",
          PROTOTYPE.batten_thickness_m, PROTOTYPE.batten_width_m, *PROPERTY_GUESSES["batten_thickness_m"][:2],
          *PROPERTY_GUESSES["batten_width_m"][:2], scale=MM)
    # the refused contiguous file: no gap, so both flanges' reach overlaps
    check(KINEMATICS, "(`Module`: \"squares 1 and 2 overlap by {} mm when flat\"", 2 * SECTION.reach_m, scale=MM)
    fractions = [fold_fraction(square) for square in MODULE.squares]
    check(KINEMATICS, "the configured `fold_location` {}-{}", min(fractions), max(fractions))
    tolerance = LIMITS.hairpin_placement_tolerance_m
    check(KINEMATICS, "`c_h` {}-{} mm, nominal)", *HAIRPIN_CLAMP_RANGE_M, scale=MM)
    check(KINEMATICS, "with `c_h = R pi/8 + t` = {} mm", SECTION.star_fold_arc_m / 2 + tolerance, scale=MM)
    gap, reach = _gap(MODULE), SECTION.reach_m
    wall = MODULE.squares[1].d_outer - MODULE.squares[0].L1 / 2
    widest = max(corners, key=lambda s: s.reach_m)
    worst = DESIGN.as_built({**DESIGN.nominal_values(), "flange_arc_length_m": widest.flange_arc_length_m,
                             "flange_subtended_angle_rad": widest.flange_subtended_angle_rad,
                             sv.hairpin_input(2): -tolerance})
    worst_margin = sequence_clearance(worst, SCHEME, CONTACT_SAMPLES).least
    check(KINEMATICS, "`m_1` = {} mm nominal, {} - {} - {} - {} - {} = {} mm", wall - 2 * reach, gap,
          2 * widest.reach_m, SECTION.star_fold_arc_m / 2, tolerance, tolerance, worst_margin, scale=MM)
    # the least margin is the formula's, to the configured fold locations' five decimals (2 um of L2/2)
    assert worst_margin == pytest.approx(gap - 2 * widest.reach_m - SECTION.star_fold_arc_m / 2 - 2 * tolerance,
                                         abs=1e-5)
    assert sequence_clearance(MODULE, SCHEME, CONTACT_SAMPLES).least == pytest.approx(wall - 2 * reach, abs=1e-9)
    check(KINEMATICS, "flat, {} - {} = {} mm", gap, 2 * reach, gap - 2 * reach, scale=MM)
    tight_gap = _gap(TIGHT)
    contact = contact_progress(TIGHT, SCHEME, 0)
    at_contact = module_state(TIGHT, SCHEME, 0, contact)
    check(KINEMATICS, "as tight as it lies flat: `g` = {} mm**", tight_gap, scale=MM)
    check(KINEMATICS, "(`config/prototype_1p7m_tight.yaml`), {} mm more than `2c`: `m_1 = {} mm`",
          tight_gap - 2 * reach, sequence_clearance(TIGHT, SCHEME, CONTACT_SAMPLES).least, scale=MM)
    check(KINEMATICS, "Square 1 meets square 2's wall at {} of release 1 (`contact_progress`), the strip still turned {} "
                      "deg from flat", contact, np.degrees(at_contact.phi[0]))
    check(KINEMATICS, "inner strip-cord connector: {} of `L2/2` for the default's square 2, {} for the tight "
                      "prototype's)", connector_fraction(MODULE, [2]), connector_fraction(TIGHT, [2]))


def test_the_batten_figures():
    t, w = PROTOTYPE.batten_thickness_m, PROTOTYPE.batten_width_m
    check(KINEMATICS, "(E {} GPa nominal, {}-{}), `GJ = G w t^3/3` (G {} GPa, {}-{}): {}e-3 and {}e-3 N m^2",
          PROTOTYPE.batten_bending_modulus_pa / 1e9, *(v / 1e9 for v in PROPERTY_GUESSES["batten_bending_modulus_pa"][:2]),
          PROTOTYPE.batten_shear_modulus_pa / 1e9, *(v / 1e9 for v in PROPERTY_GUESSES["batten_shear_modulus_pa"][:2]),
          PROTOTYPE.batten_bending_modulus_pa * w * t ** 3 / 12 * 1e3, PROTOTYPE.batten_shear_modulus_pa * w * t ** 3 / 3 * 1e3)
    law = PROTOTYPE.fold_law(SECTION)
    check(KINEMATICS, "straight longeron into a fold: {} mN m nominal, `peak_to_propagation_moment` {} x M*",
          law.peak_nm * MNM, PROTOTYPE.peak_to_propagation_moment)
    check(KINEMATICS, "`planning.batten_moment_safety_factor` = {} (nominal): the ratio must stay below {}",
          LIMITS.batten_moment_safety_factor, 1 / LIMITS.batten_moment_safety_factor)
    geometry = TIGHT.squares[1].geometry

    def bent(fraction):
        return batten_bending(with_set_fold(TIGHT, [2], fraction).squares[1].geometry, SECTION, PROTOTYPE)

    tip, beyond, far = bent(1.0), bent(1.0 + SECTION.star_fold_arc_m / 2 / (geometry.L2 / 2)), bent(1.2)
    check(KINEMATICS, "at the tip `q` = {}, U = {} mJ, {} mN m, **ratio {}**; half an arc beyond (q = {}) {} mJ, {} mN m, "
                      "ratio {}; the moment then falls as the crossing moves along the batten, to ratio {} at {} of "
                      "`L2/2` (surface strain {}-{} %, well within the batten's own strength); against {} mJ per "
                      "longeron fold",
          tip.share, tip.energy(STAR_PSI) * MJ, tip.joint_moment(STAR_PSI) * MNM, tip.moment_ratio(STAR_PSI),
          beyond.share, beyond.energy(STAR_PSI) * MJ, beyond.joint_moment(STAR_PSI) * MNM,
          beyond.moment_ratio(STAR_PSI), far.moment_ratio(STAR_PSI), 1.2,
          100 * min(b.surface_strain(STAR_PSI) for b in (tip, beyond, far)),
          100 * max(b.surface_strain(STAR_PSI) for b in (tip, beyond, far)), law_energy(STAR_PSI) * MJ)
    # Over the ranges of the properties and the section, at the tip: the ratio's extremes are at
    # the corners of the ranges it moves with.
    names = ("batten_bending_modulus_pa", "batten_width_m", "batten_thickness_m", "batten_shear_modulus_pa",
             "laminate_thickness_m", "laminate_bending_modulus_pa", "laminate_poisson_ratio",
             "peak_to_propagation_moment")
    ratios = []
    for corner in np.ndindex(*(2,) * len(names)):
        properties = replace(PROTOTYPE, **{n: PROPERTY_GUESSES[n][i] for n, i in zip(names, corner)})
        for section in _section_corners():
            ratios.append(batten_bending(with_set_fold(TIGHT, [2], 1.0).squares[1].geometry, section,
                                         properties).moment_ratio(STAR_PSI))
    check(KINEMATICS, "the ratio at the tip spans {} to {}", min(ratios), max(ratios))


def law_energy(psi: float) -> float:
    """What one longeron fold of the nominal law releases opening from psi."""
    return PROTOTYPE.fold_law(SECTION).released_energy(psi)


def test_the_placement_search_figures():
    tolerance = LIMITS.cord_tolerance_m
    limits = []
    for module in (MODULE, TIGHT):
        def over(fraction, module=module):
            return joint_excess(with_set_fold(module, [2], fraction), SCHEME) - tolerance
        limits.append(brentq(over, 1.0, connector_fraction(module, [2])))
    assert limits[0] == pytest.approx(limits[1], abs=5e-4)
    check(KINEMATICS, "beyond ~{} of `L2/2` the connector distance", limits[0])
    tight = search_placement(TIGHT, [[1], [2, 3]], TIGHT_LIMITS).relocation()
    assert not tight["acceptable"]
    check(KINEMATICS, "the relocation that clears with the least batten moment is {} of `L2/2` (margin {} mm, ratio {})",
          tight["fraction"], tight["margin_m"] * MM, tight["batten_moment_ratio"][1])
    default = search_placement(MODULE, [[1], [2, 3]], LIMITS).relocation()
    configured = sequence_clearance(MODULE, SCHEME, CONTACT_SAMPLES).least
    check(KINEMATICS, "square 2's hairpins at {} of `L2/2` would gain {} mm of margin ({} mm) for a batten moment ratio "
                      "of {}", default["fraction"], (default["margin_m"] - configured) * MM, default["margin_m"] * MM,
          default["batten_moment_ratio"][1])


def test_the_packaged_star_figures():
    walls = np.array([square.d_outer for square in MODULE.squares])
    held = uncoil_state(MODULE, 1.0).points
    held_off, held_radius = star_footprint(held)
    assert np.diff(walls) == pytest.approx(np.full(MODULE.n - 1, np.diff(walls)[0]), abs=1e-5)
    check(KINEMATICS, "nested walls {} m apart ({} m across for square 3, tips at {} m radius)",
          np.diff(walls)[0], 2 * walls[-1], held_radius)
    packaged = uncoil_state(MODULE, 0.0).points
    assert np.max(abs(packaged[..., 0] - packaged[..., 1])) < figure(KINEMATICS, "(`|x - y|` below {} m;").value
    check(KINEMATICS, "within {} m (`L1/2` of square 3) of the axis", star_footprint(packaged)[1])
    check(KINEMATICS, "separates them, for visibility only, by {} mm (`PACKAGED_LAYER_PITCH_M`)",
          PACKAGED_LAYER_PITCH_M, scale=MM)
    drawn_off, drawn_radius = star_footprint(fig12_panels(MODULE, SCHEME)[0].points)
    check(KINEMATICS, "every point is within {} mm of a diagonal and {} m of the axis; the hairpin-held star reaches {} "
                      "mm from the diagonals (`A` of square 3 on the mid-plane) and {} m",
          drawn_off * MM, drawn_radius, held_off * MM, held_radius)
    assert held_off == pytest.approx(held[-1, IDX["A"], 0] / np.sqrt(2), abs=1e-12)
    check(KINEMATICS, "TRAC flanges reaching `c` = {} mm nominal", SECTION.reach_m, scale=MM)
    check(KINEMATICS, "inner L1s {} and {} m (squares {} mm apart), strip width {} m",
          MODULE.squares[0].L1, MODULE.squares[1].L1, _gap(MODULE) * MM, MODULE.squares[0].b)


# --- docs/performance.md and docs/fidelity.md: the release model's inputs ------------------------


def test_the_release_dynamics_figures():
    """docs/performance.md, "Reduced-order dynamics of a release step": the one-DOF latch times and
    peak fold rates per environment, the drive (two longeron folds per fold line), the grid, the
    derived properties, and the offload the inner square needs on the ground."""
    assert GRID_NODES == figure(PERFORMANCE, "splined over {} nodes").value
    # every configured fold has its whole arc on both longerons: two longeron folds per fold line
    assert "each released fold line is two longeron folds" in doc_text(PERFORMANCE)
    assert [outer_folds(square, SECTION) for square in MODULE.squares] == [2.0] * MODULE.n
    derived = {row["name"]: row["value"] for row in property_table(SECTION)}
    check(PERFORMANCE, "| derived: longeron {} g/m, batten {} g/m, M* = {}e-3 N m, M_peak = {}e-3 N m, K = {} N m/rad |",
          derived["longeron_mass_per_length"] * 1e3, derived["batten_mass_per_length"] * 1e3,
          derived["fold_propagation_moment"] * 1e3, derived["fold_peak_moment"] * 1e3, derived["fold_stiffness"])
    check(PERFORMANCE, "| flange arc length, subtended angle | {} mm, {} rad (two flanges) |",
          SECTION.flange_arc_length_m * MM, SECTION.flange_subtended_angle_rad)
    integrate = dynamics_method(DEFAULT_DYNAMICS_METHOD).integrate
    rows = (("| step 1 (square 1), flight | {} s | {} rad/s |", FLIGHT, 0),
            ("| step 2 (squares 2, 3), flight | {} s | {} rad/s |", FLIGHT, 1),
            ("| step 1, ground test | {} s | {} rad/s |", GROUND, 0),
            ("| step 2, ground test, retractor off | {} s | {} rad/s |", GROUND.without_retractor(), 1),
            ("| step 2, ground test with the retractor | {} s, path invalid under the pull | {} rad/s |", GROUND, 1))
    for phrase, environment, step in rows:
        history = integrate(build_step_model(MODULE, SCHEME, step, PROTOTYPE, environment))
        check(PERFORMANCE, phrase, history.time_to_latch_s, history.peak_fold_rate_rad_s)
    assert not predict_step("one-dof", MODULE, SCHEME, 1, PROTOTYPE, GROUND).credible
    unloaded = integrate(build_step_model(MODULE, SCHEME, 0, replace(PROTOTYPE, offload_fraction=0.0), GROUND))
    assert not unloaded.latched  # "Without its offload the inner square does not start on the ground"


def test_the_retractor_travel_and_work_figures():
    """docs/fidelity.md, "Retractor and the path": the outer connector's travel the retractor
    reels in, tip C's, and the retractor's work per half-strip against the folds'."""
    pull = retractor(MODULE, PROTOTYPE)
    n = MODULE.n
    star, flat = (module_points(MODULE, np.full(n, value), np.full(n, value)) for value in (0.0, 1.0))
    tip_travel = float(np.linalg.norm(flat[-1, IDX["C"]] - star[-1, IDX["C"]]))
    work = CORDS_PER_HALF_STRIP * pull.potential(pull.radius_star_m)
    folds = outer_folds(MODULE.squares[0], SECTION) * law_energy(STAR_PSI)
    check(FIDELITY, "that connector's radius grows by {} mm (square 3's tip `C` travels {} mm)",
          pull.radius_flat_m - pull.radius_star_m, tip_travel, scale=MM)
    check(FIDELITY, "retractor ({} N folded, {} N flat) does {} mJ per half-strip, {} times the {} mJ the two longeron "
                    "folds of a half-strip release", PROTOTYPE.retractor_tension_star_n,
          PROTOTYPE.retractor_tension_flat_n, work * MJ, work / folds, folds * MJ)


# --- docs/fidelity.md and README: the latch bands of `deploy-ros sensitivity` --------------------

STUDY_FILE = ROOT / "test" / "data" / "sensitivity.json"
"""The study the docs' bands come from: `deploy-ros sensitivity --samples 100 --seed 0 --out DIR`
on the default structure, its sensitivity.json with the inputs' sources left out."""
STUDY = json.loads(STUDY_FILE.read_text())
FIGURE_UNITS = {"least_clearance_m": (" mm", MM, ".1f"), "batten_moment_ratio": ("", 1.0, ".2f")}
LATCH_UNIT = (" s", 1.0, ".3f")


def _cell(value, unit, suffix: bool = True) -> tuple[str, list]:
    """`value` in `unit` (suffix, scale, format) as phrase text and its figures, the unit's suffix
    only with `suffix`; - for none."""
    return ("-", []) if value is None else ("{}" + (unit[0] if suffix else ""), [(value * unit[1], unit[2])])


def _phrase(parts) -> tuple[str, list]:
    """Phrase text and figures joined from (text, figures) parts and plain strings."""
    text, figures = "", []
    for part in parts:
        if isinstance(part, str):
            text += part
        else:
            text, figures = text + part[0], figures + part[1]
    return text, figures


def _movers(key: tuple, unit) -> tuple[str, list]:
    """The three inputs that move a figure most in the study's tornado, with its value at each end."""
    rows = sorted((row for row in STUDY["tornado"] if sv.tornado_movement(row, key) > sv.UNMOVED),
                  key=lambda row: -sv.tornado_movement(row, key))[:3]
    parts = []
    for index, row in enumerate(rows):
        low, high = (sv.figure_value(row["at_" + end], key) for end in ("low", "high"))
        parts += ["; " if index else "", f"`{row['input']}` ", _cell(low, unit, high is None), "..", _cell(high, unit)]
    return _phrase(parts) if parts else ("none", [])


def _spread(row: dict, unit) -> list:
    if row["p05"] is None:
        return ["none latches | -"]
    return [_cell(row["p05"], unit, False), "-", _cell(row["p95"], unit), " | ", _cell(row["min"], unit, False), "-",
            _cell(row["max"], unit)]


def band_rows() -> list[tuple[str, list]]:
    """Each row of docs/fidelity.md's bands table as (phrase, [(figure, format)]): the geometric
    figures, then per scene and release the nominal latch (or its outcome), the 5-95 % and min-max
    latch over the draws that latch, the counts of latches, stalls and invalid paths, the movers."""
    rows = []
    for key, name in (("least_clearance_m", "least clearance margin of 1\\|2,3"),
                      ("batten_moment_ratio", "largest batten moment / peak fold moment")):
        unit, row = FIGURE_UNITS[key], STUDY["monte_carlo"][key]
        rows.append(_phrase([f"| {name} | ", _cell(row["nominal"], unit), " | ", *_spread(row, unit), " | | ",
                             _movers((key,), unit), " |"]))
    levels = {scene["label"]: scene["level"] for scene in STUDY["scenes"]}
    for band in STUDY["bands"]:
        nominal = (_cell(band["nominal_latch_s"], LATCH_UNIT) if band["nominal_outcome"] == sv.LATCH else
                   {sv.STALL: "stalls", sv.INVALID: "path invalid"}[band["nominal_outcome"]])
        rows.append(_phrase([f"| {band['scene']} (`{levels[band['scene']]}`), release {band['release']} | ", nominal,
                             " | ", *_spread(band, LATCH_UNIT), " | ",
                             ("{} / {} / {}", [(band[k], "d") for k in ("latched", "stalls", "invalid")]), " | ",
                             _movers((band["scene"], band["release"]), LATCH_UNIT), " |"]))
    return rows


def test_the_documented_bands_are_the_stored_studys():
    """docs/fidelity.md's bands table, its counts and envelope factors, and the README's bands, are
    those of the stored study."""
    for phrase, figures in band_rows():
        check(FIDELITY, phrase, *(value for value, _ in figures))
    check(FIDELITY, "below, `config/prototype_1p7m.yaml`, {} draws, seed {}:", STUDY["samples"], STUDY["seed"])
    batten = [d["batten_moment_ratio"] for d in STUDY["draws"] if d["batten_moment_ratio"] is not None]
    check(FIDELITY, "above the allowed {} in {} of the {} draws", STUDY["allowed_batten_moment_ratio"],
          sum(ratio > STUDY["allowed_batten_moment_ratio"] for ratio in batten), len(batten))
    inter = STUDY["interference"]
    check(FIDELITY, "The scheme interferes in {} of {} draws", inter["probability"] * inter["draws"], inter["draws"])
    for choice, share in STUDY["planner_choice"].items():
        check(FIDELITY, f"`{choice}` in {{}} %", 100 * share)
    allowed = STUDY["allowed_batten_moment_ratio"]
    refused = [d for d in STUDY["draws"] if d["planner_choice"] == "none"]
    by_cords = [d for d in refused if d["batten_moment_ratio"] <= allowed]
    check(FIDELITY, "{} of those keep the batten within its allowed moment and drew a cord stretch tolerance below {} mm",
          len(by_cords), 6.8)
    assert max(d["values"]["cord_tolerance_m"] for d in by_cords) < 6.8e-3
    assert len(refused) - len(by_cords) == 1  # "the other bends its batten beyond it"
    stalled = [d for d in STUDY["draws"] if d["releases"]["ground"][0]["outcome"] == sv.STALL]
    assert stalled == [d for d in STUDY["draws"] if d["releases"]["ground, retractor off"][1]["outcome"] == sv.STALL]
    assert all(d["releases"]["ground"][0]["latch_s"] == d["releases"]["ground, retractor off"][0]["latch_s"]
               for d in STUDY["draws"])  # the retractor does not act in release 1
    thickness, offload = ([d["values"][name] for d in stalled] for name in ("laminate_thickness_m", "offload_fraction"))
    check(FIDELITY, "It stalls in {} draws, each with a laminate of {}-{} um (the range's thin end) and an offload of {}-{}",
          len(stalled), min(thickness) * 1e6, max(thickness) * 1e6, min(offload), max(offload))
    held = [d for d in STUDY["draws"] if d["releases"]["ground"][1]["outcome"] == sv.LATCH]
    check(FIDELITY, "release 2's path is invalid in {} of the {} draws; the {} whose path holds drew a folded tension of "
                    "{}-{} N", sum(d["releases"]["ground"][1]["outcome"] == sv.INVALID for d in STUDY["draws"]),
          STUDY["samples"], len(held), *(f(d["values"]["retractor_tension_star_n"] for d in held) for f in (min, max)))
    assert min(d["releases"]["ground"][1]["latch_s"] for d in held) > 0.19  # "well after the paper's 0.10-0.19 s"
    factors = {(row["scene"], row["release"]): row for row in STUDY["envelope_factors"]}
    for release in (1, 2):
        row = factors[("flight", release)]
        check(FIDELITY, f"x{{}}..x{{}} of the reference's nominal latch for release {release}", row["fastest"],
              row["slowest"])
    flight = [band for band in STUDY["bands"] if band["scene"] == "flight"]
    check(README, "in flight release 1 latches within {}-{} s and release 2 within {}-{} s (5-95 %",
          flight[0]["p05"], flight[0]["p95"], flight[1]["p05"], flight[1]["p95"])
    ground = next(band for band in STUDY["bands"] if (band["scene"], band["release"]) == ("ground", 2))
    check(README, "release 2's path is invalid under the retractor's pull in {} % of the draws",
          100 * ground["invalid_fraction"])


def test_the_stored_study_is_what_the_code_gives():
    """The stored study is the code's: its scenes are the scene table's, its inputs and their ranges
    the design's, its draws the seed's, its bands, interference and envelope factors its draws', and
    its nominal figures and its slowest flight release 1 what the code gives now (two evaluations,
    some 4 s of CPU: the tornado and the other draws are not re-run)."""
    scenes = sv.study_scenes()
    assert [(s.label, s.level, s.scene) for s in scenes] == [(s["label"], s["level"], s["scene"]) for s in STUDY["scenes"]]
    ranges = DESIGN.input_ranges()
    assert {name: {k: v for k, v in vars(spec).items() if k != "source"} for name, spec in ranges.items()} == \
        STUDY["inputs"]
    rng = np.random.default_rng(STUDY["seed"])
    for draw in STUDY["draws"]:
        assert draw["values"] == {name: sv._draw(rng, ranges[name]) for name in ranges}
    assert len(STUDY["draws"]) == STUDY["samples"]
    bands = [{**band, "level": scene.level} for scene in scenes
             for band in sv.release_bands(STUDY["draws"], scene.label, STUDY["releases"])]
    assert bands == [{k: band[k] for k in bands[0]} for band in STUDY["bands"]]
    assert sv.interference(STUDY["draws"]) == STUDY["interference"]
    assert sv.envelope_factors(STUDY["bands"]) == STUDY["envelope_factors"]
    slowest = max((d for d in STUDY["draws"] if sv.latch_s(d, "flight", 1) is not None),
                  key=lambda d: sv.latch_s(d, "flight", 1))
    for stored, values in ((STUDY["nominal"], DESIGN.nominal_values()),
                           (slowest, {**DESIGN.nominal_values(), **slowest["values"]})):
        again = sv.evaluate(DESIGN, values, scenes, planner=False)
        for key in ("least_clearance_m", "batten_moment_ratio", "interference"):
            assert again[key] == pytest.approx(stored[key], abs=1e-12), key
        for label, rows in again["releases"].items():
            for row, kept in zip(rows, stored["releases"][label]):
                assert row["outcome"] == kept["outcome"], label
                for key in ("latch_s", "pull_ratio"):
                    assert row[key] == (None if kept[key] is None else pytest.approx(kept[key], rel=1e-9)), (label, key)
