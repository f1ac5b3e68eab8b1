"""Non-penetration: the strips of neighbouring squares keep the flange width apart along every step."""
import numpy as np
import pytest

from deploy_ros.kinematics.clearance import (point_triangle_distance, segment_segment_distance,
                                             segment_triangle_distance, sequence_clearance,
                                             square_pair_distances, wedge_violation)
from deploy_ros.kinematics.structure_file import load_structure, structure_section
from deploy_ros.model.structure import ARMS
from deploy_ros.planning.placement import with_gap
from deploy_ros.prediction.timeline import DeploymentTimeline, StepProgress
from deploy_ros.prediction.stream import PredictionStream
from deploy_ros.sequencing.sequence import load_sequence

MODULE, SCHEME = load_structure("config/prototype_1p7m.yaml")
FLANGE = structure_section("config/prototype_1p7m.yaml")["planning"]["flange_width_m"]
STEPS = load_sequence("config/sequence_default.yaml").steps
TAU = np.linspace(0.0, 1.0, 32 * ARMS)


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
        margins[step.id] = square_pair_distances(points)[0] - FLANGE
    return margins


def test_contiguous_squares_touch_only_where_their_edges_coincide():
    margins = _streamed_margins(MODULE)
    assert margins["uncoil"].min() > 0.04  # the star: 48.6 mm between neighbours
    release1 = margins["release_set1"]
    # Square 1 reaches square 2's folded wall half way through its release and stays on it.
    crossing = TAU[np.argmax(release1[:, 0] < 0)]
    assert 0.45 < crossing < 0.6 and release1[-1, 0] == pytest.approx(-FLANGE)
    assert release1[:, 1:].min() > 0.04  # squares 2 and 3 held apart
    assert margins["tension"][0] == pytest.approx([-FLANGE, 0.2 - FLANGE, -FLANGE])  # flat: shared edges


def test_a_gap_of_two_flange_widths_keeps_every_streamed_configuration_clear():
    margins = _streamed_margins(with_gap(MODULE, 2 * FLANGE))
    least = min(m.min() for m in margins.values())
    assert least == pytest.approx(FLANGE, abs=1e-9)  # gap less flange width, at the flat latch


def test_sequence_clearance_matches_the_streamed_path():
    wide = with_gap(MODULE, 2 * FLANGE)
    clearance = sequence_clearance(wide, SCHEME, FLANGE, samples_per_step=33)
    assert clearance.least == pytest.approx(FLANGE, abs=1e-9)
    assert clearance.step_least(0) == pytest.approx(FLANGE, abs=1e-9)  # square 1 flat next to folded square 2
