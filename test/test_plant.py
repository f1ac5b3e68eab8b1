"""The mock plant's own truth: its timing, per-arm spread and sensor bias, apart from the predictor's."""
import re
import sys

import numpy as np
import pytest

from lifecycle_harness import bring_up, transition
from deploy_ros.dynamics.properties import PROPERTY_RANGES, PROTOTYPE, draw_properties
from deploy_ros.dynamics.timing import dynamics_timing
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.mock.structure import PlantSpec, StructureSimulator
from deploy_ros.model.structure import ARMS, CHANNELS, SENSOR_BIAS_SPEC
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.sequencing.sequence import load_sequence

MODULE, _ = load_structure()
SEQUENCE = load_sequence("config/sequence_default.yaml")
TIMELINE = DeploymentTimeline(MODULE, SEQUENCE.steps, 2.0)
SCHEME = TIMELINE.scheme


@pytest.fixture(scope="module")
def library():
    """Three dynamics plants' drawn properties and timing, integrated once for these tests."""
    return PlantSpec(timing="dynamics").dynamics_library(MODULE, SCHEME, 3, seed=5)


def draw(spec=PlantSpec(), seed=0, **kwargs):
    return spec.draw(MODULE, SCHEME, np.random.default_rng(seed), **kwargs)


def durations(plant):
    return np.array([[plant.timing.duration_s(j, arm) for arm in range(ARMS)] for j in range(len(SCHEME))])


def simulator(plant, set_id="set1", at_s=0.0):
    sim = StructureSimulator(TIMELINE, SEQUENCE.actuator_sets, plant, noise_fold_deg=0.0, noise_size=0.0)
    for actuator in SEQUENCE.actuator_sets[set_id]:
        sim.on_released(actuator, at_s)
    return sim


def test_a_slower_plant_latches_after_the_timeline_predicts():
    sim = simulator(draw(PlantSpec(release_duration_s=2.3, arm_spread=0.0, bias_fraction=0.0)))
    predicted = TIMELINE.progress(1, 2.0).full[:, 0]
    _, full = sim.fold_progress(np.array([2.0, 2.3]))
    assert np.all(predicted == 1.0)
    assert np.all(full[0, :, 0] < 0.99) and np.all(full[1, :, 0] == 1.0)
    assert sim.true_sample(2.0, 1).values[CHANNELS.index("deployed_size"), :, 0].max() < 1.0


def test_each_arm_takes_its_own_duration_within_the_spread():
    spread = 0.05
    drawn = np.array([durations(draw(PlantSpec(arm_spread=spread), seed)) for seed in range(50)])
    factor = drawn / 2.0
    assert np.all(abs(factor - 1) <= spread)
    assert abs(factor - 1).max() > 0.9 * spread  # the whole range is used
    assert all(len(np.unique(row)) == ARMS for row in drawn.reshape(-1, ARMS))  # arms differ
    assert np.all(durations(draw(PlantSpec(arm_spread=0.0))) == 2.0)


@pytest.mark.parametrize("timing", ["nominal", "dynamics"])
def test_progress_rises_from_zero_at_release_to_one_at_each_arms_own_latch(timing, library):
    plant = draw(PlantSpec(timing=timing, arm_spread=0.1), library=library)
    elapsed = np.linspace(-0.5, 4.0, 901)
    for j in range(len(SCHEME)):
        latch = durations(plant)[j]
        runs = np.stack([elapsed[:, None] + shift for shift in (0.0, 0.01)], axis=1)  # (time, runs, arms)
        progress = plant.timing.progress(j, np.broadcast_to(runs, runs.shape[:2] + (ARMS,)))
        assert progress.shape == (len(elapsed), 2, ARMS)
        assert np.all(np.diff(progress, axis=0) >= 0)  # monotonic in time, per arm
        assert np.all(progress[elapsed <= 0, 0] == 0)
        done = elapsed[:, None] >= latch
        assert np.all(progress[:, 0][done] == 1) and np.all(progress[:, 0][~done] < 1)
        for arm in range(ARMS):  # vectorised over arms = one arm at a time
            one = plant.timing.progress(j, np.stack([elapsed] * ARMS, -1))[:, arm]
            assert np.array_equal(one, plant.timing.base.progress(j, elapsed / plant.timing.arm_scale[j, arm]))


def test_sensor_bias_is_constant_within_spec_and_differs_per_channel_element():
    plant = draw(PlantSpec(bias_fraction=0.5))
    assert plant.bias.shape == (len(CHANNELS), ARMS, MODULE.n)
    assert np.all(abs(plant.bias) <= 0.5 * SENSOR_BIAS_SPEC[:, None, None])
    assert abs(plant.bias / SENSOR_BIAS_SPEC[:, None, None]).max() > 0.3
    assert len(np.unique(plant.bias)) == plant.bias.size
    sim = simulator(plant)
    for t in (0.0, 0.7, 5.0):  # noise-free sensors report truth + the same bias all run
        assert np.allclose(sim.sample(t, 1).values - sim.true_sample(t, 1).values, plant.bias)
    assert not np.any(draw(PlantSpec(bias_fraction=0.0)).bias)
    with pytest.raises(ValueError):
        plant.bias[0, 0, 0] = 1.0


def test_a_seed_draws_the_same_plant():
    first, again, other = draw(seed=4), draw(seed=4), draw(seed=5)
    assert np.array_equal(first.timing.arm_scale, again.timing.arm_scale) and np.array_equal(first.bias, again.bias)
    assert not np.array_equal(first.timing.arm_scale, other.timing.arm_scale)
    assert not np.array_equal(first.bias, other.bias)
    assert draw_properties(np.random.default_rng(1)) == draw_properties(np.random.default_rng(1))


def test_drawn_properties_lie_within_their_ranges_and_keep_the_others():
    for seed in range(20):
        properties = draw_properties(np.random.default_rng(seed))
        for name, (low, high) in PROPERTY_RANGES.items():
            assert low <= getattr(properties, name) <= high, name
        assert properties.batten_thickness_m == PROTOTYPE.batten_thickness_m


def test_dynamics_plants_latch_apart_from_the_nominal_properties_dynamics(library):
    nominal = dynamics_timing(MODULE, SCHEME)
    nominal_latch = np.array([nominal.duration_s(j) for j in range(len(SCHEME))])
    latches = np.array([[timing.duration_s(j) for j in range(len(SCHEME))] for _, timing in library])
    assert all(timing.histories[j].latched for _, timing in library for j in range(len(SCHEME)))
    assert np.all(abs(latches / nominal_latch - 1) > 1e-3)
    assert len({properties for properties, _ in library}) == len(library)
    plant = draw(PlantSpec(timing="dynamics", arm_spread=0.0), library=library)
    assert any(plant.timing.base is timing and plant.properties == properties for properties, timing in library)
    assert "laminate_thickness_m" in plant.describe()


@pytest.mark.parametrize("field, value", [("arm_spread", -0.01), ("arm_spread", 0.5), ("arm_spread", float("nan")),
                                          ("bias_fraction", -0.1), ("bias_fraction", 1.1),
                                          ("bias_fraction", float("nan")), ("release_duration_s", 0.0),
                                          ("timing", "fast")])
def test_a_spec_out_of_range_is_refused(field, value):
    with pytest.raises(ValueError, match=field):
        PlantSpec(**{field: value})


def test_a_plant_drawn_for_another_module_is_refused():
    three_releases = DeploymentTimeline(MODULE, SEQUENCE.steps, 2.0).scheme * 2
    plant = PlantSpec().draw(MODULE, three_releases, np.random.default_rng())
    with pytest.raises(ValueError, match="does not fit"):
        StructureSimulator(TIMELINE, SEQUENCE.actuator_sets, plant)


NODE = [sys.executable, "-m", "deploy_ros.nodes.structure_simulator", "--ros-args"]


@pytest.mark.parametrize("value, reason", [("arm_spread:=0.6", "arm_spread = 0.6 must be within [0, 0.5)"),
                                           ("bias_fraction:=.nan", "bias_fraction = nan must be within [0, 1]")])
def test_the_node_refuses_a_bad_plant_at_configure(spawn, ros_node, value, reason):
    node = spawn(NODE + ["-p", value], name="bad_plant")
    assert not transition(ros_node, "structure_simulator", "configure")
    node.wait_for_output(f"configure failed: .*{re.escape(reason)}", timeout=10)


def test_the_node_logs_the_plant_it_simulates(spawn, ros_node):
    node = spawn(NODE + ["-p", "release_duration_s:=2.3", "-p", "bias_fraction:=0.2"], name="plant")
    bring_up(ros_node, "structure_simulator")
    line = node.wait_for_output(r"simulated structure \(nominal\): .*", timeout=30).group(0)
    assert "release 0: 2.2" in line or "release 0: 2.3" in line
