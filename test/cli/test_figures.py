"""`deploy-ros figures` writes every chart of the paper's kinematic section as a real PNG, and its
Fig. 12 starts from the packaged star the model derives: arms on the diagonals, compact."""
from dataclasses import replace

import numpy as np
import pytest

from deploy_ros.cli.main import main
from deploy_ros.kinematics.module import module_from_progress, module_state
from deploy_ros.kinematics.strip import POINT_NAMES
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.plotting.paper_figures import (HAIRPIN_HELD_PANEL, PACKAGED_LAYER_PITCH_M, PACKAGED_PANEL,
                                               fig12_panels, packaged_module, star_footprint, uncoil_state)

EXPECTED = ("fig06_partial_fold_angles.png", "fig08_full_fold_angle.png", "fig10_attachment_distance.png",
            "fig11b_max_height.png", "fig11c_joint_distance.png", "fig12_module_snapshots.png")
MODULE, SCHEME = load_structure()
IDX = {name: i for i, name in enumerate(POINT_NAMES)}
BEYOND_CENTRE_FOLD = [IDX[n] for n in ("B'", "B", "C", "D", "E", "E'")]
RIGID_POINTS = [IDX[n] for n in ("A", "B", "C", "D", "E", "F")]


def test_figures_are_written(tmp_path, capsys):
    assert main(["figures", str(tmp_path)]) == 0
    for name in EXPECTED:
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name


def _with_inner_fold(d1: float):
    return replace(MODULE, squares=tuple(replace(sq, d_inner=d1) for sq in MODULE.squares))


@pytest.mark.parametrize("module", [packaged_module(MODULE), _with_inner_fold(0.02)], ids=["centre", "d1=20mm"])
def test_packaged_star_lies_on_the_diagonal_plane_beyond_the_inner_fold(module):
    """Every strip bent at its inner fold, each half-strip beyond it along a diagonal: the arms."""
    points = module_from_progress(module, np.zeros(module.n), np.zeros(module.n)).points
    beyond = points[:, BEYOND_CENTRE_FOLD]
    assert np.max(abs(beyond[..., 0] - beyond[..., 1])) < 1e-12
    # the strip stands vertical (z-folded): its longerons at the width b apart
    assert np.allclose(abs(points[:, IDX["E"], 2] - points[:, IDX["B"], 2]), [sq.b for sq in module.squares])


def test_the_packaged_star_bends_each_strip_at_its_centre_on_the_central_axis():
    packaged = uncoil_state(MODULE, 0.0)
    assert np.max(abs(packaged.points[:, [IDX["A"], IDX["F"]], :2])) < 1e-12
    assert np.degrees(packaged.inner_fold) == pytest.approx([135.0] * MODULE.n, abs=1e-9)


def test_uncoil_ends_exactly_at_the_hairpin_held_star_the_releases_start_from():
    uncoiled = uncoil_state(MODULE, 1.0).points
    held = module_state(MODULE, SCHEME, -1, 0.0).points
    assert np.max(abs(uncoiled[:, RIGID_POINTS] - held[:, RIGID_POINTS])) < 1e-12
    # the opened centre fold B'E' lies on the straight strip A..B (F..E) it now belongs to
    for a, fold, b in (("A", "B'", "B"), ("F", "E'", "E")):
        seg = [uncoiled[:, IDX[n]] for n in (a, fold, b)]
        lengths = [np.linalg.norm(seg[j] - seg[i], axis=-1) for i, j in ((0, 1), (1, 2), (0, 2))]
        assert np.max(abs(lengths[0] + lengths[1] - lengths[2])) < 1e-12


def test_uncoil_path_is_continuous():
    """theta = pi/4 (1 + progress) runs 45 -> 90 deg; |dP/dtheta| <= sqrt(2) d2 for every key point
    (A: d2 (cos + sin); B..E: sqrt(2) d2 cos), so no sample jumps more than that times the step."""
    progress = np.linspace(0.0, 1.0, 2001)
    points = uncoil_state(MODULE, progress).points
    jumps = np.linalg.norm(np.diff(points, axis=0), axis=-1)  # (samples-1, N, 8)
    d2 = np.array([sq.d_outer for sq in MODULE.squares])
    bound = np.sqrt(2) * d2 * (np.pi / 4) * (progress[1] - progress[0])
    assert np.all(jumps <= bound[None, :, None] + 1e-12)


def test_drawn_packaged_star_is_compact_and_says_how_it_was_separated():
    panels = fig12_panels(MODULE, SCHEME)
    packaged, held = panels[PACKAGED_PANEL], panels[HAIRPIN_HELD_PANEL]
    assert "packaged" in packaged.caption and f"{PACKAGED_LAYER_PITCH_M * 1000:g} mm apart" in packaged.caption
    assert "hairpin-held" in held.caption
    # the model's star has zero width off the diagonals; the drawing spreads the squares (k - 1/2) pitch
    model_off, model_radius = star_footprint(uncoil_state(MODULE, 0.0).points)
    assert model_off < 1e-12
    assert model_radius == pytest.approx(max(sq.L1 for sq in MODULE.squares) / 2, abs=1e-12)
    for k in range(MODULE.n):
        off, _ = star_footprint(packaged.points[k:k + 1])
        assert off == pytest.approx((k + 0.5) * PACKAGED_LAYER_PITCH_M, abs=1e-12)
    drawn_off, drawn_radius = star_footprint(packaged.points)
    held_off, held_radius = star_footprint(held.points)
    # compact: every drawn point within (N - 1/2) pitch of a diagonal, a small part of the walls' reach
    assert drawn_off <= (MODULE.n - 0.5) * PACKAGED_LAYER_PITCH_M + 1e-12
    assert drawn_off < 0.2 * held_off
    assert drawn_radius < held_radius
    # the panels: the hairpins hold every square until its release; the centre folds close only in the uncoil
    assert packaged.held == held.held == tuple(range(MODULE.n))
    assert packaged.closed == tuple(range(MODULE.n)) and held.closed == ()
    assert panels[-1].held == () and panels[-1].closed == ()
