"""Fidelity per scene: the scene table's levels are the ones the selection gives, the levels
differ measurably, and the figures docs/fidelity.md states are the ones measured."""
import math

import pytest

from deploy_ros.benchmark import fidelity as fd
from deploy_ros.dynamics.levels import LEVEL_NAMES, REFERENCE
from deploy_ros.dynamics.scenes import CONSUMERS, load_scenes, scene_for
from deploy_ros.kinematics.structure_file import load_structure

MODULE, SCHEME = load_structure()


@pytest.fixture(scope="module")
def report():
    return fd.fidelity_report(MODULE, SCHEME, load_scenes(), repeats=1)


def _level(report, environment, level):
    where = next(e for e in report["environments"] if e["environment"] == environment)
    return next(row for row in where["levels"] if row["level"] == level)


def test_scene_table_levels_are_the_ones_the_selection_gives(report):
    """The table is checked, not trusted: each scene's level is the cheapest meeting its
    tolerances against the reference, none below it meets them."""
    for row in report["scenes"]:
        assert row["agrees"], f"{row['scene']}: the table says {row['table_level']}, the selection gives {row['selected']}"
        levels = {level["level"]: level for level in row["levels"]}
        chosen = LEVEL_NAMES.index(row["selected"])
        assert not any(levels[name]["meets"] for name in LEVEL_NAMES[:chosen])
        assert levels[REFERENCE]["position_error_m"] == 0.0 and levels[REFERENCE]["timing_error_s"] == 0.0


def test_every_consumer_has_its_scene_in_flight_and_on_the_ground():
    for consumer in CONSUMERS:
        scene = scene_for(consumer)
        assert consumer in scene.consumers and scene.environment.name == "flight"
        if consumer != "figures":
            assert scene_for(consumer, "ground").environment.name == "ground"
    with pytest.raises(ValueError, match="no scene in the scene table gives figures its level in ground"):
        scene_for("figures", "ground")


def test_each_level_differs_measurably_from_the_next_simpler_one(report):
    """nominal-path misses the dynamics by more than a second, one-dof misses squares 2 and 3
    leading and lagging (and the latch impulse between them) by a fifth of a second."""
    flight = {level: _level(report, "flight", level) for level in LEVEL_NAMES}
    assert flight["nominal-path"]["latch_error_s"] > 1.0
    assert 0.1 < flight["one-dof"]["latch_error_s"] < flight["nominal-path"]["latch_error_s"]
    assert flight["one-dof"]["position_error_on_path_m"] > 0.01
    for where in report["environments"]:
        assert where["reference_strip_continuity_m"] <= 1e-3


DOCUMENTED = [  # docs/fidelity.md: (environment, level, release, square index, latch s)
    ("flight", "one-dof", 1, 0, 0.385), ("flight", "one-dof", 2, 0, 0.518),
    ("flight", "reference", 1, 0, 0.385), ("flight", "reference", 2, 0, 0.461), ("flight", "reference", 2, 1, 0.725),
    ("ground", "one-dof", 1, 0, 0.417), ("ground", "one-dof", 2, 0, 0.171),
    ("ground", "reference", 2, 0, 0.165), ("ground", "reference", 2, 1, 0.177),
    ("ground, retractor off", "one-dof", 2, 0, 0.558),
    ("ground, retractor off", "reference", 2, 0, 0.530), ("ground, retractor off", "reference", 2, 1, 0.633),
]
DOCUMENTED_ERRORS = [  # docs/fidelity.md: (environment, level, key, value, absolute tolerance)
    ("flight", "nominal-path", "latch_error_s", 1.615, 1e-3), ("flight", "one-dof", "latch_error_s", 0.207, 1e-3),
    ("flight", "nominal-path", "position_error_at_equal_time_m", 0.20, 5e-3),
    ("flight", "nominal-path", "position_error_on_path_m", 0.063, 1e-3),
    ("flight", "one-dof", "position_error_at_equal_time_m", 0.063, 1e-3),
    ("flight", "one-dof", "position_error_on_path_m", 0.063, 1e-3),
    ("ground, retractor off", "one-dof", "latch_error_s", 0.075, 1e-3),
    ("ground, retractor off", "one-dof", "position_error_at_equal_time_m", 0.036, 1e-3),
    ("ground, retractor off", "one-dof", "position_error_on_path_m", 0.037, 1e-3),
    ("ground", "one-dof", "position_error_on_path_m", 0.008, 1e-3), ("ground", "one-dof", "latch_error_s", 0.007, 1e-3),
]


@pytest.mark.parametrize("environment, level, release, column, latch", DOCUMENTED)
def test_the_documented_latch_times_are_the_measured_ones(report, environment, level, release, column, latch):
    row = _level(report, environment, level)["releases"][release - 1]
    assert row["latch_s"][column] == pytest.approx(latch, abs=1e-3)


@pytest.mark.parametrize("environment, level, key, value, tolerance", DOCUMENTED_ERRORS)
def test_the_documented_errors_are_the_measured_ones(report, environment, level, key, value, tolerance):
    assert _level(report, environment, level)[key] == pytest.approx(value, abs=tolerance)


def test_no_level_predicts_release_2_of_a_ground_test_under_the_nominal_retractor(report):
    for level in LEVEL_NAMES:
        first, second = _level(report, "ground", level)["releases"]
        assert first["credible"] and not second["credible"] and not second["pull"]["valid"]
    ground_scenes = [row for row in report["scenes"] if row["environment"] == "ground"]
    assert ground_scenes and all(not row["credible"] for row in ground_scenes)
    assert all(row["credible"] for row in report["scenes"] if row["environment"] == "flight")
    assert all(math.isfinite(t) for r in _level(report, "ground, retractor off", REFERENCE)["releases"] for t in r["latch_s"])


def test_scene_files_are_validated(tmp_path):
    assert [s.name for s in load_scenes()][:4] == ["figures", "live_monitor", "monitor_envelope", "plant"]
    bad = tmp_path / "scenes.yaml"
    good = "    environment: flight\n    level: reference\n    rate_hz: 10\n"
    for text, message in (
            ("scenes:\n  quick:\n    position_tolerance_m: -1\n" + good, "scene quick: position_tolerance_m must be a number > 0"),
            ("scenes:\n  quick:\n    position_tolerance_m: 1.0e-3\n    timing_tolerance_s: 0\n" + good,
             "timing_tolerance_s must be a number > 0"),
            ("scenes:\n  quick:\n    position_tolerance_m: 1.0e-3\n" + good.replace("flight", "moon"), "unknown environment 'moon'"),
            ("scenes:\n  quick:\n    position_tolerance_m: 1.0e-3\n" + good.replace("reference", "per-arm"),
             "unknown level 'per-arm'"),
            ("scenes:\n  quick:\n    position_tolerance_m: 1.0e-3\n    consumers: [planner]\n" + good, "consumers must be"),
            ("scenes:\n" + "".join(f"  {n}:\n    position_tolerance_m: 1.0e-3\n    consumers: [figures]\n" + good
                                   for n in ("a", "b")), "figures in flight already takes its level from scene a"),
            ("nothing: here\n", "non-empty `scenes` mapping")):
        bad.write_text(text)
        with pytest.raises(ValueError, match=message):
            load_scenes(bad)
    with pytest.raises(ValueError, match="cannot read scene file"):
        load_scenes(tmp_path / "missing.yaml")
