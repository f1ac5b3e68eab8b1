"""Predictor timeline and mock plant cores: nominal timing, faults, and agreement with each other."""
import numpy as np
import pytest

from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.kinematics.strip import GeometryError
from deploy_ros.mock.structure import Plant, StructureFaults, StructureSimulator
from deploy_ros.model.structure import CHANNELS, DEPLOYED, FOLDED, FULL
from deploy_ros.dynamics.levels import smoothstep
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.sequencing.sequence import load_sequence

MODULE, _ = load_structure()
SEQUENCE = load_sequence("config/sequence_default.yaml")
T = 2.0
SIZE = CHANNELS.index("deployed_size")


@pytest.fixture
def timeline():
    return DeploymentTimeline(MODULE, SEQUENCE.steps, T)


def released(sim, set_id, t, skip=()):
    for arm, actuator in enumerate(SEQUENCE.actuator_sets[set_id]):
        if arm not in skip:
            sim.on_released(actuator, t)


def test_nominal_profile_starts_and_latches_at_rest():
    u = np.array([0.0, 1e-6, 0.5, 1 - 1e-6, 1.0, 3.0])
    p = smoothstep(u)
    assert p[0] == 0 and p[2] == 0.5 and p[4] == 1 and p[5] == 1
    assert p[1] < 1e-11 and 1 - p[3] < 1e-11  # zero rate at both ends


def test_timeline_follows_the_sequence_steps(timeline):
    release1, release2 = 1, 2  # uncoil is step 0
    before = timeline.progress(release1, None)
    assert before.step_progress == 0 and np.all(before.full == 0)
    mid = timeline.progress(release1, T / 2)
    assert mid.step_progress == 0.5 and np.all(mid.full[:, 0] == 0.5) and np.all(mid.full[:, 1:] == 0)
    second = timeline.progress(release2, 10.0)
    assert second.step_progress == 1.0 and np.all(second.full == 1)
    done = timeline.progress(3, None, complete=True)
    flat = timeline.sample(0.0, 3, done.partial, done.full)
    assert np.allclose(flat.channel("deployed_size"), 1.0) and np.all(flat.phases == DEPLOYED)


def test_timeline_refuses_a_sequence_that_does_not_fit_the_module():
    steps = [s for s in SEQUENCE.steps if s.id != "release_set2"]
    with pytest.raises(GeometryError, match="never released"):
        DeploymentTimeline(MODULE, steps, T)
    with pytest.raises(GeometryError, match="release_duration_s"):
        DeploymentTimeline(MODULE, SEQUENCE.steps, float("nan"))


@pytest.mark.parametrize("timing", ["nominal-path", "one-dof"])
def test_noise_free_plant_matches_the_prediction(timeline, timing):
    timeline = timeline.with_timing(timing)
    sim = StructureSimulator(timeline, SEQUENCE.actuator_sets, Plant.as_predicted(timeline), noise_fold_deg=0.0, noise_size=0.0)
    released(sim, "set1", 10.0)
    for t in (10.0, 10.2, 10.7, 12.5):
        expected = timeline.progress(1, t - 10.0)
        want = timeline.sample(t, 1, expected.partial, expected.full)
        got = sim.sample(t, 1)
        assert np.max(abs(got.values - want.values)) < 1e-12
        assert np.max(abs(got.points - want.points)) < 1e-12


def test_noise_has_the_configured_spread(timeline):
    sim = StructureSimulator(timeline, SEQUENCE.actuator_sets, Plant.as_predicted(timeline),
                             noise_fold_deg=0.5, noise_size=0.01, seed=3)
    samples = np.array([sim.sample(float(i), 0).values for i in range(1, 400)])
    spread = samples.std(axis=0)
    assert spread[0].mean() == pytest.approx(0.5, rel=0.1)
    assert spread[SIZE].mean() == pytest.approx(0.01, rel=0.1)


def test_inner_square_incomplete_stalls_until_the_next_set_releases(timeline):
    sim = StructureSimulator(timeline, SEQUENCE.actuator_sets, Plant.as_predicted(timeline), noise_fold_deg=0, noise_size=0,
                             faults=StructureFaults(inner_square_incomplete=True))
    released(sim, "set1", 0.0)
    stalled = sim.true_sample(5.0, 1)
    assert np.all(stalled.phases[:, 0] == FULL)  # not latched
    assert np.all(stalled.channel("deployed_size")[:, 0] < 1.0 - 1e-3)
    assert np.allclose(sim.true_sample(5.5, 1).values, stalled.values)  # it stays there
    released(sim, "set2", 6.0)
    assert np.all(sim.true_sample(6.0 + T, 2).phases == DEPLOYED)


def test_lagging_arm_and_stuck_hairpin_affect_only_their_arm(timeline):
    sim = StructureSimulator(timeline, SEQUENCE.actuator_sets, Plant.as_predicted(timeline), noise_fold_deg=0, noise_size=0,
                             faults=StructureFaults(lagging_arm=2, lag_s=0.5, stuck_hairpin="set1_arm3"))
    released(sim, "set1", 0.0)
    size = sim.true_sample(1.0, 1).channel("deployed_size")[:, 0]
    assert size[0] == size[1] > size[2] > size[3]
    assert sim.true_sample(9.0, 1).phases[3, 0] == FOLDED


def test_dropout_gives_no_measurement_and_unknown_actuators_are_reported(timeline):
    sim = StructureSimulator(timeline, SEQUENCE.actuator_sets, Plant.as_predicted(timeline),
                             faults=StructureFaults(dropout=True))
    assert sim.sample(1.0, 0) is None
    assert not sim.on_released("set9_arm0", 1.0)
    sim.faults.dropout = False
    assert sim.sample(1.0, 0) is not None


def test_a_snagged_arm_stops_where_it_was_and_fold_progress_covers_a_time_series(timeline):
    sim = StructureSimulator(timeline, SEQUENCE.actuator_sets, Plant.as_predicted(timeline), noise_fold_deg=0, noise_size=0,
                             faults=StructureFaults(snag_arm=1, snag_at_s=0.8))
    released(sim, "set1", 0.0)
    released(sim, "set2", 3.0)
    times = np.array([0.5, 0.8, 2.5, 6.0])
    partial, full = sim.fold_progress(times)
    assert full.shape == (4, 4, MODULE.n)
    for t, partial_at_t, full_at_t in zip(times, partial, full):
        assert np.array_equal(sim.true_sample(t, 1).values, timeline.sample(t, 1, partial_at_t, full_at_t).values)
    snagged = float(smoothstep(0.8 / T))
    assert np.allclose(full[1:, 1, 0], snagged) and np.all(full[1:, 1, 1:] == 0)  # held through set 2
    assert np.all(full[-1, [0, 2, 3]] == 1)


def test_each_arm_runs_on_its_own_release_instant(timeline):
    elapsed = np.array([T / 2, T, np.nan, 0.0])  # arm 2 not released yet
    progress = timeline.progress(1, elapsed)
    assert progress.full[:, 0].tolist() == [0.5, 1.0, 0.0, 0.0]
    assert progress.step_progress == 0.0  # the step ends when every arm has reached its end
    assert timeline.progress(1, np.full(4, 3 * T)).step_progress == 1.0
