"""Monitor core: the stream in effect, projection on the admissible path, shape detectors, the
progress tests (symmetry, stall, envelope) on structures that differ from the prediction, STALE,
settling, validation."""
import math
from dataclasses import replace

import numpy as np
import pytest

from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, load_structure
from deploy_ros.model.messages import DivergenceLevel, DivergenceReport
from deploy_ros.model.structure import ARMS, CHANNELS, LATCHED_PROGRESS, ReleaseEnvelope, StructureSample
from deploy_ros.monitoring.alignment import ExpectedHistory, ExpectedPoint
from deploy_ros.monitoring.detectors import DetectorOutput, ThresholdLimits
from deploy_ros.monitoring.diagnostics import DiagnosticLevel, diagnostic_statuses
from deploy_ros.monitoring.monitor import DivergenceMonitor, MonitorConfig, MonitorVerdict
from deploy_ros.monitoring.progress import ProgressLimits
from deploy_ros.prediction.envelope import EnvelopeModel
from deploy_ros.prediction.path import AdmissiblePaths
from deploy_ros.dynamics.levels import smoothstep
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated
from monitoring_harness import PATHS, SET1, TIMELINE, UNCOIL

OK, WARN, FATAL, STALE = DivergenceLevel.OK, DivergenceLevel.WARN, DivergenceLevel.FATAL, DivergenceLevel.STALE
SQUARES = TIMELINE.module.n
PERIOD = 0.02
OUTER = CHANNELS.index("outer_fold_deg")
ROTATION = CHANNELS.index("strip_rotation_deg")
THRESHOLD_ONLY = MonitorConfig(detectors=("threshold",), stale_timeout_s=0.5)
"""Shape judged by the threshold detector alone, STALE after 0.5 s: what these tests pin down."""


class Scene:
    """The predictor's stream and a measured structure through one step, sampled every PERIOD
    (measurements 0.01 s behind the stream): in a release, arm a's progress is
    smoothstep((t - release[a]) / duration[a]) with the timeline's 2 s prediction and envelope."""

    def __init__(self, monitor=None, step=SET1, duration=(2.0,) * ARMS, release=(0.0,) * ARMS, start=-0.5):
        self.monitor = monitor or DivergenceMonitor(PATHS, THRESHOLD_ONLY)
        self.step_index = step
        self.duration, self.release = np.array(duration, dtype=float), np.array(release, dtype=float)
        self.envelopes = EnvelopeModel(TIMELINE.timing, len(TIMELINE.scheme))
        self.stop_at = np.full(ARMS, math.inf)
        self.t = start
        self._stream(self.t)

    def tau(self, t):
        moving = np.maximum(np.minimum(t, self.stop_at) - self.release, 0.0)
        return smoothstep(moving / self.duration)

    def values(self, t):
        return PATHS.step(self.step_index).at(self.tau(t))

    def _stream(self, t):
        release = TIMELINE.release_of_step.get(self.step_index)
        stamps = np.where(t >= self.release, self.release, np.nan)
        point = ExpectedPoint(t, self.step_index, 0.5, self.envelopes.envelope(release, stamps))
        assert self.monitor.add_expected(point, now=t) is None

    def step(self, error=0.0, measure=True):
        self.t += PERIOD
        self._stream(self.t)
        if measure:
            stamp = self.t - 0.01
            sample = StructureSample(stamp, self.step_index, self.values(stamp) + error,
                                     np.zeros((ARMS, SQUARES), dtype=np.uint8))
            assert self.monitor.add_measured(sample, now=self.t) is None
        return self.monitor.verdict(self.t)

    def run_until(self, t_end, **kwargs):
        verdicts = []
        while self.t < t_end:
            verdicts.append(self.step(**kwargs))
        return verdicts


def off_path(channel, degrees, arm=2, square=0):
    error = np.zeros((len(CHANNELS), ARMS, SQUARES))
    error[channel, arm, square] = degrees
    return error


def worst_levels(verdicts):
    return {verdict.level for verdict in verdicts}


def test_the_point_in_effect_is_the_newest_at_or_before_a_stamp_within_tolerance():
    history = ExpectedHistory(history_s=0.5, tolerance_s=0.05)
    for k, t in enumerate(np.arange(0.0, 2.0 + 1e-9, 0.1)):
        history.add(ExpectedPoint(t, k, 0.0, ReleaseEnvelope.none()))
    assert history.at(1.55).step_index == 15 and history.at(2.04).step_index == 20
    assert history.at(2.06) is None and history.at(1.4) is None  # too new, and no longer kept


def test_projection_reads_progress_off_the_configuration_and_leaves_only_what_is_off_the_path():
    path = PATHS.step(SET1)
    tau = np.array([0.0, 0.3, 0.77, 1.0])
    values = path.at(tau)
    found, residual, _ = path.project(values, MonitorConfig().scale)
    np.testing.assert_allclose(found, tau, atol=2e-4)
    assert np.abs(residual).max() < 0.05
    _, residual, _ = path.project(values + off_path(OUTER, 8.0, arm=1), MonitorConfig().scale)
    assert residual[OUTER, 1, 0] > 4.0 and np.abs(residual[:, [0, 2, 3]]).max() < 0.05
    held, residual, _ = PATHS.step(UNCOIL).project(PATHS.step(UNCOIL).values[0][:, None, :].repeat(ARMS, 1),
                                                   MonitorConfig().scale)
    assert np.isnan(held).all() and not residual.any()


@pytest.mark.parametrize("durations", [(1.0,) * 4, (2.0,) * 4, (3.9,) * 4, (1.9, 2.0, 2.1, 2.05)],
                         ids=["2x fast", "as predicted", "2x slow", "arms differ 5 %"])
def test_a_healthy_release_is_never_an_alarm_however_far_its_timing_is_from_the_prediction(durations):
    scene = Scene(DivergenceMonitor(PATHS), duration=durations, release=(0.0, 0.01, -0.015, 0.02))
    verdicts = scene.run_until(max(durations) + 1.0)
    assert worst_levels(verdicts) == {OK}
    assert verdicts[-1].step_settled and not verdicts[len(verdicts) // 4].step_settled
    assert min(verdicts[-1].fold_progress) >= LATCHED_PROGRESS


def test_an_early_latch_is_reported_not_judged():
    scene = Scene(duration=(0.4,) * ARMS)
    verdicts = scene.run_until(1.0)
    assert worst_levels(verdicts) == {OK}
    assert "arm 0 latched early" in verdicts[-1].notes and verdicts[-1].step_settled


def test_settled_only_once_every_arm_is_seen_latched():
    scene = Scene(DivergenceMonitor(PATHS, replace(THRESHOLD_ONLY, settle_samples=5)), duration=(1.0, 1.0, 1.0, 1.6))
    settled_from = next(v.stamp_s for v in scene.run_until(2.0) if v.step_settled)
    latched_from = 1.6 * (0.5 - math.sin(math.asin(1 - 2 * LATCHED_PROGRESS) / 3))  # slowest arm at LATCHED
    assert latched_from + 4 * PERIOD <= settled_from <= latched_from + 7 * PERIOD  # the 5th sample latched


def test_a_stuck_arm_is_caught_by_symmetry_then_by_the_envelope():
    scene = Scene()
    scene.duration[3] = math.inf  # released, never moves
    verdicts = scene.run_until(1.0)
    first = next(v for v in verdicts if v.level != OK)
    assert first.level == WARN and first.stamp_s < 0.45
    tests = {(r.detector, r.arm, r.channel, r.square) for r in verdicts[-1].channels}
    assert ("symmetry", 3, "fold_progress", 1) in tests and ("late_start", 3, "fold_progress", 1) in tests
    assert verdicts[-1].level == FATAL and "arm 3" in verdicts[-1].summary


def test_a_lagging_arm_is_caught_by_symmetry_on_a_slow_structure():
    scene = Scene(duration=(3.0,) * ARMS, release=(0.0, 0.0, 0.25, 0.0))
    levels = [v.level for v in scene.run_until(1.5)]
    assert WARN in levels
    assert {r.detector for r in scene.monitor.verdict(scene.t).channels} <= {"symmetry"}


def test_a_gap_in_the_measurements_is_not_taken_for_a_lag_and_a_lag_across_it_still_is():
    # Hairpins out 40-50 ms apart, as acknowledged over DDS; no sample for 0.4 s (a loaded sensor
    # process, short of STALE) while arms 0-2 cross a progress level that arm 3 crosses in the gap.
    def with_gap(scene):
        return scene.run_until(0.3) + [scene.step(measure=False) for _ in range(20)] + scene.run_until(2.5)
    assert worst_levels(with_gap(Scene(release=(0.0, 0.04, 0.09, 0.13)))) == {OK}
    late = Scene(release=(0.0, 0.04, 0.09, 0.5))  # arm 3 out in the gap, 0.45 s after the others
    alarms = [verdict for verdict in with_gap(late) if verdict.level != OK]
    assert alarms[-1].level == FATAL and {(r.detector, r.arm) for v in alarms for r in v.channels} == {("symmetry", 3)}


def test_a_prediction_of_another_step_than_the_sequencers_is_not_judged_against():
    # The predictor heard the sequencer late: it still streams set 1 latched while set 2 moves.
    latched = EnvelopeModel(TIMELINE.timing, len(TIMELINE.scheme)).envelope(0, np.zeros(ARMS))

    def run(sequence_step):
        monitor = DivergenceMonitor(PATHS, THRESHOLD_ONLY)
        levels = []
        for k in range(40):
            t = 3.0 + k * PERIOD
            assert monitor.add_expected(ExpectedPoint(t, SET1, 1.0, latched), now=t) is None
            moving = PATHS.step(SET1 + 1).at(np.full(ARMS, min(1.0, k / 30)))
            sample = StructureSample(t, SET1 + 1, moving, np.zeros((ARMS, SQUARES), dtype=np.uint8))
            assert monitor.add_measured(sample, now=t + 0.01, sequence_step=sequence_step) is None
            levels.append(monitor.verdict(t + 0.01).level)
        return levels, monitor.stats
    levels, _ = run(None)
    assert FATAL in levels  # judged against set 1's path, set 2's motion is a divergence
    levels, stats = run(SET1 + 1)
    assert set(levels) == {STALE} and stats.judged == 0 and stats.unaligned == 40  # no judgement of it


def test_progress_that_stops_short_of_the_latch_is_a_stall_on_every_arm():
    scene = Scene()
    scene.stop_at[:] = 1.0  # all arms stop at 50 %: a jammed coil
    verdicts = scene.run_until(1.9)
    alarms = [v for v in verdicts if v.level != OK]
    assert alarms and 1.25 <= alarms[0].stamp_s <= 1.45
    assert {(r.detector, r.arm) for r in verdicts[-1].channels} == {("stall", arm) for arm in range(ARMS)}
    assert verdicts[-1].level == FATAL


def test_a_release_slower_than_the_envelope_is_late():
    scene = Scene(duration=(9.0,) * ARMS)
    verdicts = scene.run_until(5.0)
    late = [v for v in verdicts if any(r.detector == "late_latch" for r in v.channels)]
    envelope = scene.envelopes.envelope(0, np.zeros(ARMS))
    assert late and late[0].stamp_s == pytest.approx(envelope.latest_latch_s, abs=4 * PERIOD)


def test_shape_off_the_path_is_judged_with_persistence_and_one_outlier_never_trips():
    scene = Scene(step=UNCOIL)
    assert scene.step(error=off_path(OUTER, 500.0)).level == OK
    assert worst_levels(scene.run_until(0.0)) == {OK}
    levels = [scene.step(error=off_path(OUTER, 25.0)).level for _ in range(5)]
    assert levels == [OK] * 4 + [FATAL]
    verdict = scene.monitor.verdict(scene.t)
    assert isinstance(verdict, MonitorVerdict) and isinstance(verdict, DivergenceReport)
    worst = verdict.channels[0]
    assert (worst.arm, worst.square, worst.channel, worst.detector) == (2, 1, "outer_fold", "threshold")
    assert worst.residual == pytest.approx(25.0) and worst.persistence == 5
    assert "threshold on outer_fold arm 2 square 1" in verdict.summary


def test_strip_rotation_is_judged_only_in_full_phase():
    folded = Scene(step=UNCOIL)  # every strip folded: strip_rotation not judged
    assert worst_levels([folded.step(error=off_path(ROTATION, 30.0)) for _ in range(10)]) == {OK}
    moving = Scene(step=SET1, start=0.5)  # square 1 in FULL
    assert [moving.step(error=off_path(ROTATION, 30.0)).level for _ in range(5)][-1] != OK


def test_stale_after_timeout_without_divergence_then_judged_again_when_data_resumes():
    scene = Scene(step=UNCOIL)
    assert scene.monitor.verdict(scene.t).level == STALE  # nothing measured yet
    for _ in range(10):
        scene.step(error=off_path(OUTER, 25.0))
    assert scene.monitor.verdict(scene.t).level == FATAL
    last_measured = scene.t - 0.01
    for _ in range(30):
        scene.step(measure=False)
    verdict = scene.monitor.verdict(scene.t)
    assert verdict.level == STALE and verdict.channels == () and not verdict.step_settled
    assert verdict.measurement_age_s == pytest.approx(scene.t - last_measured)
    assert scene.monitor.verdict(last_measured + 0.5).level == FATAL
    assert scene.monitor.verdict(last_measured + 0.5001).level == STALE
    assert scene.step().level == OK


def test_stale_when_the_stream_stops_and_unaligned_measurements_are_counted_not_judged():
    scene = Scene(step=UNCOIL)
    for _ in range(5):
        scene.step()
    stopped = scene.t
    for i in range(1, 31):
        t = stopped + i * PERIOD
        sample = StructureSample(t, UNCOIL, scene.values(t), np.zeros((ARMS, SQUARES), dtype=np.uint8))
        assert scene.monitor.add_measured(sample, now=t) is None
    assert scene.monitor.stats.unaligned == 28 and scene.monitor.stats.judged == 7
    verdict = scene.monitor.verdict(t)
    assert verdict.level == STALE and "newest expected configuration is 0.600 s old" in verdict.summary


def test_settling_is_not_carried_across_a_measurement_gap():
    scene = Scene(DivergenceMonitor(PATHS, replace(THRESHOLD_ONLY, settle_samples=5)), step=UNCOIL)
    assert [scene.step().step_settled for _ in range(6)][-1]
    for _ in range(30):
        scene.step(measure=False)
    assert [scene.step().step_settled for _ in range(5)] == [False] * 4 + [True]


def sample_at(t, values=None, phases=None):
    values = PATHS.step(UNCOIL).values[0][:, None, :].repeat(ARMS, 1) if values is None else values
    return StructureSample(t, UNCOIL, values, np.zeros((ARMS, SQUARES), dtype=np.uint8) if phases is None else phases)


@pytest.mark.parametrize("make_sample, reason", [
    (lambda t: sample_at(t, np.full((len(CHANNELS), ARMS, SQUARES), np.nan)), "NaN or infinite"),
    (lambda t: sample_at(t, np.zeros((len(CHANNELS), ARMS, 2)), np.zeros((ARMS, 2))), "shape"),
    (lambda t: sample_at(t + 1.0), "in the future"),
    (lambda t: sample_at(t - 0.03), "not after the newest"),
    (lambda t: sample_at(float("nan")), "not a finite"),
    (lambda t: sample_at(t, phases=np.full((ARMS, SQUARES), 7)), "phases"),
    (lambda t: "not a sample", "not a StructureSample"),
])
def test_invalid_measurements_are_rejected_and_change_nothing(make_sample, reason):
    scene = Scene(step=UNCOIL)
    for _ in range(6):
        scene.step(error=off_path(OUTER, 25.0))
    before, stats = scene.monitor.verdict(scene.t), scene.monitor.stats
    rejection = scene.monitor.add_measured(make_sample(scene.t), now=scene.t)
    assert rejection is not None and reason in rejection
    assert repr(scene.monitor.verdict(scene.t)) == repr(before)  # NaN progress (a held step) compares by repr
    after = scene.monitor.stats
    assert (after.rejected, after.judged) == (stats.rejected + 1, stats.judged) and reason in after.last_rejection


@pytest.mark.parametrize("change, reason", [
    (dict(step_progress=math.nan), "step_progress"), (dict(step_index=-1), "step_index"),
    (dict(step_index=len(TIMELINE.steps) + 1), "step_index"),
    (dict(envelope=ReleaseEnvelope(np.full(ARMS, np.nan), latest_start_s=5.0, latest_latch_s=1.0)), "out of order"),
    (dict(envelope=ReleaseEnvelope(np.full(ARMS, np.nan), latest_start_s=math.nan)), "envelope limits"),
    (dict(envelope=ReleaseEnvelope(np.full(ARMS, math.inf))), "release stamps"),
    (dict(envelope=ReleaseEnvelope(np.full(ARMS, np.nan), time_scale=0.0)), "time_scale"),
])
def test_invalid_stream_points_are_rejected(change, reason):
    scene = Scene(step=UNCOIL)
    scene.step()
    t = scene.t + PERIOD
    point = replace(ExpectedPoint(t, UNCOIL, 1.0, ReleaseEnvelope.none()), **change)
    assert reason in scene.monitor.add_expected(point, now=t)
    assert scene.monitor.stats.expected_accepted == 2


def test_verbose_reports_every_enabled_shape_channel():
    scene = Scene(DivergenceMonitor(PATHS, replace(THRESHOLD_ONLY, verbose=True)), step=UNCOIL)
    verdict = scene.step()
    assert verdict.level == OK
    assert len(verdict.channels) == 3 * ARMS * SQUARES + 3 * SQUARES  # strip_rotation off while folded


def test_shape_detectors_are_pluggable():
    class FlagsOuterFold:
        name = "always"

        def update(self, residuals, now):
            shape = residuals["outer_fold"].values.shape
            return {"outer_fold": DetectorOutput(np.full(shape, WARN, dtype=np.uint8), np.ones(shape),
                                                 np.ones(shape), np.ones(shape, dtype=int))}

    verdict = Scene(DivergenceMonitor(PATHS, detectors=[FlagsOuterFold()]), step=UNCOIL).step()
    assert verdict.level == WARN and {result.detector for result in verdict.channels} == {"always"}


def test_diagnostics_map_levels_and_name_the_arm():
    scene = Scene(step=UNCOIL)
    for _ in range(5):
        scene.step(error=off_path(OUTER, 25.0, arm=1))
    overall, *arms = diagnostic_statuses(scene.monitor.verdict(scene.t), scene.monitor.stats, hardware_id="bench")
    assert overall.level == DiagnosticLevel.ERROR and overall.hardware_id == "bench"
    assert dict(overall.values)["samples_judged"] == "5"
    assert [entry.level for entry in arms] == [DiagnosticLevel.OK, DiagnosticLevel.ERROR, DiagnosticLevel.OK,
                                               DiagnosticLevel.OK]
    assert "outer_fold square 1" in arms[1].message
    stale = diagnostic_statuses(scene.monitor.verdict(scene.t + 5.0), scene.monitor.stats)
    assert {entry.level for entry in stale} == {DiagnosticLevel.STALE}


def test_config_from_mapping_overrides_defaults_and_refuses_unknown_keys():
    config = MonitorConfig.from_mapping({
        "stale_timeout_s": 1.0, "thresholds": {"inner_fold": {"warn": 5.0}}, "progress": {"stall_s": 0.4},
        "settle_tolerances": {"deployed_size": 0.01}})
    assert config.stale_timeout_s == 1.0 and config.thresholds["inner_fold"] == ThresholdLimits(5.0, 20.0, 5)
    assert config.progress == replace(ProgressLimits(), stall_s=0.4) and config.settle_tolerances["deployed_size"] == 0.01
    for bad in ({"stale_timout_s": 1.0}, {"thresholds": {"twist": {"warn": 1.0}}}, {"progress": {"stall": 1.0}},
                {"thresholds": {"inner_fold": {"warn": 30.0}}}, {"channel_phases": {"outer_fold": [9]}},
                {"settle_tolerances": {"deployed_size": -1.0}}, {"progress": {"lag_s": 0.0}},
                {"progress": {"persistence": 0}}, {"progress": {"stall_progress": 0.99}}):
        with pytest.raises(ValueError):
            MonitorConfig.from_mapping(bad)


@pytest.mark.parametrize("limits", [dict(warn=0.0, fatal=1.0, persistence=1), dict(warn=2.0, fatal=1.0, persistence=1),
                                    dict(warn=1.0, fatal=2.0, persistence=0), dict(warn=1.0, fatal=math.inf, persistence=1)])
def test_invalid_threshold_limits_are_refused(limits):
    with pytest.raises(ValueError):
        ThresholdLimits(**limits)
