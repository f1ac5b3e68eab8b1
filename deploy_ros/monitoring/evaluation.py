"""Monte-Carlo evaluation of the divergence monitor on simulated deployments: false alarms in
nominal runs, detection probability and latency per fault, for any set of monitor settings.

Pure Python over the same cores the nodes run: the predictor's DeploymentPlan, the mock plant
(StructureSimulator) and the monitor's residuals and detectors. The monitor's time alignment is
reproduced exactly (expected samples at the predictor's ticks, each measurement between two of
them); runs are laid side by side as extra square columns so that every detector judges a whole
batch of runs per sample. docs/monitor.md describes the scenario and the fault models.
"""
from __future__ import annotations

import math
import multiprocessing
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from deploy_ros.configuration import ARMS, CHANNELS
from deploy_ros.kinematics.config import DEFAULT_STRUCTURE, load_structure
from deploy_ros.kinematics.module import module_from_progress
from deploy_ros.mock.structure import INCOMPLETE_PROGRESS, Plant, StructureFaults, StructureSimulator
from deploy_ros.monitoring.channels import STRIP_CHANNELS, compute_residuals
from deploy_ros.monitoring.detectors import Chi2Limits, CusumLimits, ThresholdLimits
from deploy_ros.monitoring.monitor import MonitorConfig, build_detectors
from deploy_ros.prediction.plan import DeploymentPlan, channel_values
from deploy_ros.sequencing.interfaces import DivergenceLevel
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated
from deploy_ros.validation import require_finite_fields

_WARN = int(DivergenceLevel.WARN)

FAULTS = ("stuck_hairpin", "inner_square_incomplete", "lagging_arm", "dropout", "coil_jam", "snag")
"""Fault classes, each simulated at random onsets (see fault_case)."""


@dataclass(frozen=True)
class Scenario:
    """The simulated stretch of a deployment and how runs vary. Times in s.

    The stretch: rest (end of the uncoil) for lead_s, each release step's nominal motion
    (release_duration_s) followed by step_gap_s (settling, ARM/FIRE of the next set), tail_s
    of rest after the last. Predictor and sensors run at rate_hz.
    Nominal spread, drawn per run: each arm's hairpin releases within ±release_jitter_s of
    nominal; the predictor's step clock starts acknowledgement_delay_s after the last arm's
    release (as the predictor node does, on the sequencer's SETTLING); sensor noise is a
    fraction in noise_fraction of the spec (MonitorConfig().noise_sigma); measurements lag the
    predictor's ticks by 10..90 % of a period.
    Faults, drawn per run: lag_s of a lagging arm; stall_progress, how far a snagged arm or a
    jammed coil has gone through its release step at onset.
    """

    rate_hz: float = 50.0
    release_duration_s: float = 2.0
    lead_s: float = 2.0
    step_gap_s: float = 1.5
    tail_s: float = 2.0
    release_jitter_s: float = 0.02
    acknowledgement_delay_s: float = 0.01
    noise_fraction: tuple[float, float] = (0.5, 1.0)
    lag_s: tuple[float, float] = (0.2, 1.0)
    stall_progress: tuple[float, float] = (0.05, 0.95)

    def __post_init__(self):
        require_finite_fields(self, ("rate_hz", "release_duration_s", "lead_s", "step_gap_s", "tail_s"))
        require_finite_fields(self, ("release_jitter_s", "acknowledgement_delay_s"), allow_zero=True)
        for name, low_bound, high_bound in (("noise_fraction", 0, math.inf), ("lag_s", 0, math.inf),
                                            ("stall_progress", 0, 1)):
            low, high = getattr(self, name)
            if not low_bound <= low <= high <= high_bound:
                raise ValueError(f"{name} = {(low, high)} must be a range within [{low_bound}, {high_bound}]")


@dataclass(frozen=True)
class FaultCase:
    """One run's fault: the plant faults, the time from which the whole structure stops
    (coil jam), the time measurements stop (dropout), and the onset latency is counted from."""

    faults: StructureFaults
    frozen_from_s: float = math.inf
    dropout_from_s: float = math.inf
    onset_s: float = math.inf


@dataclass(frozen=True)
class RunTiming:
    """One run's timing: per release step (rows) each arm's release and the predictor's start."""

    arm_release_s: np.ndarray
    predictor_start_s: np.ndarray
    stamp_lag_s: float


class Deployment:
    """The plan, the sequence's release sets and the sample times of the simulated stretch."""

    def __init__(self, scenario: Scenario = Scenario(), structure_file: Path = DEFAULT_STRUCTURE,
                 sequence_file: Path = DEFAULT_SEQUENCE):
        self.scenario = scenario
        self.files = (Path(structure_file), Path(sequence_file))
        module, _ = load_structure(structure_file)
        self.sequence = load_validated(sequence_file)
        self.plan = DeploymentPlan(module, self.sequence.steps, scenario.release_duration_s)
        self.release_steps = sorted(self.plan.release_of_step)
        period = scenario.release_duration_s + scenario.step_gap_s
        self.nominal_release_s = scenario.lead_s + period * np.arange(len(self.release_steps))
        end = self.nominal_release_s[-1] + scenario.release_duration_s + scenario.tail_s
        self.ticks_s = np.arange(int(math.ceil(end * scenario.rate_hz)) + 1) / scenario.rate_hz
        # the sequencer enters a release step (ARM/FIRE) half a gap before its release
        self.step_begins_s = np.concatenate([[-math.inf], self.nominal_release_s[1:] - scenario.step_gap_s / 2])

    @property
    def release_sets(self) -> list[str]:
        return [self.plan.steps[index].set_id for index in self.release_steps]

    def timing(self, rng: np.random.Generator) -> RunTiming:
        """Nominal per-arm release times within the jitter, and the predictor's clock starts."""
        s = self.scenario
        jitter = rng.uniform(-s.release_jitter_s, s.release_jitter_s, (len(self.release_steps), ARMS))
        arm_release = self.nominal_release_s[:, None] + jitter
        return RunTiming(arm_release, arm_release.max(axis=1) + s.acknowledgement_delay_s,
                         rng.uniform(0.1, 0.9) / s.rate_hz)

    def expected(self, timing: RunTiming) -> tuple[np.ndarray, np.ndarray]:
        """The predictor's expected values (ticks, channels, arms, squares) and phases (ticks,
        arms, squares) at its ticks, from DeploymentPlan.progress as the predictor node calls it."""
        partial, full = [], []
        for t in self.ticks_s:
            current = int(np.searchsorted(self.step_begins_s, t, side="right")) - 1
            start = timing.predictor_start_s[current]
            progress = self.plan.progress(self.release_steps[current], None if t < start else t - start)
            partial.append(progress.partial)
            full.append(progress.full)
        state = module_from_progress(self.plan.module, np.array(partial), np.array(full))
        return np.moveaxis(channel_values(state), 0, 1), state.phases.astype(np.uint8)

    def measured_truth(self, timing: RunTiming, case: FaultCase) -> np.ndarray:
        """Noise-free measured values (ticks, channels, arms, squares) at the measurement stamps."""
        sim = StructureSimulator(self.plan, self.sequence.actuator_sets, Plant.as_predicted(self.plan),
                                 faults=case.faults)
        for row, set_id in enumerate(self.release_sets):
            for arm, actuator in enumerate(self.sequence.actuator_sets[set_id]):
                sim.on_released(actuator, timing.arm_release_s[row, arm])
        stamps = self.ticks_s - timing.stamp_lag_s
        state = module_from_progress(self.plan.module, *sim.fold_progress(np.minimum(stamps, case.frozen_from_s)))
        return np.moveaxis(channel_values(state), 0, 1)


def smoothstep_inverse(progress: float) -> float:
    """u with smoothstep(u) = progress (0..1): the time fraction of a release at that progress."""
    return 0.5 - math.sin(math.asin(1 - 2 * progress) / 3)


def fault_case(fault: str | None, deployment: Deployment, timing: RunTiming, rng: np.random.Generator) -> FaultCase:
    """A fault of class `fault` (None: nominal) at a random onset; onset = when the plant first
    departs from its nominal behaviour (a stuck or lagging arm: when it should have started)."""
    s = deployment.scenario
    sets, actuators = deployment.release_sets, deployment.sequence.actuator_sets
    arm, row = int(rng.integers(ARMS)), int(rng.integers(len(sets)))
    stall_time_s = s.release_duration_s * smoothstep_inverse(rng.uniform(*s.stall_progress))
    if fault is None:
        return FaultCase(StructureFaults())
    if fault == "stuck_hairpin":
        return FaultCase(StructureFaults(stuck_hairpin=actuators[sets[row]][arm]), onset_s=timing.arm_release_s[row, arm])
    if fault == "inner_square_incomplete":
        onset = timing.arm_release_s[0].min() + s.release_duration_s * smoothstep_inverse(INCOMPLETE_PROGRESS)
        return FaultCase(StructureFaults(inner_square_incomplete=True), onset_s=onset)
    if fault == "lagging_arm":
        lag = rng.uniform(*s.lag_s)
        return FaultCase(StructureFaults(lagging_arm=arm, lag_s=lag), onset_s=timing.arm_release_s[0, arm])
    if fault == "dropout":
        onset = rng.uniform(s.lead_s / 2, deployment.ticks_s[-1] - s.tail_s / 2)
        return FaultCase(StructureFaults(), dropout_from_s=onset, onset_s=onset)
    if fault == "coil_jam":
        onset = timing.arm_release_s[row].min() + stall_time_s
        return FaultCase(StructureFaults(), frozen_from_s=onset, onset_s=onset)
    if fault == "snag":
        onset = timing.arm_release_s[row, arm] + stall_time_s
        return FaultCase(StructureFaults(snag_arm=arm, snag_at_s=onset), onset_s=onset)
    raise ValueError(f"unknown fault {fault!r}; faults are {FAULTS}")


def run_generator(seed: int, run: int, stream: str) -> np.random.Generator:
    """One of a run's independent random streams ("timing", "noise", "fault"), fresh at each
    call: run r sees the same draws in every fault class (common random numbers), whatever
    the batching."""
    return np.random.default_rng([seed, run, ("timing", "noise", "fault").index(stream)])


@dataclass(frozen=True)
class RunInputs:
    """Everything one run feeds the monitor: its timing, the predictor's expected values and
    phases at the ticks, sensor noise at the measurement stamps, and its case of every fault
    class (None: nominal)."""

    timing: RunTiming
    expected: np.ndarray
    phases: np.ndarray
    noise: np.ndarray
    cases: dict[str | None, FaultCase]


def run_inputs(deployment: Deployment, seed: int, run: int) -> RunInputs:
    """Run `run` of the evaluation seeded `seed`, the same whatever the batching."""
    timing = deployment.timing(run_generator(seed, run, "timing"))
    expected, phases = deployment.expected(timing)
    noise_rng = run_generator(seed, run, "noise")
    spec = np.array([MonitorConfig().noise_sigma[name] for name in STRIP_CHANNELS])
    sigma = spec * noise_rng.uniform(*deployment.scenario.noise_fraction)
    noise = noise_rng.standard_normal(expected.shape) * sigma[None, :, None, None]
    cases = {fault: fault_case(fault, deployment, timing, run_generator(seed, run, "fault"))
             for fault in (None,) + FAULTS}
    return RunInputs(timing, expected, phases, noise, cases)


@dataclass(frozen=True)
class BatchResult:
    """Per setting: false-alarm episodes of each nominal run, and per fault the latency of each
    run (s from onset; NaN: not detected)."""

    false_alarms: dict[str, np.ndarray]
    latencies: dict[str, dict[str, np.ndarray]]


def evaluate_batch(settings: Sequence[tuple[str, MonitorConfig]], runs: Sequence[int], seed: int,
                   deployment: Deployment) -> BatchResult:
    """Nominal and every fault class for the given run indices, every setting judging each."""
    inputs = [run_inputs(deployment, seed, run) for run in runs]
    expected = np.stack([run.expected for run in inputs], -1)
    phases = np.stack([run.phases for run in inputs], -1)
    noise = np.stack([run.noise for run in inputs], -1)
    lags = np.array([run.timing.stamp_lag_s for run in inputs])
    measured_stamps = deployment.ticks_s[:, None] - lags
    false_alarms = {}
    latencies = {name: {} for name, _ in settings}
    for fault in (None,) + FAULTS:
        onsets = np.array([run.cases[fault].onset_s for run in inputs])
        if fault == "dropout":
            for name, config in settings:
                latencies[name][fault] = _stale_latencies(deployment.ticks_s, measured_stamps, onsets, config)
            continue
        truth = np.stack([deployment.measured_truth(run.timing, run.cases[fault]) for run in inputs], -1)
        alarms = _first_alarms(settings, deployment, expected, phases, truth + noise, lags, measured_stamps, onsets)
        for name, (first, episodes) in alarms.items():
            if fault is None:
                false_alarms[name] = episodes
            else:
                latencies[name][fault] = np.where(first >= 0, deployment.ticks_s[first] - onsets, np.nan)
    return BatchResult(false_alarms, latencies)


def _stale_latencies(ticks: np.ndarray, measured_stamps: np.ndarray, onsets: np.ndarray,
                     config: MonitorConfig) -> np.ndarray:
    """Onset to the first tick at which the newest measurement before the dropout is older
    than stale_timeout_s (the monitor's STALE); NaN if that is after the simulated stretch."""
    newest = np.where(measured_stamps < onsets, measured_stamps, -np.inf).max(axis=0)
    stale = ticks[:, None] - newest > config.stale_timeout_s
    first = np.where(stale.any(axis=0), stale.argmax(axis=0), -1)
    return np.where(first >= 0, ticks[first] - onsets, np.nan)


def _first_alarms(settings, deployment: Deployment, expected: np.ndarray, phases: np.ndarray,
                  measured: np.ndarray, lags: np.ndarray, measured_stamps: np.ndarray,
                  onsets: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per setting: each run's first tick with a WARN or FATAL from a measurement stamped at or
    after onset (-1: none), and its count of alarm episodes (OK → not OK)."""
    n_ticks, n_channels, n_arms, n_squares, n_runs = measured.shape
    columns = n_squares * n_runs
    rate = deployment.scenario.rate_hz
    weight = 1 - lags * rate  # where each measurement falls between the two bracketing ticks
    detectors = {name: build_detectors(config) for name, config in settings}
    phase_groups = {}  # settings sharing channel_phases share residuals
    for name, config in settings:
        key = tuple(sorted((channel, tuple(sorted(p))) for channel, p in config.channel_phases.items()))
        phase_groups.setdefault(key, (config.channel_phases, []))[1].append(name)
    first = {name: np.full(n_runs, -1) for name, _ in settings}
    episodes = {name: np.zeros(n_runs, dtype=int) for name, _ in settings}
    alarmed = {name: np.zeros(n_runs, dtype=bool) for name, _ in settings}
    for k in range(1, n_ticks):
        rates = (expected[k] - expected[k - 1]) * rate
        aligned = expected[k - 1] + rates * (weight / rate)
        for channel_phases, names in phase_groups.values():
            residuals = compute_residuals(
                measured[k].reshape(n_channels, n_arms, columns), aligned.reshape(n_channels, n_arms, columns),
                phases[k - 1].reshape(n_arms, columns), channel_phases, rates.reshape(n_channels, n_arms, columns))
            for name in names:
                if (first[name] >= 0).all():
                    continue  # every run detected: nothing more to learn (fault runs only)
                worst = np.zeros(n_runs, dtype=np.uint8)
                for detector in detectors[name]:
                    for output in detector.update(residuals, deployment.ticks_s[k]).values():
                        worst = np.maximum(worst, output.level.reshape(-1, n_squares, n_runs).max(axis=(0, 1)))
                alarm = worst >= _WARN
                episodes[name] += alarm & ~alarmed[name]
                alarmed[name] = alarm
                newly = (first[name] < 0) & alarm & (measured_stamps[k] >= onsets)
                first[name][newly] = k
    return {name: (first[name], episodes[name]) for name, _ in settings}


def sweep_settings(base: MonitorConfig = MonitorConfig()) -> list[tuple[str, MonitorConfig]]:
    """The settings charted: `base` itself ("default"), then each detector alone in series along
    its warn limit, named "<series> warn=<warn>" (fatal at twice warn; threshold size limits at
    0.005 per degree of angle limit)."""
    settings = [("default", base)]
    for warn_deg in (3.0, 4.0, 5.0, 7.0, 10.0):
        angle = ThresholdLimits(warn_deg, 2 * warn_deg, 3)
        size = ThresholdLimits(warn_deg * 0.005, warn_deg * 0.01, 3)
        limits = {name: size if name.endswith("deployed_size") else angle for name in base.thresholds}
        settings.append((f"threshold persistence=3 warn={warn_deg:g}",
                         replace(base, detectors=("threshold",), thresholds=limits)))
    for window, persistence, warns in ((1, 2, (5.0, 7.0, 10.0, 15.0, 20.0)), (3, 4, (3.0, 4.0, 5.0, 7.0, 10.0))):
        for warn in warns:
            settings.append((f"chi2 window={window} persistence={persistence} warn={warn:g}",
                             replace(base, detectors=("chi2",), chi2=Chi2Limits(window, warn, 2 * warn, persistence))))
    for drift, warns in ((2.0, (3.0, 4.0, 5.0, 7.0, 10.0)), (1.0, (5.0, 10.0, 20.0))):
        for warn in warns:
            limits = {name: CusumLimits(drift, warn, 2 * warn) for name in STRIP_CHANNELS}
            settings.append((f"cusum drift={drift:g} warn={warn:g}", replace(base, detectors=("cusum",), cusum=limits)))
    return settings


def _evaluate_batch_task(task) -> BatchResult:
    """evaluate_batch in a worker process, which builds its own Deployment (not picklable)."""
    settings, runs, seed, scenario, files = task
    return evaluate_batch(settings, runs, seed, Deployment(scenario, *files))


def evaluate(settings: Sequence[tuple[str, MonitorConfig]], runs: int, seed: int = 0, workers: int = 2,
             deployment: Deployment | None = None) -> dict:
    """The evaluation as plain data: `detectors` (per setting: name, detectors, false_alarm_rate
    (episodes per nominal run), false_alarms, faults: {fault: detected_fraction, latency_median_s,
    latency_p95_s}) and `default` (the entry named "default", or the first)."""
    if runs < 1 or workers < 1:
        raise ValueError(f"runs = {runs} and workers = {workers} must be >= 1")
    names = [name for name, _ in settings]
    if not names or len(set(names)) != len(names):
        raise ValueError(f"settings need one or more distinct names, got {names}")
    deployment = deployment or Deployment()
    batch_size = math.ceil(runs / workers)
    if batch_size == runs:
        batches = [evaluate_batch(settings, range(runs), seed, deployment)]
    else:
        tasks = [(settings, range(start, min(start + batch_size, runs)), seed, deployment.scenario, deployment.files)
                 for start in range(0, runs, batch_size)]
        with multiprocessing.get_context("fork").Pool(len(tasks)) as pool:
            batches = pool.map(_evaluate_batch_task, tasks)
    entries = []
    for name, config in settings:
        false_alarms = np.concatenate([batch.false_alarms[name] for batch in batches])
        faults = {}
        for fault in FAULTS:
            latency = np.concatenate([batch.latencies[name][fault] for batch in batches])
            detected = latency[np.isfinite(latency)]
            faults[fault] = {
                "detected_fraction": float(detected.size / latency.size),
                "latency_median_s": float(np.median(detected)) if detected.size else None,
                "latency_p95_s": float(np.percentile(detected, 95)) if detected.size else None,
            }
        entries.append({"name": name, "detectors": list(config.detectors),
                        "false_alarm_rate": float(false_alarms.mean()), "false_alarms": int(false_alarms.sum()),
                        "faults": faults})
    default = next((entry for entry in entries if entry["name"] == "default"), entries[0])
    return {"runs": runs, "seed": seed, "detectors": entries, "default": default}
