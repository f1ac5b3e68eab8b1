"""The mock plant's own truth: its timing, per-arm spread, sensor bias and geometry, apart from the
predictor's; a geometry that jams stops its release where it does and finishes with the next."""
import dataclasses
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from lifecycle_harness import bring_up, transition
from deploy_ros.dynamics.properties import PROPERTY_RANGES, PROTOTYPE, draw_properties
from deploy_ros.dynamics.levels import level_timing
from deploy_ros.kinematics.clearance import contact_progress, square_pair_margins
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.mock.structure import INCOMPLETE_PROGRESS, Plant, PlantSpec, StructureFaults, StructureSimulator
from deploy_ros.model.messages import DivergenceLevel
from deploy_ros.model.structure import ARMS, CHANNELS, DEPLOYED, SENSOR_BIAS_SPEC, ReleaseEnvelope
from deploy_ros.monitoring.alignment import ExpectedPoint
from deploy_ros.monitoring.monitor import DivergenceMonitor
from deploy_ros.prediction.envelope import EnvelopeModel
from deploy_ros.prediction.path import AdmissiblePaths
from deploy_ros.prediction.timeline import DeploymentTimeline, sample_from_progress
from deploy_ros.sequencing.sequence import load_sequence

MODULE, _ = load_structure()
JAMMING, _ = load_structure("config/plant_1p7m_jams_release1.yaml")
SEQUENCE = load_sequence("config/sequence_default.yaml")
TIMELINE = DeploymentTimeline(MODULE, SEQUENCE.steps, 2.0)
SCHEME = TIMELINE.scheme
SIZE = CHANNELS.index("deployed_size")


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
    """At the structure simulator's level (the reference in flight), along the shared path: the
    released squares' mean progress, 1 when the last latches."""
    nominal = level_timing(PlantSpec().dynamics_level, MODULE, SCHEME)
    nominal_latch = np.array([nominal.duration_s(j) for j in range(len(SCHEME))])
    latches = np.array([[timing.duration_s(j) for j in range(len(SCHEME))] for _, timing in library])
    assert all(timing.base.predictions[j].latched for _, timing in library for j in range(len(SCHEME)))
    for _, timing in library:
        squares = timing.base.progress(1, np.linspace(0, timing.duration_s(1), 50))
        assert np.allclose(timing.progress(1, np.linspace(0, timing.duration_s(1), 50)), squares.mean(axis=-1))
        assert timing.progress(1, timing.duration_s(1)) == 1.0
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


def jamming(timing="nominal", faults=None, bias=None):
    """A simulator of the jamming structure, arms alike, noise-free sensors (bias: none unless given)."""
    plant = PlantSpec(timing=timing, arm_spread=0.0, bias_fraction=0.0).draw(JAMMING, SCHEME, np.random.default_rng(2))
    if bias is not None:
        plant = dataclasses.replace(plant, bias=bias)
    return StructureSimulator(TIMELINE, SEQUENCE.actuator_sets, plant, noise_fold_deg=0.0, noise_size=0.0,
                              faults=faults)


def release(sim, set_id, at_s):
    for actuator in SEQUENCE.actuator_sets[set_id]:
        sim.on_released(actuator, at_s)


def least_clearance(sim, times) -> float:
    """The least clearance margin (m) between any two squares on any arm along the plant's motion."""
    return min(float(square_pair_margins(sim.plant.module, sim.true_sample(t, 1).points)[0].min()) for t in times)


@pytest.mark.parametrize("timing", ["nominal", "dynamics"])
def test_a_release_stops_where_the_plants_own_geometry_jams(timing):
    sim = jamming(timing)
    contact = contact_progress(JAMMING, SCHEME, 0)
    assert contact is not None and 0.8 < contact < 0.95 and contact_progress(MODULE, SCHEME, 0) is None
    assert sim.stops.tolist() == [contact, 1.0]
    release(sim, "set1", 0.0)
    times = np.linspace(0.0, 8.0, 81)
    _, full = sim.fold_progress(times)
    assert np.all(np.diff(full[:, :, 0], axis=0) >= 0) and np.all(full[:, :, 1:] == 0)
    assert full[:, :, 0].max() <= contact and full[-1, :, 0] == pytest.approx(contact, abs=1e-9)  # there, and stays
    assert np.all(sim.true_sample(8.0, 1).phases[:, 0] != DEPLOYED)
    assert least_clearance(sim, times) >= -1e-9  # up to square 2's wall, never into it


def test_a_jammed_release_completes_with_the_next_one_along_a_clear_path():
    sim = jamming()
    contact = sim.stops[0]
    release(sim, "set1", 0.0)
    release(sim, "set2", 3.0)
    times = np.linspace(0.0, 6.0, 121)
    _, full = sim.fold_progress(times)
    second = full[:, :, 1]  # squares 2 and 3 open on their own drive
    np.testing.assert_allclose(full[times >= 3.0, :, 0], contact + (1 - contact) * second[times >= 3.0])
    assert np.all(sim.true_sample(6.0, 2).phases == DEPLOYED)
    # The geometry lets square 1 finish beside square 2: the completion law follows square 2's wall
    # to within 3 um (flat at once, square 1 would sit 5.6 mm inside it until square 2 is 60 % open).
    assert least_clearance(sim, times) >= -3e-6


def test_the_fault_and_the_geometry_stop_a_release_the_same_way():
    fault = StructureFaults(inner_square_incomplete=True)
    model = StructureSimulator(TIMELINE, SEQUENCE.actuator_sets, Plant.as_predicted(TIMELINE), noise_fold_deg=0.0,
                               noise_size=0.0, faults=fault)
    jam = jamming(faults=dataclasses.replace(fault))
    times = np.linspace(0.0, 6.0, 121)
    for sim in (model, jam):
        release(sim, "set1", 0.0)
        release(sim, "set2", 3.0)
        _, full = sim.fold_progress(times)
        later = times >= 3.0
        assert full[~later, :, 0].max() == pytest.approx(INCOMPLETE_PROGRESS)  # the earlier stop holds
        freed = INCOMPLETE_PROGRESS + (1 - INCOMPLETE_PROGRESS) * full[later, :, 1]
        np.testing.assert_allclose(full[later, :, 0], freed)  # then with set 2, as the geometry's jam
    jam.faults.inner_square_incomplete = False  # the obstruction cleared: the geometry still stops it
    assert jam.fold_progress(2.9)[1][:, 0] == pytest.approx(jam.stops[0])


def test_measurements_come_from_the_plants_own_geometry():
    sim = jamming()
    star = sim.true_sample(0.0, 0)
    progress = sim.fold_progress(0.0)
    np.testing.assert_array_equal(star.points, sample_from_progress(JAMMING, 0.0, 0, *progress).points)
    difference = star.values - TIMELINE.sample(0.0, 0, *progress).values
    assert not np.delete(difference, [SIZE], axis=0).any() and not difference[SIZE][:, [0, 2]].any()
    assert 0 < -difference[SIZE, :, 1].max() <= 0.7 * SENSOR_BIAS_SPEC[SIZE]  # square 2 a little smaller


def test_the_monitor_passes_the_jamming_star_and_flags_square_1_where_it_stops():
    """In process: the flight side's monitor (the model's paths and prediction) on the jamming
    structure, its sensors at their noise spec and biased to the spec's edge where that adds to
    the geometry's difference, 12 s in the star (the default uncoil's length), then release 1."""
    bias = np.zeros((len(CHANNELS), ARMS, MODULE.n))
    bias[SIZE, :, 1] = -SENSOR_BIAS_SPEC[SIZE]
    sim = StructureSimulator(TIMELINE, SEQUENCE.actuator_sets, jamming(bias=bias).plant, seed=4)
    monitor = DivergenceMonitor(AdmissiblePaths(TIMELINE))
    released_at = 12.0
    envelope = EnvelopeModel(TIMELINE.timing, len(SCHEME)).envelope(0, np.full(ARMS, released_at))
    release(sim, "set1", released_at)
    verdicts = []
    for t in np.arange(1, 1000) * 0.02:
        step = int(t >= released_at)
        monitor.add_expected(ExpectedPoint(t, step, 0.0, envelope if step else ReleaseEnvelope.none()), now=t)
        monitor.add_measured(sim.sample(t, step), now=t)
        verdicts.append((t, monitor.verdict(t)))
    stopped_at = min(t for t, _ in verdicts if sim.fold_progress(t)[1][:, 0].min() >= sim.stops[0] - 1e-9)
    assert {v.level for t, v in verdicts if t < stopped_at} == {DivergenceLevel.OK}  # star, uncoil, release
    alarms = [(t, v) for t, v in verdicts if v.level in (DivergenceLevel.WARN, DivergenceLevel.FATAL)]
    assert alarms and alarms[-1][1].level == DivergenceLevel.FATAL
    flagged = {(c.arm, c.square) for _, v in alarms for c in v.channels if c.level != DivergenceLevel.OK}
    assert flagged == {(arm, 1) for arm in range(ARMS)}, flagged


NODE = [sys.executable, "-m", "deploy_ros.nodes.structure_simulator", "--ros-args"]
ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "test" / "data"


@pytest.mark.parametrize("value, reason", [("arm_spread:=0.6", "arm_spread = 0.6 must be within [0, 0.5)"),
                                           ("bias_fraction:=.nan", "bias_fraction = nan must be within [0, 1]"),
                                           (f"plant_structure_file:={DATA / 'contiguous_1p7m.yaml'}",
                                            f"plant_structure_file {DATA / 'contiguous_1p7m.yaml'}: squares 1 and 2 "
                                            "overlap by 28.7 mm when flat")])
def test_the_node_refuses_a_bad_plant_at_configure(spawn, ros_node, value, reason):
    node = spawn(NODE + ["-p", value], name="bad_plant")
    assert not transition(ros_node, "structure_simulator", "configure")
    node.wait_for_output(f"configure failed: .*{re.escape(reason)}", timeout=10)


def test_the_node_logs_the_plant_it_simulates(spawn, ros_node):
    jams = ROOT / "config" / "plant_1p7m_jams_release1.yaml"
    node = spawn(NODE + ["-p", "release_duration_s:=2.3", "-p", "bias_fraction:=0.2", "-p",
                         f"plant_structure_file:={jams}"], name="plant")
    bring_up(ros_node, "structure_simulator")
    line = node.wait_for_output(r"simulated structure \(nominal\): .*", timeout=30).group(0)
    assert "release 0: 2.2" in line or "release 0: 2.3" in line
    assert line.endswith(f"geometry {jams}; release 0 stops at 0.839 against it"), line


def test_the_documented_spread_of_dynamics_plants_is_the_measured_one():
    """docs/performance.md: 20 dynamics plants' latch times at the structure simulator's level."""
    library = PlantSpec(timing="dynamics").dynamics_library(MODULE, SCHEME, 20, seed=0)
    latches = np.array([[timing.duration_s(j) for j in range(len(SCHEME))] for _, timing in library])
    assert latches.min(axis=0) == pytest.approx([0.20, 0.40], abs=0.005)
    assert latches.max(axis=0) == pytest.approx([0.52, 0.94], abs=0.005)
