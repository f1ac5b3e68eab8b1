"""`deploy-ros sensitivity` and the plan's uncertainty: the design stays as configured, every
uncertain input has a documented range, the latch times are at the scene table's levels, the
figures move as the geometry says they must, a release that jams is a stall at every level, one
whose path the retractor's pull invalidates is counted apart, and the latch-time spread can set
the envelope."""
import contextlib
import io
import json
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from doc_text import check
from deploy_ros.benchmark import sensitivity as sv
from deploy_ros.dynamics.levels import predict
from deploy_ros.cli.main import main
from deploy_ros.dynamics.environment import FLIGHT
from deploy_ros.dynamics.properties import PROPERTY_GUESSES, PROPERTY_RANGES, PROTOTYPE
from deploy_ros.dynamics.scenes import load_scenes, scene_for
from deploy_ros.kinematics.clearance import CONTACT_SAMPLES, contact_progress, sequence_clearance
from deploy_ros.kinematics.section import LongeronSection
from deploy_ros.kinematics.structure_file import structure_section
from deploy_ros.prediction.envelope import EnvelopeModel, EnvelopeSettings

CONFIG, TIGHT_CONFIG = "config/prototype_1p7m.yaml", "config/prototype_1p7m_tight.yaml"
FIDELITY = "docs/fidelity.md"
QUICK = ["--samples", "3", "--level", "one-dof", "--inputs",
         "hairpin_offset_square_2_m,flange_arc_length_m,flange_subtended_angle_rad"]


def design(path: str) -> sv.Design:
    section = structure_section(path)
    return sv.Design(section["structure"], section["planning"])


DESIGN, TIGHT = design(CONFIG), design(TIGHT_CONFIG)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """One quick run: (JSON printed, output directory)."""
    out = tmp_path_factory.mktemp("sensitivity")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["sensitivity", *QUICK, "--json", "--out", str(out)]) == 0
    return json.loads(printed.getvalue()), out


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    """`deploy-ros plan --json` of the default and the tight structure: {config: JSON printed}."""
    documents = {}
    for config, code in ((CONFIG, 0), (TIGHT_CONFIG, 1)):
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            assert main(["plan", config, "--json", "--out", str(tmp_path_factory.mktemp("plan") / "seq.yaml")]) == code
        documents[config] = json.loads(printed.getvalue())
    return documents


def test_every_uncertain_input_has_a_range_around_its_nominal_and_a_source():
    ranges = DESIGN.input_ranges()
    assert {f.name for f in fields(PROTOTYPE)} == set(PROPERTY_GUESSES)
    assert set(PROPERTY_GUESSES) - set(ranges) == {"retractor_tension_flat_n"}
    for name, spec in ranges.items():
        assert spec.low <= spec.nominal <= spec.high and spec.source, name
    # The retractor's folded tension spans "less than 4 N", slack included; its flat tension is a
    # share of it (a spring retractor relaxes as it reels in), nominal the properties' own.
    assert (ranges["retractor_tension_star_n"].low, ranges["retractor_tension_star_n"].high) == (0.0, 4.0)
    relaxation = ranges[sv.RETRACTOR_RELAXATION]
    assert (relaxation.low, relaxation.high) == (0.0, 1.0)
    drawn = sv._properties({**DESIGN.nominal_values(), "retractor_tension_star_n": 2.0, sv.RETRACTOR_RELAXATION: 0.25})
    assert (drawn.retractor_tension_star_n, drawn.retractor_tension_flat_n) == (2.0, 0.5)
    assert sv._properties(DESIGN.nominal_values()) == PROTOTYPE
    assert all(PROPERTY_RANGES[name] == PROPERTY_GUESSES[name][:2] for name in PROPERTY_RANGES)
    # The TRAC section's ranges are the ones its laminate once had, about the structure file's section.
    section = DESIGN.module.section
    assert ranges["flange_arc_length_m"].nominal == section.flange_arc_length_m
    assert (ranges["flange_arc_length_m"].low, ranges["flange_arc_length_m"].high) == pytest.approx((0.012, 0.020))
    assert (ranges["flange_subtended_angle_rad"].low, ranges["flange_subtended_angle_rad"].high) == \
        pytest.approx((1.3, 1.9))
    assert {sv.hairpin_input(k) for k in (1, 2, 3)} <= set(ranges)


def test_the_design_stays_as_configured_in_every_draw():
    """The gap between the squares, their sizes, widths and connector spacing are design inputs:
    no draw changes them, only the fold locations move (by the hairpin offsets) and the section."""
    assert not {"square_gap_m", "strip_width_m", "joint_spacing_m", "envelope_height_m"} & set(DESIGN.input_ranges())
    configured = DESIGN.module
    values = {**DESIGN.nominal_values(), sv.hairpin_input(2): 0.002, "flange_subtended_angle_rad": 1.4}
    built = DESIGN.as_built(values)
    assert [(sq.L1, sq.b) for sq in built.squares] == [(sq.L1, sq.b) for sq in configured.squares]
    assert built.joint_spacing == configured.joint_spacing
    assert [b.d_outer - c.d_outer for b, c in zip(built.squares, configured.squares)] == pytest.approx([0, 0.002, 0])
    assert DESIGN.as_built(DESIGN.nominal_values()) == configured


def test_the_figures_move_as_the_geometry_says(study):
    document, out = study
    nominal, tornado = document["nominal"], {row["input"]: row for row in document["tornado"]}
    module = DESIGN.module
    reach = module.section.reach_m
    # Tightest where square 1 lies flat against square 2's folded wall at square 2's fold: their
    # distance less both flanges' reach (as kinematics/clearance.py's tests derive it).
    wall = module.squares[1].d_outer - module.squares[0].L1 / 2
    assert nominal["least_clearance_m"] == pytest.approx(wall - 2 * reach, abs=1e-9)
    assert not nominal["interference"] and nominal["planner_choice"] == "1|2,3"
    # Square 2's hairpins move its folded wall, and the margin, by as much.
    hairpin = tornado[sv.hairpin_input(2)]
    for end, sign in (("at_low", -1), ("at_high", 1)):
        assert hairpin[end]["least_clearance_m"] == pytest.approx(nominal["least_clearance_m"] + sign * 0.003, abs=1e-9)
    # A longer flange arc reaches further out of both longerons: the margin loses twice the reach gained.
    arc = tornado["flange_arc_length_m"]
    wider = LongeronSection(arc["high"], module.section.flange_subtended_angle_rad).reach_m
    assert arc["at_high"]["least_clearance_m"] == pytest.approx(nominal["least_clearance_m"] - 2 * (wider - reach),
                                                                abs=1e-9)
    # The planner placed the folds so that the arc stays off the batten over the whole placement
    # tolerance: a hairpin at either end of it bends no batten.
    assert nominal["batten_moment_ratio"] == 0 and hairpin["at_high"]["batten_moment_ratio"] == 0
    assert len(document["draws"]) == 3
    for band in document["bands"]:
        if band["latched"]:
            assert band["min"] <= band["p05"] <= band["median"] <= band["p95"] <= band["max"]
        assert band["latched"] + band["stalls"] + band["invalid"] == band["evaluated"] == 3
    assert sum(document["planner_choice"].values()) == pytest.approx(1.0)
    for name in ("sensitivity.json", "tornado.png", "spread.png"):
        assert (out / name).stat().st_size > 0
    assert (out / "tornado.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_release_whose_path_jams_is_a_stall_with_no_latch_time_at_every_level():
    """The tight prototype's release 1 meets square 2's folded wall (contact_progress inside the
    step). The reference stops there by itself (contact per square); the nominal path knows no
    contact and latches through the wall; the study counts the release as a stall at every level
    and keeps it out of the latch spread."""
    module, scheme = TIGHT.module, TIGHT.scheme
    assert contact_progress(module, scheme, 0) is not None and contact_progress(module, scheme, 1) is None
    assert np.isfinite(predict("nominal-path", module, scheme)[0].latch_s).all()  # what the level alone says
    assert predict("reference", module, scheme)[0].jammed
    scenes = [sv.StudyScene(FLIGHT, level, None) for level in ("nominal-path", "one-dof", "reference")]
    labels = [scene.label for scene in scenes]
    assert len(set(labels)) == 1  # one environment: each level evaluated on its own below
    clear = sv.evaluate(DESIGN, DESIGN.nominal_values(), scenes[1:2], planner=False)
    for scene in scenes:
        jammed = sv.evaluate(TIGHT, TIGHT.nominal_values(), [scene], planner=False)
        assert jammed["interference"] and jammed["least_clearance_m"] < 0
        first, second = jammed["releases"][scene.label]
        assert first == {"outcome": sv.STALL, "latch_s": None, "pull_ratio": None}
        assert second["outcome"] == sv.LATCH and second["latch_s"] > 0
    band = sv.release_bands([jammed, clear], FLIGHT.label, 2)[0]
    assert (band["latched"], band["stalls"], band["invalid"], band["stall_fraction"]) == (1, 1, 0, 0.5)
    assert band["median"] == band["min"] == band["max"] == sv.latch_s(clear, FLIGHT.label, 1)


def test_the_study_takes_the_levels_the_scene_table_gives_the_envelope(tmp_path):
    """Flight, a ground test and a ground test with the retractor slack, each at the level of the
    envelope's scene in its environment: the table decides, and a level asked for overrides it."""
    scenes = sv.study_scenes()
    assert [scene.label for scene in scenes] == ["flight", "ground", "ground, retractor off"]
    for scene in scenes:
        table = scene_for("envelope", scene.environment.name)
        assert (scene.level, scene.scene) == (table.level, table.name)
    edited = tmp_path / "scenes.yaml"
    edited.write_text(Path("config/scenes.yaml").read_text().replace(
        "consumers: [envelope]\n    level: reference", "consumers: [envelope]\n    level: one-dof"))
    assert [scene.level for scene in sv.study_scenes(load_scenes(edited))] == ["one-dof"] * 3
    assert {scene.level for scene in sv.study_scenes(level="nominal-path")} == {"nominal-path"}


def test_a_release_whose_path_the_pull_invalidates_is_counted_apart_from_latches_and_stalls():
    """In a ground test the nominal 3 N retractor makes release 2's path invalid (the pull's moment
    across square 3's fold passes the longerons' peak fold moment): no latch time, an invalid path.
    Slack, or at a fraction of a newton, the path holds and the release latches; release 1 and the
    retractor-off scene do not feel it."""
    scenes = sv.study_scenes(level="one-dof")[1:]
    slack = {**DESIGN.nominal_values(), "retractor_tension_star_n": 0.0}
    pulled, loose = (sv.evaluate(DESIGN, values, scenes, planner=False) for values in (DESIGN.nominal_values(), slack))
    first, second = pulled["releases"]["ground"]
    assert first["outcome"] == sv.LATCH and second["outcome"] == sv.INVALID and second["latch_s"] is None
    assert second["pull_ratio"] > 1
    assert [row["outcome"] for row in pulled["releases"]["ground, retractor off"]] == [sv.LATCH, sv.LATCH]
    assert loose["releases"]["ground"][1]["outcome"] == sv.LATCH and loose["releases"]["ground"][1]["pull_ratio"] == 0
    assert loose["releases"]["ground"][1]["latch_s"] == pytest.approx(sv.latch_s(pulled, "ground, retractor off", 2))
    band = sv.release_bands([pulled, loose], "ground", 2)[1]
    assert (band["latched"], band["stalls"], band["invalid"], band["invalid_fraction"]) == (1, 0, 1, 0.5)


def test_flanges_wider_than_the_gap_cannot_lie_flat_and_interfere():
    """At the wide end of the section's range the flanges reach 2 x 18.6 mm, more than the tight
    prototype's 30 mm gap: that structure is not built, interferes, and has neither latch nor stall."""
    values = {**TIGHT.nominal_values(), "flange_arc_length_m": 0.020, "flange_subtended_angle_rad": 1.3}
    assert TIGHT.as_built(values) is None
    figures = sv.evaluate(TIGHT, values, sv.study_scenes(level="one-dof"))
    assert figures["interference"] and figures["least_clearance_m"] is None
    assert figures["planner_choice"] == "cannot lie flat"
    assert all(releases is None for releases in figures["releases"].values())
    band = sv.release_bands([figures], FLIGHT.label, 2)[0]
    assert band["evaluated"] == 0 and band["stall_fraction"] is None and band["invalid_fraction"] is None
    assert sv.interference([figures]) == {"probability": 1.0, "draws": 1, "cannot_lie_flat": 1}


def _wall_interference_probability(design: sv.Design, rng) -> float:
    """The share of the input ranges over which square 1, flat, meets square 2's folded wall: the
    wall at square 2's fold, moved by its hairpin offset, less square 1's flat edge, less both
    flanges' reach (a structure whose flanges do not fit the gap is counted in too: it lies below)."""
    ranges, module = design.input_ranges(), design.module
    s, alpha, offset = (rng.uniform(ranges[name].low, ranges[name].high, 200_000)
                        for name in ("flange_arc_length_m", "flange_subtended_angle_rad", sv.hairpin_input(2)))
    reach = 2 * s / alpha * np.sin(alpha / 2)
    wall = module.squares[1].d_outer + offset - module.squares[0].L1 / 2
    return float(np.mean(wall - 2 * reach < 0))


def test_plan_reports_the_probability_of_interference_over_the_input_ranges(plans):
    """The tight prototype (30 mm gap) interferes at nominal by 5.6 mm and its flanges do not fit the
    gap over much of the section's range, so its release 1 meets square 2's wall for most of the
    ranges; the default (50 mm) clears even at the worst corner (reach 18.6 mm, square 2's hairpins
    3 mm inward: 2.8 mm left), so no draw interferes. The plan's seeded estimate agrees with that
    wall criterion within three binomial standard errors of its draw count."""
    rng = np.random.default_rng(1)
    for config, plan_design in ((CONFIG, DESIGN), (TIGHT_CONFIG, TIGHT)):
        document = plans[config]
        draws, share = document["interference_draws"], document["interference_probability"]
        assert draws == sv.PLAN_DRAWS and document["interference_seed"] == sv.PLAN_SEED
        expected = _wall_interference_probability(plan_design, rng)
        assert abs(share - expected) <= 3 * np.sqrt(max(expected * (1 - expected), 1e-12) / draws) + 1e-12, config
        bands = document["latch_bands"]
        assert [band["release"] for band in bands] == [1, 2] and document["latch_level"] == "one-dof"
        for band in bands:
            assert band["latched"] + band["stalls"] + document["cannot_lie_flat_draws"] == draws
            if band["latched"]:
                assert band["p05"] <= band["median"] <= band["p95"]
    assert plans[CONFIG]["interference_probability"] == 0.0 and plans[CONFIG]["cannot_lie_flat_draws"] == 0
    assert plans[TIGHT_CONFIG]["interference_probability"] > 0.5 and plans[TIGHT_CONFIG]["cannot_lie_flat_draws"] > 0
    assert all(band["stalls"] == 0 for band in plans[CONFIG]["latch_bands"])


def test_the_plan_prints_the_interference_and_the_latch_bands(capsys, tmp_path):
    assert main(["plan", CONFIG, "--out", str(tmp_path / "seq.yaml")]) == 0
    printed = capsys.readouterr().out
    assert f"{sv.PLAN_DRAWS} draws, seed {sv.PLAN_SEED}): interference probability 0 %" in printed
    assert "release 1 latch (one-dof):" in printed and "release 2 latch (one-dof):" in printed


def test_the_latch_spread_sets_each_release_envelope_when_asked(study):
    document, _ = study
    settings = sv.envelope_settings(document)
    with pytest.raises(ValueError, match="release 2 in ground does not latch"):
        sv.envelope_settings(document, "ground")  # the nominal 3 N retractor invalidates its path
    assert EnvelopeSettings().latch_factors == ()  # the declared x0.5..x2 stays the default
    timing = type("Timing", (), {"progress": lambda self, j, t: np.clip(np.asarray(t) / 0.5, 0, 1),
                                 "duration_s": lambda self, j: 0.5})()
    model = EnvelopeModel(timing, 2, settings)
    for j, row in enumerate(row for row in document["envelope_factors"] if row["scene"] == "flight"):
        assert settings.factors(j) == (row["fastest"], row["slowest"])
        envelope = model.envelope(j, np.zeros(4))
        assert envelope.earliest_latch_s < envelope.predicted_latch_s < envelope.latest_latch_s
    with pytest.raises(ValueError, match="latch_factors of release 1"):
        EnvelopeSettings(latch_factors=((2.0, 1.0),))


@pytest.mark.parametrize("argv, option", [(["--inputs", "nothing"], "--inputs"), (["--level", "best"], "--level"),
                                          (["--samples", "0"], "--samples"), (["--scenes", "nothing.yaml"], "--scenes"),
                                          (["--structure", "test/data/contiguous_1p7m.yaml"], "--structure")])
def test_bad_options_are_refused_naming_the_option(argv, option, capsys):
    assert main(["sensitivity", *argv]) == 2
    assert option in capsys.readouterr().err


def test_the_documented_plan_figures_are_the_plans(plans):
    """docs/fidelity.md: the interference and the one-DOF latch bands `deploy-ros plan` reports for
    the default and the tight prototype, and the share of the section's range over which the tight
    prototype's flanges do not fit its gap."""
    tight, default = plans[TIGHT_CONFIG], plans[CONFIG]
    first = tight["latch_bands"][0]
    check(FIDELITY, "reports an interference probability of {} % over its {} draws ({} cannot lie flat), with release 1 "
                    "stalling in {} of the {} draws that lie flat, against {} % for the default",
          100 * tight["interference_probability"], tight["interference_draws"], tight["cannot_lie_flat_draws"],
          first["stalls"], first["evaluated"], 100 * default["interference_probability"])
    one, two = default["latch_bands"]
    check(FIDELITY, "the default's bands: release 1 {}-{} s, median {} s; release 2 {}-{} s, median {} s; no stall",
          one["p05"], one["p95"], one["median"], two["p05"], two["p95"], two["median"])
    assert one["stalls"] == two["stalls"] == 0
    check(FIDELITY, "interferes at nominal ({} mm)", sequence_clearance(TIGHT.module, TIGHT.scheme, CONTACT_SAMPLES).least, scale=1e3)
    ranges, midpoints = TIGHT.input_ranges(), (np.arange(1000) + 0.5) / 1000  # the share over a 1000 x 1000 grid
    s, alpha = np.meshgrid(*(ranges[name].low + midpoints * (ranges[name].high - ranges[name].low)
                             for name in ("flange_arc_length_m", "flange_subtended_angle_rad")))
    gap = TIGHT.module.squares[1].geometry.L2 / 2 - TIGHT.module.squares[0].L1 / 2
    check(FIDELITY, "its flanges do not fit its gap for {} % of the section's range",
          100 * np.mean(2 * (2 * s / alpha * np.sin(alpha / 2)) > gap))
