"""Fidelity per scene: the lowest level meeting a scene's accuracy, and what it saves."""
import numpy as np
import pytest

from deploy_ros.benchmark import fidelity as fd
from deploy_ros.dynamics.properties import PROTOTYPE
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.kinematics.module import module_from_progress, scheme_progress

MODULE, SCHEME = load_structure()


def test_each_arm_maps_onto_its_two_half_strips_and_the_eight_copies_tile_the_square():
    step = len(SCHEME) - 1
    partial, full = (np.broadcast_to(v, (3, 4, MODULE.n)).copy() for v in scheme_progress(MODULE, SCHEME, step, 0.0))
    full[..., 1:] = np.linspace(0, 1, 3)[:, None, None]
    same = fd.structure_points(MODULE, partial, full)
    one = module_from_progress(MODULE, partial[:, 0], full[:, 0]).points
    copies = fd.symmetry_copies()
    assert same.shape == (3, 8, MODULE.n, 8, 3)
    assert np.allclose(same, np.einsum("hij,snkj->shnki", copies, one))
    assert np.allclose(np.einsum("hij,hkj->hik", copies, copies), np.eye(3))
    assert sorted(np.round(np.linalg.det(copies)).tolist()) == [-1] * 4 + [1] * 4
    # The flat outer square's tips C land on the four corners, one per arm (diagonal sqrt2 L1).
    tips = same[-1, :, -1, 2]
    assert np.allclose(np.linalg.norm(tips[:, :2], axis=-1), np.sqrt(2) * MODULE.squares[-1].L1 / 2)
    arms = fd.arm_of_half_strip()
    for arm in range(4):
        assert len({tuple(np.round(p, 9)) for p in tips[arms == arm]}) == 1  # both halves meet at its corner
    # An arm held back moves only its own two half-strips.
    lagging = full.copy()
    lagging[:, 2] = 0.0
    moved = np.any(abs(fd.structure_points(MODULE, partial, lagging) - same) > 0, axis=(0, 2, 3, 4))
    assert moved.tolist() == (arms == 2).tolist()


@pytest.fixture(scope="module")
def report():
    scenes = [fd.Scene("sequencing", "", 1e-6, None, 20.0), fd.Scene("envelope", "", 1.0, 5e-2, 20.0),
              fd.Scene("replay", "", 1e-6, 1e-6, 50.0)]
    return {row["scene"]: row for row in fd.scene_report(MODULE, SCHEME, scenes, repeats=1)}


def test_each_scene_gets_the_lowest_level_that_meets_it(report):
    names = [level.name for level in fd.LEVELS]
    assert report["envelope"]["selected"] == "cord-tension"  # the arms' scatter is within 50 ms
    assert report["replay"]["selected"] == fd.FULL_MODEL.name
    for row in report.values():
        levels = {level["level"]: level for level in row["levels"]}
        chosen = names.index(row["selected"])
        assert levels[row["selected"]]["meets"] and not any(levels[n]["meets"] for n in names[:chosen])
        assert levels[fd.FULL_MODEL.name]["position_error_m"] == 0.0
        # measured, never asserted beyond "cheaper": every level below the full model costs less
        assert all(levels[n]["cost_ratio"] < 1.0 for n in names[:-1])


def test_the_retractor_is_what_the_timing_misses_without_it(report):
    levels = {level["level"]: level for level in report["envelope"]["levels"]}
    # Nominal timing is off by the difference between its 2 s and the dynamics' latch times.
    assert levels["nominal-path"]["timing_error_s"] > 1.0
    # Without the retractor the second release latches near 0.6 s, with it near 0.12 s.
    for name in ("one-dof", "dof-per-square"):
        assert levels[name]["timing_error_s"] > 0.3
    assert levels["cord-tension"]["timing_error_s"] < 0.05


def test_per_arm_properties_scatter_about_the_base_and_zero_scatter_gives_identical_arms():
    arms = fd.arm_properties()
    for name, width in fd.ARM_SCATTER.items():
        values = np.array([getattr(a, name) for a in arms]) / getattr(PROTOTYPE, name)
        assert np.all(abs(values - 1) <= width) and np.ptp(values) > 0
    assert set(fd.arm_properties(scatter={name: 0.0 for name in fd.ARM_SCATTER})) == {PROTOTYPE}


def test_scene_files_are_validated(tmp_path):
    assert [s.name for s in fd.load_scenes()] == ["sequencing_check", "figures", "monitor_envelope", "live_monitor",
                                                  "test_replay"]
    bad = tmp_path / "scenes.yaml"
    bad.write_text("scenes:\n  quick:\n    position_tolerance_m: -1\n    rate_hz: 10\n")
    with pytest.raises(ValueError, match="scene quick: position_tolerance_m must be a number > 0"):
        fd.load_scenes(bad)
    bad.write_text("scenes:\n  quick:\n    position_tolerance_m: 1.0e-3\n    rate_hz: 10\n    timing_tolerance_s: 0\n")
    with pytest.raises(ValueError, match="timing_tolerance_s must be > 0 or null"):
        fd.load_scenes(bad)
    bad.write_text("nothing: here\n")
    with pytest.raises(ValueError, match="non-empty `scenes` mapping"):
        fd.load_scenes(bad)
    with pytest.raises(ValueError, match="cannot read scene file"):
        fd.load_scenes(tmp_path / "missing.yaml")
