"""The planner classifies release schemes from the model's numbers and writes what the sequencer runs."""
import json
from pathlib import Path

import numpy as np
import pytest

from deploy_ros.cli.main import main
from deploy_ros.kinematics.structure_file import module_from_parameters, structure_section
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.planning.placement import search_placement, unbent_placement, with_set_fold
from deploy_ros.planning.schemes import classify_schemes, evaluate_scheme, ordered_partitions
from deploy_ros.sequencing.sequence import load_sequence, load_validated

CONFIG = Path("config/prototype_1p7m.yaml")
TIGHT_CONFIG = Path("config/prototype_1p7m_tight.yaml")
PARAMS = structure_section(CONFIG)
MODULE = module_from_parameters(PARAMS["structure"])
TIGHT = module_from_parameters(structure_section(TIGHT_CONFIG)["structure"])
LIMITS = PlanningLimits.from_parameters(PARAMS["planning"])


def test_every_ordered_scheme_is_enumerated():
    assert len(list(ordered_partitions((1, 2, 3)))) == 13  # the Fubini number of 3
    assert len(set(ordered_partitions((1, 2, 3, 4)))) == 75


def test_model_rejects_one_square_at_a_time_and_accepts_1_then_2_and_3():
    one_at_a_time = evaluate_scheme(MODULE, [[1], [2], [3]], LIMITS)
    two_step = evaluate_scheme(MODULE, [[1], [2, 3]], LIMITS)
    assert not one_at_a_time.admissible
    assert any("centre cord" in v for v in one_at_a_time.violations)
    assert two_step.admissible and two_step.violations == ()


def test_the_papers_rule_comes_out_of_the_ranking():
    reports = classify_schemes(MODULE, LIMITS)
    admissible = [r.text for r in reports if r.admissible]
    assert admissible[0] == "1|2,3"
    # Only the innermost square alone, then pairs: nothing that moves the centre or frees 3 at once.
    assert all(r.startswith("1|") for r in admissible)


def test_a_low_attachment_point_overstretches_the_centre_cord():
    from dataclasses import replace
    low = replace(MODULE, attachment_height=0.0)
    report = evaluate_scheme(low, [[1], [2], [3]], LIMITS)
    assert any(v.startswith("OD exceeds its cord by") and "mm in step" in v for v in report.violations)


def test_the_configured_placement_is_the_unbent_one():
    placed = unbent_placement(MODULE, LIMITS.hairpin_placement_tolerance_m)
    assert [sq.d_outer for sq in MODULE.squares] == pytest.approx([sq.d_outer for sq in placed.squares], abs=1e-5)


def test_clearance_is_a_physical_veto_with_its_margin_in_mm():
    report = evaluate_scheme(TIGHT, [[1], [2, 3]], LIMITS)
    assert not report.admissible
    assert "squares 1 and 2 interfere in step 1: flange clearance -5.6 mm" in report.violations
    rows = report.placement.entries()
    assert len(rows) == 2 * 3  # every step and pair of squares
    jammed = next(r for r in rows if r["step"] == 1 and r["squares"] == [1, 2])
    assert jammed["shortfall_m"] == pytest.approx(-jammed["margin_m"]) and jammed["shortfall_m"] > 0.002
    assert all(r["shortfall_m"] == 0 for r in evaluate_scheme(MODULE, [[1], [2, 3]], LIMITS).placement.entries())


def test_a_bent_batten_loads_the_longerons_and_is_a_veto():
    """Set 2's fold on square 2 moved to the L2 tip clears square 1 of the tight prototype, but
    the fold arc then half lies on the batten: its moment is above the longerons' peak moment."""
    moved = with_set_fold(TIGHT, [2], 1.0)
    report = evaluate_scheme(moved, [[1], [2, 3]], LIMITS)
    ratio = report.placement.batten_moment_ratio
    assert ratio[0] == ratio[2] == 0.0 and ratio[1] > 1.0
    assert report.placement.clears
    assert any("square 2's bent diagonal batten" in v and "buckling" in v for v in report.violations)


def test_the_search_trades_clearance_for_batten_moment():
    tight = search_placement(TIGHT, [[1], [2, 3]], LIMITS, points=21)
    assert tight.set_ratio[0] == 0.0 and tight.margin_m[0] < 0  # the configured placement jams, unbent
    assert np.all(np.diff(tight.margin_m[tight.fractions <= 1.0]) > 0)  # moving out clears ...
    assert np.all(np.diff(tight.set_ratio[tight.fractions <= 1.0]) >= 0)  # ... and bends the batten
    relocation = tight.relocation()
    assert relocation["fraction"] is not None and relocation["margin_m"] >= 0
    assert not relocation["acceptable"] and relocation["batten_moment_ratio"][1] > tight.allowed_ratio
    default = search_placement(MODULE, [[1], [2, 3]], LIMITS, points=21).relocation()
    assert default["acceptable"] and default["margin_m"] >= evaluate_scheme(MODULE, [[1], [2, 3]], LIMITS).placement.least_margin_m


def test_reasons_name_the_physics_and_the_policy_apart():
    one_at_a_time = evaluate_scheme(MODULE, [[1], [2], [3]], LIMITS)
    assert one_at_a_time.od_margin_m >= 0  # at h/b = 1 the cord is never overstretched ...
    assert 0.4 < one_at_a_time.overstretch_below_hb < 0.5  # ... only with O below mid-height
    all_at_once = evaluate_scheme(MODULE, [[1, 2, 3]], LIMITS)
    assert all_at_once.violations == () and not all_at_once.admissible
    assert all_at_once.policy and "design policy" in all_at_once.policy[0]
    two_step = evaluate_scheme(MODULE, [[1], [2, 3]], LIMITS)
    assert two_step.jd_margin_m == pytest.approx(-0.0059, abs=5e-4)  # a cord stretched 5.9 mm ...
    assert two_step.cord_spare_m == pytest.approx(LIMITS.cord_tolerance_m + two_step.jd_margin_m)  # ... 4 mm spare


def test_plan_cli_writes_the_default_sequence(tmp_path, capsys):
    out = tmp_path / "seq.yaml"
    assert main(["plan", str(CONFIG), "--json", "--draws", "0", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["chosen"] == "1|2,3"
    assert {"groups", "admissible", "violations", "od_margin_m", "jd_margin_m", "max_height_m", "clearance",
            "batten_moment_ratio"} <= set(data["schemes"][0])
    assert len(data["clearance"]) == 6 and all(row["shortfall_m"] == 0 for row in data["clearance"])
    assert min(row["margin_m"] for row in data["clearance"]) == pytest.approx(0.0144, abs=1e-4)
    assert data["batten_moment_ratio"] == [0.0, 0.0, 0.0]
    written = load_validated(out)  # checksummed and valid
    default = load_sequence("config/sequence_default.yaml")
    assert [(s.kind, s.squares, s.ack_timeout_s, s.settle_timeout_s) for s in written.steps] == \
        [(s.kind, s.squares, s.ack_timeout_s, s.settle_timeout_s) for s in default.steps]


def test_plan_writes_no_sequence_for_a_structure_that_cannot_be_cleared(tmp_path, capsys):
    out = tmp_path / "seq.yaml"
    assert main(["plan", str(TIGHT_CONFIG), "--json", "--draws", "0", "--out", str(out)]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["chosen"] is None and not out.exists() and "sequence_file" not in data
    assert "squares 1 and 2 interfere in step 1" in data["reason"]
    assert main(["plan", str(TIGHT_CONFIG), "--draws", "0", "--out", str(out)]) == 1
    assert "no sequence written" in capsys.readouterr().out and not out.exists()


def test_a_tampered_sequence_file_is_refused_by_its_checksum(tmp_path, capsys):
    out = tmp_path / "seq.yaml"
    assert main(["plan", str(CONFIG), "--draws", "0", "--out", str(out)]) == 0
    out.write_text(out.read_text().replace("squares: [1]", "squares: [2]"))
    with pytest.raises(Exception, match="checksum"):
        load_validated(out)


def test_scheme_option_exits_1_with_the_violation(capsys):
    assert main(["plan", str(CONFIG), "--draws", "0", "--scheme", "1|2|3"]) == 1
    assert "centre cord goes slack by" in capsys.readouterr().out
    assert main(["plan", str(CONFIG), "--draws", "0", "--scheme", "1|2,3"]) == 0


@pytest.mark.parametrize("scheme, message", [
    ("1|2,4", "unknown square 4"), ("1|2", "square 3 is never released"),
    ("1,2|2,3", "released in steps 1 and 2"), ("1||2,3", "group 2 is empty"), ("a|b", "not a list"),
])
def test_bad_schemes_exit_2_with_a_clear_error(scheme, message, capsys):
    assert main(["plan", str(CONFIG), "--scheme", scheme]) == 2
    assert message in capsys.readouterr().err


def test_draws_below_zero_exit_2_and_write_nothing(tmp_path, capsys):
    assert main(["plan", str(CONFIG), "--draws", "-1", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "--draws" in capsys.readouterr().err and not (tmp_path / "x.yaml").exists()


def test_n_that_does_not_match_the_geometry_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(CONFIG.read_text().replace("n_squares: 3", "n_squares: 4"))
    assert main(["plan", str(bad), "--draws", "0", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "does not match the geometry" in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()  # bad input changes nothing


def test_the_sequence_of_a_scheme_has_a_release_step_per_set_and_names_a_missing_setting():
    from deploy_ros.planning.sequence_file import PlanningSettingMissing, sequence_mapping

    planning = {"sequence_id": "p", "tension_n": 5.0, **{f"{kind}_{what}_timeout_s": 1.0
                for kind in ("uncoil", "release", "tension") for what in ("ack", "settle")},
                "uncoil_rate_rad_s": 0.5}
    mapping = sequence_mapping(((1,), (2, 3)), planning)
    assert mapping["id"] == "p-1-23" and list(mapping["actuators"]) == ["set1", "set2"]
    assert [(s["id"], s.get("squares")) for s in mapping["steps"]] == [
        ("uncoil", None), ("release_set1", [1]), ("release_set2", [2, 3]), ("tension", None)]
    with pytest.raises(PlanningSettingMissing, match="planning.uncoil_rate_rad_s is missing"):
        sequence_mapping(((1,),), {})
