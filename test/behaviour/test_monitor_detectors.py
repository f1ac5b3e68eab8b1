"""χ² and CUSUM detectors on noise-normalized shape residuals, and the monitor's detector settings."""
import numpy as np
import pytest

from deploy_ros.model.messages import DivergenceLevel
from deploy_ros.model.structure import (
    ARMS, CHANNELS, SENSOR_BIAS_SPEC, SENSOR_NOISE_SPEC, ReleaseEnvelope, StructureSample)
from deploy_ros.monitoring.alignment import ExpectedPoint
from deploy_ros.monitoring.channels import STRIP_CHANNELS, SYMMETRY_CHANNELS
from deploy_ros.monitoring.channels import Residuals as StackedResiduals
from deploy_ros.monitoring.detectors import (
    Chi2Detector, Chi2Limits, CusumDetector, CusumLimits, ResidualNoise, ThresholdDetector, ThresholdLimits)
from deploy_ros.monitoring.monitor import DivergenceMonitor, MonitorConfig
from monitoring_harness import PATHS, UNCOIL

OK, WARN, FATAL = DivergenceLevel.OK, DivergenceLevel.WARN, DivergenceLevel.FATAL
SQUARES = 3
CONFIG = MonitorConfig()
NOISE = CONFIG.residual_noise
SIGMA = NOISE.sigma


class Residuals:
    """Strip-channel residuals, arms x squares: Gaussian noise of spread SIGMA plus an offset on
    one element (arm 1, square 0 unless told), with an enabled flag; the symmetry channels zero
    and not judged."""

    def __init__(self, seed=0):
        self.rng = np.random.default_rng(seed)

    def __call__(self, offset=0.0, channel="outer_fold", enabled=True, arm=1, square=0, sigma=None):
        values = np.stack([self.rng.normal(0.0, (sigma or SIGMA)[name], (ARMS, SQUARES)) for name in STRIP_CHANNELS])
        values[STRIP_CHANNELS.index(channel), arm, square] += offset
        symmetry = np.zeros((len(SYMMETRY_CHANNELS), 1, SQUARES))
        return StackedResiduals(values, np.full(values.shape, enabled), symmetry, symmetry.astype(int),
                                np.zeros(symmetry.shape, dtype=bool))


def levels(detector, samples):
    """The worst level over every output element, per sample."""
    return [max(int(output.level.max()) for output in detector.update(sample, 0.0).values()) for sample in samples]


def test_chi2_trips_on_a_sustained_bias_beyond_its_threshold_but_not_on_noise_at_spec():
    limits = CONFIG.chi2
    residuals = Residuals()
    detector = Chi2Detector(limits, NOISE)
    assert set(levels(detector, (residuals() for _ in range(3000)))) == {OK}
    # a bias of b σ on one of the strip's 4 channels gives χ²/dof ≈ 1 + b²/4 once the window is full
    beyond = 2 * np.sqrt(4 * (limits.warn - 1)) * SIGMA["outer_fold"]
    within = 0.5 * np.sqrt(4 * (limits.warn - 1)) * SIGMA["outer_fold"]
    assert set(levels(detector, (residuals(within) for _ in range(500)))) == {OK}
    tripped = levels(Chi2Detector(limits, NOISE), (residuals(beyond) for _ in range(limits.window + limits.persistence)))
    assert tripped[:limits.persistence - 1] == [OK] * (limits.persistence - 1) and tripped[-1] >= WARN
    output = detector.update(residuals(beyond), 0.0)["outer_fold"]
    assert output.statistic[1, 0] > limits.warn and np.all(np.delete(output.level.ravel(), 3) == OK)


def test_a_sensor_bias_within_spec_never_trips_chi2_or_cusum():
    residuals = Residuals(1)
    noise = dict(zip(STRIP_CHANNELS, SENSOR_NOISE_SPEC))
    bias = dict(zip(STRIP_CHANNELS, SENSOR_BIAS_SPEC))
    for make in (lambda: Chi2Detector(CONFIG.chi2, NOISE), lambda: CusumDetector(CONFIG.cusum, NOISE)):
        for channel in STRIP_CHANNELS:
            samples = (residuals(bias[channel], channel, sigma=noise) for _ in range(1000))
            assert set(levels(make(), samples)) == {OK}, channel


@pytest.mark.parametrize("make", [lambda: Chi2Detector(CONFIG.chi2, NOISE), lambda: CusumDetector(CONFIG.cusum, NOISE)])
def test_a_single_outlier_never_trips_chi2_or_cusum(make):
    residuals = Residuals(2)
    samples = [residuals() for _ in range(10)] + [residuals(1000 * SIGMA["outer_fold"])] + [residuals() for _ in range(50)]
    assert set(levels(make(), samples)) == {OK}
    samples = [residuals(1000 * SIGMA["outer_fold"]) for _ in range(6)]
    assert levels(make(), samples)[-1] == FATAL


def test_cusum_detects_a_slow_drift_that_a_threshold_misses():
    residuals = Residuals(3)
    drift = [residuals(offset) for offset in np.linspace(0.0, 4.0, 250)] + [residuals(4.0) for _ in range(250)]
    threshold = ThresholdDetector({"outer_fold": ThresholdLimits(warn=5.0, fatal=10.0, persistence=3)})
    assert set(levels(threshold, drift)) == {OK}  # 4 deg, 7 σ of noise and bias, under the 5 deg threshold
    cusum = levels(CusumDetector(CONFIG.cusum, NOISE), drift)
    first = cusum.index(WARN)
    assert np.linspace(0.0, 4.0, 250)[first] < 2.0  # caught while the drift is under 2 deg (bias spec: 0.5)


def test_cusum_restarts_while_disabled_and_judges_only_enabled_elements():
    residuals = Residuals(4)
    detector = CusumDetector(CONFIG.cusum, NOISE)
    bias = 3 * SIGMA["outer_fold"] + CONFIG.cusum["outer_fold"].drift * SIGMA["outer_fold"]
    assert levels(detector, [residuals(bias) for _ in range(20)])[-1] >= WARN
    disabled = detector.update(residuals(bias, enabled=False), 0.0)["outer_fold"]
    assert np.all(disabled.level == OK) and np.all(disabled.statistic == 0.0)
    again = levels(detector, [residuals(bias) for _ in range(20)])
    assert again[0] == OK and again[-1] >= WARN  # accumulates from zero again


def test_residual_noise_and_detector_limits_refuse_bad_values():
    with pytest.raises(ValueError, match="sigma"):
        ResidualNoise({**SIGMA, "outer_fold": -0.1})
    with pytest.raises(ValueError, match="exactly the channels"):
        ResidualNoise({"outer_fold": 0.2})
    for bad in (dict(window=0, warn=5.0, fatal=10.0, persistence=1), dict(window=3, warn=5.0, fatal=4.0, persistence=1),
                dict(window=3, warn=5.0, fatal=10.0, persistence=0)):
        with pytest.raises(ValueError):
            Chi2Limits(**bad)
    with pytest.raises(ValueError, match="drift"):
        CusumLimits(drift=0.0, warn=5.0, fatal=10.0)
    with pytest.raises(ValueError, match="strip channels"):
        CusumDetector({"arm_symmetry_outer_fold": CusumLimits(2.0, 5.0, 10.0)}, NOISE)


def test_config_selects_and_overrides_detectors_and_refuses_bad_ones():
    config = MonitorConfig.from_mapping({"detectors": ["chi2"], "chi2": {"window": 7},
                                         "noise_sigma": {"outer_fold": 0.3}, "cusum": {"inner_fold": {"drift": 1.5}}})
    assert config.detectors == ("chi2",) and config.chi2 == Chi2Limits(7, CONFIG.chi2.warn, CONFIG.chi2.fatal,
                                                                        CONFIG.chi2.persistence)
    assert config.residual_noise == ResidualNoise({**SIGMA, "outer_fold": 0.3})
    assert config.cusum["inner_fold"].drift == 1.5 and config.cusum["outer_fold"] == CONFIG.cusum["outer_fold"]
    for bad in ({"detectors": []}, {"detectors": ["kalman"]}, {"detectors": ["chi2", "chi2"]},
                {"chi2": {"window": 0}}, {"chi2": {"span": 3}}, {"cusum": {"arm_symmetry_outer_fold": {"drift": 1.0}}},
                {"noise_sigma": {"outer_fold": 0.0}}, {"noise_sigma": {"twist": 1.0}}, {"timing_tolerance_s": 0.1}):
        with pytest.raises((ValueError, TypeError)):
            MonitorConfig.from_mapping(bad)


def test_default_monitor_runs_every_detector_and_reports_the_worst():
    monitor = DivergenceMonitor(PATHS, CONFIG)
    held = PATHS.step(UNCOIL).values[0][:, None, :].repeat(ARMS, 1)
    measured = held.copy()
    measured[CHANNELS.index("outer_fold_deg"), 2, 1] += 30.0
    for i in range(12):
        t = 0.02 * i
        monitor.add_expected(ExpectedPoint(t, UNCOIL, 1.0, ReleaseEnvelope.none()), now=t)
        if i:
            monitor.add_measured(StructureSample(t - 0.01, UNCOIL, measured, np.zeros((ARMS, SQUARES))), now=t)
    verdict = monitor.verdict(t)
    assert verdict.level == FATAL
    fatal = {(result.detector, result.channel, result.arm, result.square)
             for result in verdict.channels if result.level == FATAL}
    assert {"threshold", "chi2", "cusum"} <= {detector for detector, *_ in fatal}
    assert all(square == 2 for *_, square in fatal)
