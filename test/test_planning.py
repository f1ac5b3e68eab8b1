"""The planner classifies release schemes from the model's numbers and writes what the sequencer runs."""
import json
from pathlib import Path

import pytest

from deploy_ros.cli.main import main
from deploy_ros.kinematics.structure_file import module_from_parameters, structure_section
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.planning.placement import flange_clearance, gap_of, search_placement, tip_placement, with_gap
from deploy_ros.planning.schemes import classify_schemes, evaluate_scheme, ordered_partitions
from deploy_ros.sequencing.sequence import load_sequence, load_validated

CONFIG = Path("config/prototype_1p7m.yaml")
PARAMS = structure_section(CONFIG)
MODULE = tip_placement(module_from_parameters(PARAMS["structure"]))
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


def test_flange_clearance_reproduces_the_stalled_inner_square_and_finds_no_admissible_fix():
    # Contiguous squares: flat, square 1's edge lies on square 2's folded wall (step 1) and every
    # pair of flat neighbours shares an edge (step 2); the flange width is all they lack.
    findings = flange_clearance(MODULE, [[1], [2, 3]], LIMITS.flange_width_m)
    assert [(f.step, f.square, f.neighbour) for f in findings] == [(1, 1, 2), (2, 1, 2), (2, 2, 3)]
    assert all(f.shortfall_m == pytest.approx(LIMITS.flange_width_m) for f in findings)
    assert "no fold location of hairpin set 2 in the admissible region" in findings[0].fix
    assert "a gap between the squares of 10.0 mm" in findings[0].fix
    assert flange_clearance(MODULE, [[1], [2, 3]], 0.0) == []  # the paper's thin-shell model: no stall


def test_a_gap_of_two_flange_widths_clears_the_sequence_and_the_search_finds_the_region():
    wide = with_gap(MODULE, 2 * LIMITS.flange_width_m)
    assert gap_of(wide) == pytest.approx([0.02, 0.02])
    assert flange_clearance(wide, [[1], [2, 3]], LIMITS.flange_width_m) == []
    search = search_placement(MODULE, [[1], [2, 3]], LIMITS, fractions=[0.9, 0.97, 1.0], gaps_m=[0.0, 0.02],
                              samples_per_step=9)
    assert not search.admissible[0].any()  # contiguous: no placement of set 2 clears square 1
    assert search.admissible[1].tolist() == [False, False, True]  # 20 mm: only near the tip
    assert search.margin_m[1, 2] == pytest.approx(0.01)  # gap less flange width
    assert search.margin_m[1, 1] == pytest.approx(0.02 - 0.03 * 0.43 - 0.01)  # the wall 12.9 mm further in
    assert search.cord_spare_m[1, 2] > 0 and search.smallest_fix() == pytest.approx((0.02, 1.0, 0.01))


def test_reasons_name_the_physics_and_the_policy_apart():
    one_at_a_time = evaluate_scheme(MODULE, [[1], [2], [3]], LIMITS)
    assert one_at_a_time.od_margin_m >= 0  # at h/b = 1 the cord is never overstretched ...
    assert 0.4 < one_at_a_time.overstretch_below_hb < 0.5  # ... only with O below mid-height
    all_at_once = evaluate_scheme(MODULE, [[1, 2, 3]], LIMITS)
    assert all_at_once.violations == () and not all_at_once.admissible
    assert all_at_once.policy and "design policy" in all_at_once.policy[0]
    two_step = evaluate_scheme(MODULE, [[1], [2, 3]], LIMITS)
    assert two_step.jd_margin_m == pytest.approx(-0.006, abs=5e-4)  # a cord stretched 6 mm ...
    assert two_step.cord_spare_m == pytest.approx(LIMITS.cord_tolerance_m + two_step.jd_margin_m)  # ... 4 mm spare


def test_plan_cli_writes_the_default_sequence(tmp_path, capsys):
    out = tmp_path / "seq.yaml"
    assert main(["plan", str(CONFIG), "--json", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["chosen"] == "1|2,3"
    assert {"groups", "admissible", "violations", "od_margin_m", "jd_margin_m", "max_height_m"} <= set(data["schemes"][0])
    written = load_validated(out)  # checksummed and valid
    default = load_sequence("config/sequence_default.yaml")
    assert [(s.kind, s.squares, s.ack_timeout_s, s.settle_timeout_s) for s in written.steps] == \
        [(s.kind, s.squares, s.ack_timeout_s, s.settle_timeout_s) for s in default.steps]


def test_a_tampered_sequence_file_is_refused_by_its_checksum(tmp_path, capsys):
    out = tmp_path / "seq.yaml"
    assert main(["plan", str(CONFIG), "--out", str(out)]) == 0
    out.write_text(out.read_text().replace("squares: [1]", "squares: [2]"))
    with pytest.raises(Exception, match="checksum"):
        load_validated(out)


def test_scheme_option_exits_1_with_the_violation(capsys):
    assert main(["plan", str(CONFIG), "--scheme", "1|2|3"]) == 1
    assert "centre cord goes slack by" in capsys.readouterr().out
    assert main(["plan", str(CONFIG), "--scheme", "1|2,3"]) == 0


@pytest.mark.parametrize("scheme, message", [
    ("1|2,4", "unknown square 4"), ("1|2", "square 3 is never released"),
    ("1,2|2,3", "released in steps 1 and 2"), ("1||2,3", "group 2 is empty"), ("a|b", "not a list"),
])
def test_bad_schemes_exit_2_with_a_clear_error(scheme, message, capsys):
    assert main(["plan", str(CONFIG), "--scheme", scheme]) == 2
    assert message in capsys.readouterr().err


def test_n_that_does_not_match_the_geometry_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(CONFIG.read_text().replace("n_squares: 3", "n_squares: 4"))
    assert main(["plan", str(bad), "--out", str(tmp_path / "x.yaml")]) == 2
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
