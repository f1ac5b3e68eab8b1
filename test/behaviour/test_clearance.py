"""Non-penetration: the strips of neighbouring squares keep their longerons' flanges apart along
every step, a structure that cannot lie flat is refused, and a jammed step is found where it jams."""
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from deploy_ros.kinematics.clearance import (contact_progress, point_triangle_distance, segment_segment_distance,
                                             segment_triangle_distance, sequence_clearance, square_pair_margins,
                                             wedge_violation)
from deploy_ros.kinematics.module import module_from_progress
from deploy_ros.kinematics.strip import GeometryError, gather, member_index, strip_members
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.model.structure import ARMS
from deploy_ros.planning.placement import with_set_fold
from deploy_ros.prediction.timeline import DeploymentTimeline, StepProgress
from deploy_ros.prediction.stream import PredictionStream
from deploy_ros.sequencing.sequence import load_sequence

MODULE, SCHEME = load_structure("config/prototype_1p7m.yaml")
TIGHT, _ = load_structure("config/prototype_1p7m_tight.yaml")
CONTIGUOUS = "test/data/contiguous_1p7m.yaml"
REACH = MODULE.section.reach_m
HALF_ARC = MODULE.section.star_fold_arc_m / 2
PLACEMENT = 0.003  # planning.hairpin_placement_tolerance_m of both files
STEPS = load_sequence("config/sequence_default.yaml").steps
TAU = np.linspace(0.0, 1.0, 32 * ARMS)


def gap(module, k=0):
    """Flat gap between square k+1's L1 longeron and square k+2's L2 longeron (m)."""
    return (module.squares[k + 1].geometry.L2 - module.squares[k].L1) / 2


def wall_margin(module):
    """Square 1 flat against square 2's folded wall (at square 2's fold): their distance less both flanges."""
    return module.squares[1].d_outer - module.squares[0].L1 / 2 - 2 * REACH


def test_the_configured_hairpins_sit_half_a_fold_arc_and_their_tolerance_inside_the_tips():
    for module in (MODULE, TIGHT):
        for square in module.squares:
            assert square.d_outer == pytest.approx(square.geometry.L2 / 2 - HALF_ARC - PLACEMENT, abs=1e-5)


def _sampled(p0, p1, a, b, c, n=120):
    s = np.linspace(0.0, 1.0, n)
    seg = p0 + np.outer(s, p1 - p0)
    u, v = np.meshgrid(s, s)
    keep = u + v <= 1
    tri = a + np.outer(u[keep], b - a) + np.outer(v[keep], c - a)
    return np.linalg.norm(seg[:, None] - tri[None], axis=-1).min()


def test_distances_agree_with_dense_sampling_including_degenerate_shapes():
    rng = np.random.default_rng(7)
    for k in range(60):
        p0, p1, a, b, c = rng.normal(size=(5, 3))
        if k % 4 == 0:
            p1 = p0  # a zero-length longeron segment (single-fold strips have them)
        if k % 5 == 0:
            c = 0.4 * a + 0.6 * b  # a degenerate panel (the end panel when the fold is at the tip)
        exact, sampled = segment_triangle_distance(p0, p1, a, b, c), _sampled(p0, p1, a, b, c)
        assert sampled - 0.03 <= exact <= sampled + 1e-12
    assert segment_segment_distance(*np.array([[0, 0, 0], [1, 0, 0], [0.5, 0, 0], [2, 0, 0.0]])) == 0.0  # collinear
    assert segment_segment_distance(*np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])) == pytest.approx(1.0)
    assert point_triangle_distance(np.array([0.2, 0.2, 0.5]), np.zeros(3), np.eye(3)[0], np.eye(3)[1]) \
        == pytest.approx(0.5)
    assert segment_triangle_distance(np.array([0.2, 0.2, -1]), np.array([0.2, 0.2, 1]), np.zeros(3),
                                     np.eye(3)[0], np.eye(3)[1]) == 0.0  # pierced


def _every_member_pair(module, points):
    """The margins by brute force: every longeron against every longeron (less 2c) and every
    panel triangle with all its edges (less c) of every other square, both ways round."""
    layouts = [strip_members(sq.geometry) for sq in module.squares]
    seg, tri = gather(points, member_index(layouts, "longerons")), gather(points, member_index(layouts, "triangles"))
    margins = []
    for i, j in zip(*np.triu_indices(module.n, k=1)):
        least = np.inf
        for mover, target in ((i, j), (j, i)):
            p0, p1 = (seg[..., mover, :, None, k, :] for k in range(2))
            q0, q1 = (seg[..., target, None, :, k, :] for k in range(2))
            a, b, c = (tri[..., target, None, :, k, :] for k in range(3))
            least = np.minimum(least, np.minimum(
                segment_segment_distance(p0, p1, q0, q1).min(axis=(-1, -2)) - 2 * module.section.reach_m,
                segment_triangle_distance(p0, p1, a, b, c).min(axis=(-1, -2)) - module.section.reach_m))
        margins.append(least)
    return np.stack(margins, axis=-1)


def test_the_margins_are_those_of_every_member_pair():
    """square_pair_margins skips the member pairs that cannot be the closest (a panel edge that is a
    longeron, a diagonal inside a flat panel, a member that a missing inner fold makes a point): its
    margins are still those of every pair, for folds inside the tips, beyond them (with and without
    an inner fold), squares off the nominal path, and square 2 turned and moved as a rigid body (its
    panels stay flat) so that any member comes closest."""
    rng = np.random.default_rng(3)
    inner = replace(MODULE, squares=tuple(replace(sq, d_inner=0.5 * sq.d_outer) for sq in MODULE.squares))
    for module in (MODULE, TIGHT, with_set_fold(TIGHT, [2, 3], 1.05), with_set_fold(MODULE, [1, 2, 3], 0.5),
                   with_set_fold(inner, [2, 3], 1.05)):
        points = module_from_progress(module, rng.uniform(0, 1, (60, module.n)), rng.uniform(0, 1, (60, module.n))).points
        moved = points[20:, 1]
        centre = moved.mean(axis=1, keepdims=True)
        turn = Rotation.random(40, random_state=rng.integers(1 << 31)).as_matrix()
        points[20:, 1] = np.einsum("sij,skj->ski", turn, moved - centre) + centre + rng.normal(scale=0.05, size=(40, 1, 3))
        assert square_pair_margins(module, points)[0] == pytest.approx(_every_member_pair(module, points), abs=1e-12)


def _streamed_margins(module):
    """Margins of every configuration the predictor streams for the default sequence, per step."""
    timeline = DeploymentTimeline(module, STEPS, 2.0)
    stream = PredictionStream(timeline)
    margins = {}
    for index, step in enumerate(timeline.steps):
        release = timeline.release_of_step.get(index)
        if release is None:
            points = timeline.sample(0.0, index, *timeline.release_path(timeline.releases_done_before(index), None,
                                                                np.zeros(ARMS))).points
        else:
            points = np.concatenate([  # each arm at its own progress, as the stream allows
                stream.sample(0.0, index, StepProgress(*timeline.release_path(release, release, taus), 0.0, release,
                                                       taus)).points
                for taus in TAU.reshape(-1, ARMS)])
        assert wedge_violation(points) < 1e-9  # the mirror images are then never closer
        margins[step.id] = square_pair_margins(module, points)[0]
    return margins


def test_a_structure_that_cannot_lie_flat_is_refused():
    """The contiguous squares the project once shipped put neighbouring longerons on one line;
    every command refuses it the same way (test_cli.py)."""
    with pytest.raises(GeometryError, match=r"squares 1 and 2 overlap by 28\.7 mm when flat"):
        load_structure(CONTIGUOUS)


def test_the_flat_module_keeps_the_gap_less_both_flanges():
    flat = sequence_clearance(MODULE, SCHEME, samples_per_step=5)
    at_flat = flat.margin[-1]
    assert at_flat[flat.pairs.index((1, 2))] == pytest.approx(gap(MODULE, 0) - 2 * REACH, abs=1e-9)
    assert at_flat[flat.pairs.index((2, 3))] == pytest.approx(gap(MODULE, 1) - 2 * REACH, abs=1e-9)


def test_every_streamed_configuration_of_the_default_structure_is_clear():
    margins = _streamed_margins(MODULE)
    least = min(m.min() for m in margins.values())
    # Tightest where square 1 lies flat against square 2's folded wall, which stands half a fold
    # arc and the placement tolerance inside square 2's flat L2 edge: the gap less both flanges less those.
    assert least == pytest.approx(wall_margin(MODULE), abs=1e-9)
    assert least == pytest.approx(gap(MODULE) - 2 * REACH - HALF_ARC - PLACEMENT, abs=1e-5)  # 14.4 mm
    assert margins["release_set1"][-1, 0] == pytest.approx(least, abs=1e-6)


def test_with_the_fold_at_the_tip_the_end_of_release_1_is_the_flat_layout():
    """Why no structure that lies flat reproduces the paper's interference with its hairpin
    folds exactly at the L2 tips: square 1 then ends release 1 where it lies flat."""
    at_tip = with_set_fold(TIGHT, [2, 3], 1.0)
    clearance = sequence_clearance(at_tip, SCHEME, samples_per_step=33)
    assert clearance.step_pair_least(0)[0] == pytest.approx(gap(TIGHT) - 2 * REACH, abs=1e-9)


def test_the_tight_prototype_jams_in_release_1_where_square_1_meets_square_2s_wall():
    clearance = sequence_clearance(TIGHT, SCHEME, samples_per_step=65)
    assert clearance.step_pair_least(0)[0] == pytest.approx(wall_margin(TIGHT), abs=1e-9)
    assert clearance.step_pair_least(0)[0] == pytest.approx(-0.0056, abs=1e-4)
    at = contact_progress(TIGHT, SCHEME, 0)
    assert 0.8 < at < 0.95  # the last tenth of the strip's rotation is blocked
    margins, pairs = square_pair_margins(TIGHT, TIGHT_STATE(at))
    assert margins[pairs.index((1, 2))] == pytest.approx(0.0, abs=1e-6)
    assert contact_progress(TIGHT, SCHEME, 1) is None  # release 2 draws square 2 away from square 1
    assert [contact_progress(MODULE, SCHEME, j) for j in range(2)] == [None, None]


def TIGHT_STATE(progress):
    from deploy_ros.kinematics.module import module_state
    return module_state(TIGHT, SCHEME, 0, progress).points


def test_sequence_clearance_matches_the_streamed_path():
    clearance = sequence_clearance(MODULE, SCHEME, samples_per_step=33)
    streamed = _streamed_margins(MODULE)
    assert clearance.least == pytest.approx(min(m.min() for m in streamed.values()), abs=1e-6)
    assert clearance.step_least(0) == pytest.approx(streamed["release_set1"].min(), abs=1e-6)
