"""The monitor evaluation: its batch computation agrees with DivergenceMonitor sample by sample,
faults depart from the healthy plant at their onset, the plant classes lie inside the envelope,
and a handful of runs give the stable JSON keys with sane values."""
import json

import numpy as np
import pytest

from deploy_ros.model.messages import DivergenceLevel
from deploy_ros.model.structure import ARMS, StructureSample
from deploy_ros.monitoring.alignment import ExpectedPoint
from deploy_ros.monitoring.monitor import DivergenceMonitor
from deploy_ros.prediction.envelope import EnvelopeModel
from deploy_ros.studies.monitor_evaluation import (
    FAULTS, PLANT_CLASSES, Deployment, Setting, _judge_step, draw_run, evaluate, fault_case, learned_envelopes,
    run_generator, simulate_step, sweep_settings, true_progress)

DEPLOYMENT = Deployment()
SEED = 11
DEFAULT = Setting("default")


def runs_of(class_name, count, fault):
    index = list(PLANT_CLASSES).index(class_name)
    runs = [draw_run(DEPLOYMENT, PLANT_CLASSES[class_name], index, SEED, run) for run in range(count)]
    cases = [fault_case(fault, DEPLOYMENT, run, run_generator(SEED, index, k, "fault")) for k, run in enumerate(runs)]
    return runs, cases


@pytest.mark.parametrize("fault", [None, "stuck_hairpin", "snag", "geometry_jam"])
def test_batch_evaluation_agrees_with_the_divergence_monitor(fault):
    runs, cases = runs_of("nominal x0.5-2", 3, fault)
    row = 0
    members = [k for k, case in enumerate(cases) if fault is None or case.row == row] or [0]
    runs, cases = [runs[k] for k in members], [cases[k] for k in members]
    batch = _judge_step(DEPLOYMENT, [DEFAULT], simulate_step(DEPLOYMENT, [DEFAULT], runs, cases, row, "nominal-path",
                                                              np.random.default_rng(5)))["default"][0]
    step = simulate_step(DEPLOYMENT, [DEFAULT], runs, cases, row, "nominal-path", np.random.default_rng(5))
    monitors = [DivergenceMonitor(DEPLOYMENT.paths) for _ in runs]
    envelopes = [EnvelopeModel(DEPLOYMENT.predictors["nominal-path"], 2).envelope(row, run.release_s[row]) for run in runs]
    first = np.full(len(runs), np.nan)
    for k, now in enumerate(step.t):
        measured = step.measured(k)
        for index, monitor in enumerate(monitors):
            released = np.where(now >= step.release_s[index], step.release_s[index], np.nan)
            envelope = type(envelopes[index])(released, *[getattr(envelopes[index], name) for name in (
                "latest_start_s", "earliest_latch_s", "predicted_latch_s", "latest_latch_s")])
            assert monitor.add_expected(ExpectedPoint(now, step.step_index, 0.5, envelope), now=now) is None
            sample = StructureSample(now, step.step_index, measured[index], np.zeros((ARMS, 3), dtype=np.uint8))
            assert monitor.add_measured(sample, now=now) is None
            if np.isnan(first[index]) and now >= step.onsets[index] \
                    and monitor.verdict(now).level in (DivergenceLevel.WARN, DivergenceLevel.FATAL):
                first[index] = now - step.onsets[index]
    np.testing.assert_array_equal(np.isnan(batch), np.isnan(first))
    np.testing.assert_allclose(batch[np.isfinite(batch)], first[np.isfinite(first)], atol=1e-9)
    if fault is not None:
        assert np.isfinite(first).all()


def test_fault_onsets_are_where_the_plant_departs_from_healthy():
    runs, healthy = runs_of("nominal x0.5-2", 1, None)
    t = np.arange(-0.5, 6.0, 0.01)
    for fault in ("stuck_hairpin", "inner_square_incomplete", "lagging_arm", "coil_jam", "snag", "geometry_jam"):
        _, (case,) = runs_of("nominal x0.5-2", 1, fault)
        departed = np.abs(true_progress(runs[0], case, case.row, t)
                          - true_progress(runs[0], healthy[0], case.row, t)).max(axis=1) > 1e-9
        assert not departed[t <= case.onset_s].any(), fault
        assert departed[t > case.onset_s + 0.05].any(), fault


@pytest.mark.parametrize("class_name", list(PLANT_CLASSES))
def test_every_plant_class_latches_before_the_envelope_says_it_must(class_name):
    runs, _ = runs_of(class_name, 20, None)
    predictor = PLANT_CLASSES[class_name].predictor_level
    for row in range(len(DEPLOYMENT.release_steps)):
        _, _, latest_latch = learned_envelopes(DEPLOYMENT, DEFAULT, runs, predictor, row)
        latest_plant = np.array([np.max(run.latch_s[row]) for run in runs])
        assert (latest_plant < latest_latch).all(), (row, latest_plant.max(), latest_latch.min())
    scale = np.array([run.plant.timing.arm_scale for run in runs])
    assert scale.min() >= 0.95 and scale.max() <= 1.05 and scale.std() > 0.01  # each arm within 5 % of its set


def test_evaluation_of_a_few_runs_has_the_stable_keys_and_sane_values():
    settings = sweep_settings()[:2]
    classes = ["nominal x2", "dynamics plant, nominal-path predictor"]
    result = json.loads(json.dumps(evaluate(settings, runs=1, seed=SEED, workers=1, classes=classes)))
    assert {"detectors", "default", "plant_classes", "runs", "seed"} <= set(result)
    assert [entry["name"] for entry in result["detectors"]] == [setting.name for setting in settings]
    assert result["default"] == result["detectors"][0] and list(result["plant_classes"]) == classes
    for entry in result["detectors"] + [per[name] for per in result["plant_classes"].values() for name in per]:
        assert {"false_alarm_rate", "false_alarms", "faults"} <= set(entry) and entry["false_alarm_rate"] >= 0
        assert set(entry["faults"]) == set(FAULTS)
        for figures in entry["faults"].values():
            assert set(figures) == {"detected_fraction", "latency_median_s", "latency_p95_s"}
            assert 0 <= figures["detected_fraction"] <= 1
            if figures["detected_fraction"]:
                assert 0 < figures["latency_median_s"] <= figures["latency_p95_s"] < 5.0
    default = result["default"]
    assert default["false_alarms"] == 0
    assert all(figures["detected_fraction"] == 1 and figures["latency_median_s"] < 0.6
               for figures in default["faults"].values())


def test_evaluation_refuses_bad_settings():
    with pytest.raises(ValueError, match="distinct names"):
        evaluate([Setting("a"), Setting("a")], runs=1)
    with pytest.raises(ValueError, match="plant classes"):
        evaluate([DEFAULT], runs=1, classes=["rigid"])


def test_the_jamming_structure_is_measured_on_its_own_geometry():
    runs, jammed = runs_of("nominal x1", 2, "geometry_jam")
    _, healthy = runs_of("nominal x1", 2, None)
    steps = [simulate_step(DEPLOYMENT, [DEFAULT], runs, cases, 0, "nominal-path", np.random.default_rng(5))
             for cases in (jammed, healthy)]
    star = [step.measured(0) for step in steps]  # before the release: the same bias and noise draws
    geometry = DEPLOYMENT.jamming_paths.step(1).values[0] - DEPLOYMENT.paths.step(1).values[0]
    np.testing.assert_allclose(star[0] - star[1], np.broadcast_to(geometry[None, :, None, :], star[0].shape),
                               atol=1e-12)
    assert abs(geometry[-1, 1]) > 1e-3 and not geometry[:, [0, 2]].any()  # square 2's size only
    assert all(case.stall_progress == DEPLOYMENT.jamming_stops[0] < 1 for case in jammed)
    with pytest.raises(ValueError, match="apart"):
        simulate_step(DEPLOYMENT, [DEFAULT], runs, [jammed[0], healthy[1]], 0, "nominal-path", np.random.default_rng(5))
