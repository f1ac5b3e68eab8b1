"""Monte-Carlo evaluation of the divergence monitor against simulated structures that are not the
model: false alarms in healthy runs, detection and latency per fault, per plant class and setting.

Each run draws its own structure (deploy_ros.mock.structure.PlantSpec): a time scale against the
prediction, each arm's duration within ±arm_spread of its set's, a constant sensor bias within
spec, noise within spec, and for a dynamics-timed plant material properties of its own. Each
release step is simulated on its own, from lead_s before the release to tail_s past the later
of the envelope's latest latch and the plant's; the predictor contributes what the monitor uses
of it, the step and its release envelope, learning from the first release as the predictor node
does. The monitor's cores judge a batch of runs per sample: the projection and the shape
detectors once (ShapeJudge), the progress tests per setting (ProgressJudge).
docs/monitor.md describes the plant classes and the fault models; one of them, geometry_jam, is
a structure of another geometry than the model's (JAMMING_STRUCTURE), measured on its own.
"""
from __future__ import annotations

import math
import multiprocessing
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from deploy_ros.dynamics.levels import NOMINAL_PATH
from deploy_ros.dynamics.scenes import scene_for
from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, load_structure
from deploy_ros.mock.structure import INCOMPLETE_PROGRESS, Plant, PlantSpec, release_stops, stalled_progress
from deploy_ros.model.files import config_path
from deploy_ros.model.messages import DivergenceLevel
from deploy_ros.model.structure import ARMS, LATCHED_PROGRESS, SENSOR_NOISE_SPEC
from deploy_ros.model.validation import require_finite_fields
from deploy_ros.monitoring.monitor import MonitorConfig, build_shape_judge
from deploy_ros.monitoring.progress import ProgressJudge
from deploy_ros.prediction.envelope import EnvelopeModel, EnvelopeSettings, crossing_time_s
from deploy_ros.prediction.path import AdmissiblePaths
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated

_WARN = int(DivergenceLevel.WARN)

FAULTS = ("stuck_hairpin", "inner_square_incomplete", "lagging_arm", "dropout", "coil_jam", "snag", "set_stuck",
          "geometry_jam")
"""Fault classes, each simulated at random onsets (see fault_case)."""

JAMMING_STRUCTURE = config_path("plant_1p7m_jams_release1.yaml")
"""The as-built structure of the geometry_jam fault: release 1 stops against its own geometry."""

NOMINAL_LATCH_FRACTION = 0.5 - math.sin(math.asin(1 - 2 * LATCHED_PROGRESS) / 3)
"""Fraction of a smoothstep release's duration at which it reaches LATCHED_PROGRESS."""


@dataclass(frozen=True)
class PlantClass:
    """Simulated structures of one kind against one predictor: the plant's timing ("nominal":
    smoothstep; "dynamics": the dynamics of properties drawn within PROPERTY_RANGES, at the
    structure simulator's level of config/scenes.yaml), the predictor's level, and for a nominal
    plant its latch over the predictor's, log-uniform within `scale`."""

    plant_timing: str
    predictor_level: str
    scale: tuple[float, float] = (1.0, 1.0)


PREDICTOR_LEVELS = (NOMINAL_PATH, scene_for("envelope").level)
"""The predictor's levels evaluated: the nominal path (2 s snaps) and the scene table's default."""
PLANT_CLASSES = {
    "nominal x1": PlantClass("nominal", NOMINAL_PATH),
    "nominal x0.5": PlantClass("nominal", NOMINAL_PATH, (0.5, 0.5)),
    "nominal x2": PlantClass("nominal", NOMINAL_PATH, (2.0, 2.0)),
    "nominal x0.5-2": PlantClass("nominal", NOMINAL_PATH, (0.5, 2.0)),
    "dynamics plant, nominal-path predictor": PlantClass("dynamics", NOMINAL_PATH),
    f"dynamics plant, {PREDICTOR_LEVELS[1]} predictor": PlantClass("dynamics", PREDICTOR_LEVELS[1]),
    f"nominal x0.7-1.4, {PREDICTOR_LEVELS[1]} predictor": PlantClass("nominal", PREDICTOR_LEVELS[1], (0.7, 1.4)),
}
"""The plant classes evaluated, every one inside the default envelope (a dynamics plant against
the nominal-path predictor latches early: reported, no fault). A nominal plant has one release
duration; the reference predicts release 2 to latch 1.8 times later than release 1 (0.38 s,
0.70 s), so its smoothstep stays within both releases' x0.5..x2 only within x0.7..x1.4 of their
mean latch."""


@dataclass(frozen=True)
class Scenario:
    """How each release step is simulated and how runs vary. Times in s.

    rate_hz: sensors and predictor. release_duration_s: the nominal predictor's release time.
    lead_s / tail_s: simulated before each release, and past the later of the envelope's latest
    latch and the plant's last. release_jitter_s: each arm's hairpin releases within ± this.
    arm_spread, bias_fraction: the plants' (PlantSpec); noise_fraction: sensor noise as a
    fraction of the spec, drawn per run. lag_s: a lagging arm's delay; stall_progress: how far a
    snagged arm or a jammed coil has gone through its release at onset. dynamics_plants: the
    library of dynamics plants drawn from (integrated once per worker).
    """

    rate_hz: float = 50.0
    release_duration_s: float = 2.0
    lead_s: float = 0.5
    tail_s: float = 1.0
    release_jitter_s: float = 0.02
    arm_spread: float = 0.05
    bias_fraction: float = 1.0
    noise_fraction: tuple[float, float] = (0.5, 1.0)
    lag_s: tuple[float, float] = (0.2, 1.0)
    stall_progress: tuple[float, float] = (0.05, 0.95)
    dynamics_plants: int = 16

    def __post_init__(self):
        require_finite_fields(self, ("rate_hz", "release_duration_s", "lead_s", "tail_s"))
        require_finite_fields(self, ("release_jitter_s", "arm_spread", "bias_fraction"), allow_zero=True)
        for name, low_bound, high_bound in (("noise_fraction", 0, math.inf), ("lag_s", 0, math.inf),
                                            ("stall_progress", 0, 1)):
            low, high = getattr(self, name)
            if not low_bound <= low <= high <= high_bound:
                raise ValueError(f"{name} = {(low, high)} must be a range within [{low_bound}, {high_bound}]")
        if self.dynamics_plants < 1:
            raise ValueError(f"dynamics_plants = {self.dynamics_plants} must be >= 1")


@dataclass(frozen=True)
class Setting:
    """One monitor setting evaluated: the monitor's config and the predictor's envelope."""

    name: str
    monitor: MonitorConfig = MonitorConfig()
    envelope: EnvelopeSettings = EnvelopeSettings()


class Deployment:
    """The structure, the sequence, the admissible paths, the predictor's timing at each level and the library
    of dynamics plants: what every run shares; and the jamming structure's paths and stops."""

    def __init__(self, scenario: Scenario = Scenario(), structure_file: Path = DEFAULT_STRUCTURE,
                 sequence_file: Path = DEFAULT_SEQUENCE, jamming_file: Path = JAMMING_STRUCTURE):
        self.scenario = scenario
        self.files = (Path(structure_file), Path(sequence_file), Path(jamming_file))
        module, _ = load_structure(structure_file)
        self.sequence = load_validated(sequence_file)
        nominal = DeploymentTimeline(module, self.sequence.steps, scenario.release_duration_s)
        self.predictors = {level: nominal.with_timing(level).timing for level in PREDICTOR_LEVELS}
        self.timeline = nominal
        self.paths = AdmissiblePaths(nominal)
        self.release_steps = sorted(nominal.release_of_step)
        jamming, _ = load_structure(jamming_file)
        self.jamming_paths = AdmissiblePaths(DeploymentTimeline(jamming, nominal.steps, nominal.release_duration_s))
        self.jamming_stops = release_stops(jamming, nominal.scheme)
        self._library = None

    @property
    def library(self):
        """The dynamics plants to draw from, integrated on first use."""
        if self._library is None:
            spec = PlantSpec(timing="dynamics")
            self._library = spec.dynamics_library(self.timeline.module, self.timeline.scheme, self.scenario.dynamics_plants)
        return self._library

    def draw_plant(self, plant_class: PlantClass, rng: np.random.Generator) -> Plant:
        """One structure of the class: a nominal plant's duration puts its mean latch at a drawn
        factor of the predictor's."""
        s = self.scenario
        if plant_class.plant_timing == "dynamics":
            spec = PlantSpec(timing="dynamics", arm_spread=s.arm_spread, bias_fraction=s.bias_fraction)
            return spec.draw(self.timeline.module, self.timeline.scheme, rng, library=self.library)
        low, high = plant_class.scale
        factor = math.exp(rng.uniform(math.log(low), math.log(high)))
        predictor = self.predictors[plant_class.predictor_level]
        latch = np.mean([crossing_time_s(predictor, j, LATCHED_PROGRESS) for j in range(len(self.release_steps))])
        spec = PlantSpec(release_duration_s=factor * latch / NOMINAL_LATCH_FRACTION, arm_spread=s.arm_spread,
                         bias_fraction=s.bias_fraction)
        return spec.draw(self.timeline.module, self.timeline.scheme, rng)


def run_generator(seed: int, plant_class: int, run: int, stream: str) -> np.random.Generator:
    """One of a run's independent random streams, fresh at each call: run r of a class sees the
    same draws in every fault class (common random numbers), whatever the batching."""
    return np.random.default_rng([seed, plant_class, run, ("plant", "timing", "fault").index(stream)])


@dataclass(frozen=True)
class FaultCase:
    """One run's fault: its release (row), arm, and the plant change, with the onset latency
    is counted from (s after the nominal release instant of its step)."""

    fault: str | None
    row: int = 0
    arm: int = 0
    lag_s: float = 0.0
    stall_progress: float = 1.0
    onset_s: float = math.inf


@dataclass(frozen=True)
class Run:
    """One run: its plant, each arm's release (releases, arms, s from the step's nominal release),
    its sensor noise level (fraction of spec) and each arm's latch (releases, arms, s after its
    release: what the predictor learns from)."""

    plant: Plant
    release_s: np.ndarray
    noise_fraction: float
    latch_s: np.ndarray


def draw_run(deployment: Deployment, plant_class: PlantClass, class_index: int, seed: int, run: int) -> Run:
    s = deployment.scenario
    plant = deployment.draw_plant(plant_class, run_generator(seed, class_index, run, "plant"))
    rng = run_generator(seed, class_index, run, "timing")
    release = rng.uniform(-s.release_jitter_s, s.release_jitter_s, (len(deployment.release_steps), ARMS))
    latch = np.array([[reach_time_s(plant, row, arm, LATCHED_PROGRESS) for arm in range(ARMS)]
                      for row in range(len(deployment.release_steps))])
    return Run(plant, release, float(rng.uniform(*s.noise_fraction)), latch)


def reach_time_s(plant: Plant, row: int, arm: int, progress: float, resolution_s: float = 1e-3) -> float:
    """When the arm reaches `progress` of release `row`, s after its own release (its latch if never)."""
    horizon = plant.timing.duration_s(row, arm)
    grid = np.arange(0.0, horizon + resolution_s, resolution_s)
    elapsed = np.zeros(grid.shape + (ARMS,))
    elapsed[:, arm] = grid
    reached = np.flatnonzero(plant.timing.progress(row, elapsed)[:, arm] >= progress)
    return float(grid[reached[0]]) if reached.size else float(horizon)


RELEASE_1_STOPS = ("inner_square_incomplete", "geometry_jam")
"""Faults that stop release 1 on every arm (mock.structure.stalled_progress): an obstruction at
INCOMPLETE_PROGRESS, or the jamming structure's own contact. The dynamics plants' timing is the
model's; release 1 moves square 1 alone, which the jamming structure has as the model, so up to
its contact its release is the model's."""


def fault_case(fault: str | None, deployment: Deployment, run: Run, rng: np.random.Generator) -> FaultCase:
    """A fault of class `fault` (None: healthy) at a random place; onset = when the plant first
    departs from its healthy behaviour (a stuck or lagging arm: its release)."""
    s = deployment.scenario
    arm, row = int(rng.integers(ARMS)), int(rng.integers(len(deployment.release_steps)))
    lag, stall = rng.uniform(*s.lag_s), rng.uniform(*s.stall_progress)
    if fault is None or fault == "dropout":
        return FaultCase(fault, row, arm)
    if fault == "stuck_hairpin":
        return FaultCase(fault, row, arm, onset_s=run.release_s[row, arm])
    if fault == "set_stuck":
        return FaultCase(fault, row, arm, onset_s=run.release_s[row].min())
    if fault == "lagging_arm":
        return FaultCase(fault, 0, arm, lag_s=lag, onset_s=run.release_s[0, arm])
    if fault in RELEASE_1_STOPS:
        stop = INCOMPLETE_PROGRESS if fault == "inner_square_incomplete" else float(deployment.jamming_stops[0])
        onset = min(run.release_s[0, a] + reach_time_s(run.plant, 0, a, stop) for a in range(ARMS))
        return FaultCase(fault, 0, arm, stall_progress=stop, onset_s=onset)
    if fault == "coil_jam":
        onset = min(run.release_s[row, a] + reach_time_s(run.plant, row, a, stall) for a in range(ARMS))
        return FaultCase(fault, row, arm, stall_progress=stall, onset_s=onset)
    if fault == "snag":
        onset = run.release_s[row, arm] + reach_time_s(run.plant, row, arm, stall)
        return FaultCase(fault, row, arm, stall_progress=stall, onset_s=onset)
    raise ValueError(f"unknown fault {fault!r}; faults are {FAULTS}")


def true_progress(run: Run, case: FaultCase, row: int, t: np.ndarray) -> np.ndarray:
    """Each arm's fold progress (times, arms) in release `row` at times t (s from its nominal release)."""
    start = run.release_s[row].copy()
    if case.fault == "lagging_arm":
        start[case.arm] += case.lag_s
    if case.fault == "coil_jam" and case.row == row:
        t = np.minimum(t, case.onset_s)
    elapsed = np.maximum(t[:, None] - start, 0.0)
    if case.fault == "snag" and case.row == row:
        elapsed[:, case.arm] = np.maximum(np.minimum(t, case.onset_s) - start[case.arm], 0.0)
    tau = run.plant.timing.progress(row, elapsed)
    if case.fault == "stuck_hairpin" and case.row == row:
        tau[:, case.arm] = 0.0
    if case.fault == "set_stuck" and case.row == row:
        tau[:] = 0.0
    if case.fault in RELEASE_1_STOPS and row == 0:  # the release simulated alone: none frees it
        tau = stalled_progress(tau[:, None, :], np.array([case.stall_progress]))[:, 0, :]
    return tau


def learned_envelopes(deployment: Deployment, setting: Setting, runs: Sequence[Run], predictor: str,
                      row: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per run (latest start, earliest latch, latest latch) of release `row`, after learning from
    the healthy releases before it as the predictor node does (from the plant's latch times)."""
    limits = np.empty((len(runs), 3))
    model = EnvelopeModel(deployment.predictors[predictor], len(deployment.release_steps), setting.envelope)
    for index, run in enumerate(runs):
        seen = {}
        for earlier in range(row):  # a release the envelope calls late teaches nothing, as in the node
            try:
                model.learned_from({**seen, earlier: run.latch_s[earlier]})
            except ValueError:
                continue
            seen[earlier] = run.latch_s[earlier]
        envelope = model.envelope(row, run.release_s[row], model.learned_from(seen))
        limits[index] = envelope.latest_start_s, envelope.earliest_latch_s, envelope.latest_latch_s
    return limits[:, 0], limits[:, 1], limits[:, 2]


@dataclass(frozen=True)
class BatchResult:
    """Per setting: false-alarm episodes of each healthy run, and per fault the latency of each
    run (s from onset; NaN: not detected)."""

    false_alarms: dict[str, np.ndarray]
    latencies: dict[str, dict[str, np.ndarray]]


@dataclass(frozen=True)
class StepRuns:
    """Release `row` of a batch of runs as the monitor sees it: sample stamps (s from the nominal
    release), each run's arm releases (runs, arms), onsets (runs,), the envelope's limits per
    setting (runs,) x 3, and `measured(k)`: the measured values (runs, channels, arms, squares)
    of sample k (noise drawn in sample order: call it once per sample, in order)."""

    row: int
    step_index: int
    t: np.ndarray
    release_s: np.ndarray
    onsets: np.ndarray
    envelopes: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    measured: object


def simulate_step(deployment: Deployment, settings: Sequence[Setting], runs: Sequence[Run],
                  cases: Sequence[FaultCase], row: int, predictor: str, noise_rng: np.random.Generator) -> StepRuns:
    """Release `row` of every run: true progress per arm, through the path, plus bias and noise."""
    s = deployment.scenario
    envelopes = {setting.name: learned_envelopes(deployment, setting, runs, predictor, row) for setting in settings}
    plant_end = max(float(np.max(run.latch_s[row] + run.release_s[row])) for run in runs)
    end = max(plant_end, max(float(limits[2].max()) for limits in envelopes.values())) + s.tail_s
    t = np.arange(-s.lead_s, end, 1.0 / s.rate_hz)
    tau = np.stack([true_progress(run, case, row, t) for run, case in zip(runs, cases)], axis=1)  # (t, runs, arms)
    bias = np.stack([run.plant.bias for run in runs])
    sigma = np.array([run.noise_fraction for run in runs])[:, None, None, None] * SENSOR_NOISE_SPEC[None, :, None, None]
    step_index = deployment.release_steps[row]
    faults = {case.fault for case in cases}
    if "geometry_jam" in faults and len(faults) > 1:
        raise ValueError(f"the jamming structure's runs are simulated apart, got {sorted(faults, key=str)}")
    path = (deployment.jamming_paths if "geometry_jam" in faults else deployment.paths).step(step_index)

    def measured(k: int) -> np.ndarray:
        return path.at(tau[k]) + bias + sigma * noise_rng.standard_normal(bias.shape)

    return StepRuns(row, step_index, t, np.stack([run.release_s[row] for run in runs]),
                    np.array([case.onset_s for case in cases]), envelopes, measured)


def _judge_step(deployment: Deployment, settings: Sequence[Setting],
                step: StepRuns) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Judge a simulated release: per setting each run's latency from onset to its first alarm
    at or after it (s, NaN: none) and its count of alarm episodes (OK → not OK)."""
    runs = len(step.onsets)
    shape = build_shape_judge(deployment.paths, settings[0].monitor)
    progress = {setting.name: ProgressJudge(setting.monitor.progress) for setting in settings}
    first = {setting.name: np.full(runs, np.nan) for setting in settings}
    episodes = {setting.name: np.zeros(runs, dtype=int) for setting in settings}
    alarmed = {setting.name: np.zeros(runs, dtype=bool) for setting in settings}
    for k, now in enumerate(step.t):
        judged = shape.judge(now, step.step_index, step.measured(k))
        released = np.where(now >= step.release_s, step.release_s, np.nan)
        for setting in settings:
            name = setting.name
            output = progress[name].update(now, judged.tau, released, *step.envelopes[name])
            level = judged.level
            for test in output.tests.values():
                level = np.maximum(level, test.level.max(axis=1))
            alarm = level >= _WARN
            episodes[name] += alarm & ~alarmed[name]
            alarmed[name] = alarm
            newly = np.isnan(first[name]) & alarm & (now >= step.onsets)
            first[name][newly] = now
    return {name: (first[name] - step.onsets, episodes[name]) for name in first}


def _stale_latencies(rate_hz: float, onsets: np.ndarray, config: MonitorConfig) -> np.ndarray:
    """Onset to the first sample tick at which the newest measurement before the dropout is
    older than stale_timeout_s (the monitor's STALE)."""
    newest = np.floor(onsets * rate_hz) / rate_hz
    return np.ceil((newest + config.stale_timeout_s) * rate_hz + 1e-9) / rate_hz - onsets


def evaluate_batch(settings: Sequence[Setting], class_name: str, runs: Sequence[int], seed: int,
                   deployment: Deployment) -> BatchResult:
    """Healthy runs and every fault class of plant class `class_name` for the given run indices."""
    plant_class = PLANT_CLASSES[class_name]
    class_index = list(PLANT_CLASSES).index(class_name)
    drawn = [draw_run(deployment, plant_class, class_index, seed, run) for run in runs]
    noise_seed = [seed, class_index, runs[0], len(runs)]
    false_alarms = {setting.name: np.zeros(len(drawn), dtype=int) for setting in settings}
    latencies = {setting.name: {} for setting in settings}
    for fault in (None,) + FAULTS:
        cases = [fault_case(fault, deployment, run, run_generator(seed, class_index, index, "fault"))
                 for run, index in zip(drawn, runs)]
        if fault == "dropout":
            onsets = np.array([run_generator(seed, class_index, index, "fault").uniform(0, 2.0) for index in runs])
            for setting in settings:
                latencies[setting.name][fault] = _stale_latencies(deployment.scenario.rate_hz, onsets, setting.monitor)
            continue
        latency = {setting.name: np.full(len(drawn), np.nan) for setting in settings}
        rows = range(len(deployment.release_steps)) if fault is None else sorted({case.row for case in cases})
        for row in rows:
            members = [i for i, case in enumerate(cases) if fault is None or case.row == row]
            step = simulate_step(deployment, settings, [drawn[i] for i in members], [cases[i] for i in members],
                                 row, plant_class.predictor_level, np.random.default_rng(noise_seed + [row]))
            judged = _judge_step(deployment, settings, step)
            for name, (first, count) in judged.items():
                if fault is None:
                    false_alarms[name][members] += count
                else:
                    latency[name][members] = first
        if fault is not None:
            for name in latency:
                latencies[name][fault] = latency[name]
    return BatchResult(false_alarms, latencies)


def sweep_settings(base: Setting = Setting("default")) -> list[Setting]:
    """The settings charted: `base` ("default"), then the envelope's width (slowest = 1/fastest),
    the symmetry limits and the stall time, one at a time, named "<series>=<value>"."""
    settings = [base]
    for slowest in (1.25, 1.5, 3.0, 4.0):
        settings.append(Setting(f"envelope slowest={slowest:g}", base.monitor,
                                replace(base.envelope, slowest=slowest, fastest=1 / slowest)))
    limits = base.monitor.progress
    for lag in (0.06, 0.09, 0.18, 0.25):
        settings.append(Setting(f"symmetry lag={lag:g}", replace(
            base.monitor, progress=replace(limits, lag_s=lag, lag_fraction=lag)), base.envelope))
    for stall in (0.1, 0.15, 0.35, 0.5):
        settings.append(Setting(f"stall s={stall:g}", replace(base.monitor, progress=replace(limits, stall_s=stall)),
                                base.envelope))
    return settings


def _evaluate_batch_task(task) -> BatchResult:
    """evaluate_batch in a worker process, which builds its own Deployment (not picklable)."""
    settings, class_name, runs, seed, scenario, files = task
    return evaluate_batch(settings, class_name, runs, seed, Deployment(scenario, *files))


def _figures(false_alarms: np.ndarray, latencies: dict[str, np.ndarray]) -> dict:
    faults = {}
    for fault in FAULTS:
        latency = latencies[fault]
        detected = latency[np.isfinite(latency)]
        faults[fault] = {
            "detected_fraction": float(detected.size / latency.size),
            "latency_median_s": float(np.median(detected)) if detected.size else None,
            "latency_p95_s": float(np.percentile(detected, 95)) if detected.size else None,
        }
    return {"false_alarm_rate": float(false_alarms.mean()), "false_alarms": int(false_alarms.sum()),
            "faults": faults}


def evaluate(settings: Sequence[Setting], runs: int, seed: int = 0, workers: int = 2,
             deployment: Deployment | None = None, classes: Sequence[str] = tuple(PLANT_CLASSES)) -> dict:
    """The evaluation as plain data: `detectors` (per setting over every plant class: name,
    detectors, false_alarm_rate (episodes per healthy run), false_alarms, faults: {fault:
    detected_fraction, latency_median_s, latency_p95_s}), `default` (the entry named "default",
    or the first), `plant_classes` (per class, the same figures per setting) and `runs` (per class)."""
    if runs < 1 or workers < 1:
        raise ValueError(f"runs = {runs} and workers = {workers} must be >= 1")
    names = [setting.name for setting in settings]
    if not names or len(set(names)) != len(names):
        raise ValueError(f"settings need one or more distinct names, got {names}")
    unknown = set(classes) - set(PLANT_CLASSES)
    if unknown or not classes:
        raise ValueError(f"plant classes {sorted(unknown)} unknown; classes are {list(PLANT_CLASSES)}")
    deployment = deployment or Deployment()
    batch_size = math.ceil(runs / workers)
    tasks = [(list(settings), name, range(start, min(start + batch_size, runs)), seed, deployment.scenario,
              deployment.files) for name in classes for start in range(0, runs, batch_size)]
    if workers == 1:
        batches = [evaluate_batch(task[0], task[1], task[2], seed, deployment) for task in tasks]
    else:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            batches = pool.map(_evaluate_batch_task, tasks)
    by_class = {name: [batch for task, batch in zip(tasks, batches) if task[1] == name] for name in classes}

    def gather(batches_of, setting):
        false_alarms = np.concatenate([batch.false_alarms[setting.name] for batch in batches_of])
        latencies = {fault: np.concatenate([batch.latencies[setting.name][fault] for batch in batches_of])
                     for fault in FAULTS}
        return _figures(false_alarms, latencies)

    entries = [{"name": setting.name, "detectors": list(setting.monitor.detectors) + ["progress"],
                "envelope_slowest": setting.envelope.slowest, **gather(batches, setting)} for setting in settings]
    plant_classes = {name: {setting.name: gather(by_class[name], setting) for setting in settings} for name in classes}
    default = next((entry for entry in entries if entry["name"] == "default"), entries[0])
    return {"runs": runs, "seed": seed, "detectors": entries, "default": default, "plant_classes": plant_classes}
