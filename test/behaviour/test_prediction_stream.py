"""The predictor's stream path: release tables against the exact model, held configurations exact."""
from dataclasses import replace

import numpy as np
import pytest

from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.prediction.stream import PredictionStream, ReleaseTable
from deploy_ros.sequencing.sequence import load_sequence

MODULE, _ = load_structure()
SEQUENCE = load_sequence("config/sequence_default.yaml")
TIMELINE = DeploymentTimeline(MODULE, SEQUENCE.steps, 2.0)
STREAM = PredictionStream(TIMELINE)


def assert_matches_exact(stream, timeline, step_index, progress, points_m, values):
    got = stream.sample(12.5, step_index, progress)
    exact = timeline.sample(12.5, step_index, progress.partial, progress.full)
    assert got.stamp_s == 12.5 and got.step_index == step_index
    np.testing.assert_array_equal(got.phases, exact.phases)
    assert np.abs(got.points - exact.points).max() <= points_m
    assert np.abs(got.values - exact.values).max() <= values


@pytest.mark.parametrize("step_index", sorted(TIMELINE.release_of_step))
def test_a_release_sampled_from_its_table_is_the_exact_model_to_1e_10_m(step_index):
    rng = np.random.default_rng(step_index)
    for _ in range(200):  # arms released at different instants, before, during and after the snap
        progress = TIMELINE.progress(step_index, rng.uniform(-0.2, 2.2, 4))
        assert_matches_exact(STREAM, TIMELINE, step_index, progress, 1e-10, 1e-8)


def test_phases_switch_exactly_at_release_and_latch():
    step = min(TIMELINE.release_of_step)
    edges = TIMELINE.progress(step, np.array([np.nan, 0.0, 1e-9, 10.0]))  # not released, at release, moving, latched
    assert_matches_exact(STREAM, TIMELINE, step, edges, 1e-10, 1e-8)
    phases = STREAM.sample(0.0, step, edges).phases
    assert (phases[0] == phases[1]).all() and (phases[1] != phases[2]).any() and (phases[2] != phases[3]).any()


def test_held_configurations_are_exact_and_reused():
    for step_index in range(len(TIMELINE.steps)):
        if step_index not in TIMELINE.release_of_step:
            progress = TIMELINE.progress(step_index, None)
            assert_matches_exact(STREAM, TIMELINE, step_index, progress, 0.0, 0.0)
            assert STREAM.sample(1.0, step_index, progress).points is STREAM.sample(2.0, step_index, progress).points
    done = TIMELINE.progress(len(TIMELINE.steps) - 1, None, complete=True)
    assert_matches_exact(STREAM, TIMELINE, len(TIMELINE.steps) - 1, done, 0.0, 0.0)


@pytest.mark.parametrize("level", ["one-dof", "reference"])
def test_tables_follow_another_geometry_and_timing(level):
    """The reference moves squares 2 and 3 each at its own progress: the tables add each one's
    change to the release's start, which is the exact model."""
    moved = replace(MODULE, squares=tuple(replace(sq, d_outer=0.8 * sq.d_outer) for sq in MODULE.squares))
    timeline = DeploymentTimeline(moved, SEQUENCE.steps, 2.0).with_timing(level)
    stream = PredictionStream(timeline, entries=129)
    step = max(timeline.release_of_step)
    for elapsed in (0.05, 0.2, 0.3, 0.45, 0.6):
        progress = timeline.progress(step, elapsed + np.array([0.0, 0.01, 0.02, 0.03]))
        assert_matches_exact(stream, timeline, step, progress, 1e-8, 1e-6)


def test_a_table_needs_a_grid():
    with pytest.raises(ValueError, match="at least 4 entries"):
        ReleaseTable.build(TIMELINE, 0, entries=3)


def test_timeline_follows_a_level_s_timing_when_chosen():
    steps = SEQUENCE.steps
    timeline = DeploymentTimeline(MODULE, steps, 2.0, timing="one-dof")
    first = timeline.timing.predictions[0].history
    latch = first.time_to_latch_s
    mid = timeline.progress(1, latch / 2)  # sequence step 1 is the first release
    assert np.all(mid.full[:, 0] == pytest.approx(float(first.progress(latch / 2)))) and np.all(mid.full[:, 1:] == 0)
    assert mid.step_progress == pytest.approx(0.5)
    latched = timeline.progress(1, latch + 1e-3)
    assert np.all(latched.full[:, 0] == 1.0) and latched.step_progress == 1.0
    nominal = DeploymentTimeline(MODULE, steps, 2.0)
    assert nominal.progress(1, 1.0).full[0, 0] == 0.5  # smoothstep(1 s / 2 s), the nominal-path default
    assert nominal.with_timing("one-dof").progress(1, latch / 2).full[0, 0] == mid.full[0, 0]
    # The reference gives squares 2 and 3 their own progress: the middle one leads.
    reference = DeploymentTimeline(MODULE, steps, 2.0, timing="reference")
    second = reference.progress(2, 0.3)
    assert second.tau.shape == (4, 2) and np.all(second.full[:, 1] > second.full[:, 2]) and np.all(second.full[:, 0] == 1)
    with pytest.raises(ValueError, match="unknown level 'fast'"):
        DeploymentTimeline(MODULE, steps, 2.0, timing="fast")
