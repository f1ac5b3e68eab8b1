"""The predictor's timing envelope and what it learns: limits from the timing model widened as
declared, narrowed around the time scale a release showed but never wider than declared, and the
latch read off measured configurations."""
import math
from dataclasses import replace

import numpy as np
import pytest

from deploy_ros.model.structure import ARMS, LATCHED_PROGRESS, STARTED_PROGRESS
from deploy_ros.prediction.envelope import (
    EnvelopeModel, EnvelopeSettings, ReleaseObserver, ScaledTiming, crossing_time_s)
from deploy_ros.dynamics.levels import level_timing
from deploy_ros.kinematics.structure_file import load_structure
from monitoring_harness import PATHS, SET1

TIMING = level_timing("nominal-path", *load_structure(), release_duration_s=2.0)
START_U = 0.5 - math.sin(math.asin(1 - 2 * STARTED_PROGRESS) / 3)  # smoothstep's time fraction at STARTED
LATCH_U = 0.5 - math.sin(math.asin(1 - 2 * LATCHED_PROGRESS) / 3)


def test_a_crossing_is_found_to_the_millisecond_however_long_the_release():
    for duration in (2.0, 1e6):  # the predictor's worst case of tools/predictor_cpu.py: a 10^6 s snap
        timing = level_timing("nominal-path", *load_structure(), release_duration_s=duration)
        for level, fraction in ((STARTED_PROGRESS, START_U), (LATCHED_PROGRESS, LATCH_U)):
            assert crossing_time_s(timing, 0, level) == pytest.approx(duration * fraction, abs=1e-3)


def test_limits_are_the_model_times_widened_by_the_declared_factors():
    s = EnvelopeSettings()
    envelope = EnvelopeModel(TIMING, 2, s).envelope(0, [1.0, 1.1, np.nan, 1.2])
    assert crossing_time_s(TIMING, 0, LATCHED_PROGRESS) == pytest.approx(2.0 * LATCH_U, abs=1e-3)
    assert envelope.latest_start_s == pytest.approx(s.slowest * (1 + s.arm_spread) * 2.0 * START_U + s.allowance_s, abs=3e-3)
    assert envelope.latest_latch_s == pytest.approx(s.slowest * (1 + s.arm_spread) * 2.0 * LATCH_U + s.allowance_s, abs=3e-3)
    assert envelope.earliest_latch_s == pytest.approx(s.fastest * (1 - s.arm_spread) * 2.0 * LATCH_U, abs=3e-3)
    assert envelope.active and np.isnan(envelope.release_stamps_s[2]) and envelope.releases_learned == 0
    idle = EnvelopeModel(TIMING, 2, s).envelope(None, np.full(ARMS, np.nan))
    assert not idle.active and math.isinf(idle.latest_latch_s) and idle.time_scale == 1.0


def test_a_release_seen_rescales_and_narrows_the_next_but_never_widens_it():
    declared = EnvelopeModel(TIMING, 2).envelope(1, np.zeros(ARMS))
    fast = EnvelopeModel(TIMING, 2)
    learned = fast.learn(0, np.array([0.36, 0.37, 0.38, 0.37]))  # a dynamics-timed structure
    assert learned.time_scale == pytest.approx(0.37 / (2.0 * LATCH_U), rel=2e-3) and learned.releases == 1
    assert learned.arm_spread == pytest.approx(0.01 / 0.37, rel=1e-6)
    narrowed = fast.envelope(1, np.zeros(ARMS))
    assert narrowed.latest_latch_s < declared.latest_latch_s / 4 and narrowed.time_scale == learned.time_scale
    assert narrowed.predicted_latch_s == pytest.approx(0.37, rel=2e-3)
    slow = EnvelopeModel(TIMING, 2)
    slow.learn(0, np.full(ARMS, 4.0 * LATCH_U))  # twice the model: already the declared limit
    assert slow.envelope(1, np.zeros(ARMS)).latest_latch_s == pytest.approx(declared.latest_latch_s)


def test_a_release_later_than_its_envelope_is_not_learned_and_the_envelope_stays_in_order():
    model = EnvelopeModel(TIMING, 2)
    with pytest.raises(ValueError, match="later than its envelope.s latest"):
        model.learn(0, np.full(ARMS, 6.0 * 2.0 * LATCH_U))  # x6: release instants missed (a restart)
    assert model.learned.releases == 0
    model.learn(0, np.full(ARMS, 2.0 * 2.0 * LATCH_U))  # at the declared limit: learned
    envelope = model.envelope(1, np.zeros(ARMS))
    assert envelope.earliest_latch_s < envelope.predicted_latch_s < envelope.latest_latch_s


@pytest.mark.parametrize("latch", [[0.3, 0.3, 0.3], [0.3, 0.3, np.nan, 0.3], [0.3, 0.3, 0.0, 0.3]])
def test_learning_refuses_latch_times_that_are_not_one_per_arm_and_positive(latch):
    model = EnvelopeModel(TIMING, 2)
    with pytest.raises(ValueError, match="latch times"):
        model.learn(0, latch)
    assert model.learned.releases == 0


@pytest.mark.parametrize("change", [dict(fastest=1.5), dict(slowest=0.8), dict(arm_spread=0.5),
                                    dict(allowance_s=math.nan), dict(learned_ratio=0.5)])
def test_envelope_settings_refuse_bad_values(change):
    with pytest.raises(ValueError):
        replace(EnvelopeSettings(), **change)


def test_a_scaled_timing_is_the_model_stretched():
    scaled = ScaledTiming(TIMING, 1.5)
    np.testing.assert_allclose(scaled.progress(0, [0.0, 1.5, 3.0]), TIMING.progress(0, [0.0, 1.0, 2.0]))
    assert scaled.duration_s(0) == 3.0


def test_the_observer_reports_every_arm_s_latch_once_all_have_latched():
    observer = ReleaseObserver(np.ones(4))
    path = PATHS.step(SET1)
    for t, tau in ((0.0, [0.5, 0.5, 0.5, 0.5]), (1.0, [0.99, 0.5, 0.99, 0.99])):
        assert observer.observe(path, t, path.at(np.array(tau))) is None
    np.testing.assert_array_equal(observer.observe(path, 2.0, path.at(np.ones(ARMS))), [1.0, 2.0, 1.0, 1.0])
    assert observer.done and observer.observe(path, 3.0, path.at(np.ones(ARMS))) is None
    observer.reset()
    assert not observer.done
