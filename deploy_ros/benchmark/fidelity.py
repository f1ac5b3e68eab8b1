"""Model no more than a scene needs: every level measured against the reference, per environment,
and the cheapest level meeting each scene's tolerances.

Per environment (and, where it has the retractor, without it too), every level of
dynamics.levels predicts every release; its cost is the CPU time (time.process_time, best of the
repeats) of those predictions, its errors are against the reference in the same environment: the
latch of every released square, the key points at equal time (sampled at 50 Hz) and on the path
(at equal mean progress of the released squares). The reference's strip continuity is measured on
its own configurations, its energy balance and, under a retractor, the pull's check per release.
Per scene, a level's cost adds the configurations at the scene's rate, and it meets the scene
when its errors are within the scene's tolerances and its prediction is credible.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..dynamics.energy import release_balance
from ..dynamics.environment import Environment
from ..dynamics.integrate import latch_time_error
from ..dynamics.levels import LEVEL_NAMES, LEVELS, NOMINAL_RELEASE_S, REFERENCE, StepPrediction, predict, predict_step
from ..dynamics.properties import PROTOTYPE, PrototypeProperties
from ..dynamics.scenes import Scene
from ..kinematics.module import Module, module_from_progress, release_progress

PATH_SAMPLES = 101
"""Mean-progress values a path-only comparison takes per release step."""
TIMED_RATE_HZ = 50.0
"""Rate of the equal-time comparison every level's summary reports."""
HORIZON_MARGIN = 1.2
"""Each step is sampled to this multiple of the later of its reference end and the nominal duration."""


def strip_continuity_m(half_points: np.ndarray, mirror_points: np.ndarray | None = None) -> float:
    """The largest gap (m) between a strip's two halves at its mid-plane y = 0: points A and F of
    one half-strip (..., 8, 3) against those of the other half (given as the same half-strip
    frame's configuration; None: the body is symmetric, the other half is its mirror across y = 0)."""
    ends = half_points[..., [0, 5], :]  # A, F
    if mirror_points is None:
        other = ends * np.array([1.0, -1.0, 1.0])
    else:
        other = mirror_points[..., [0, 5], :] * np.array([1.0, -1.0, 1.0])
    return float(np.max(np.linalg.norm(ends - other, axis=-1), initial=0.0))


def configurations(module: Module, scheme, step: int, released: np.ndarray) -> np.ndarray:
    """Key points (samples, N, 8, 3) of step `step` with its squares at progress (samples, squares)."""
    return module_from_progress(module, *release_progress(module, scheme, step, released)).points


def on_path(prediction: StepPrediction, samples: int = PATH_SAMPLES) -> np.ndarray:
    """Released progress (samples, squares) at evenly spaced mean progress of the released
    squares, up to the mean the release ends at."""
    end = float(prediction.progress(prediction.duration_s).mean())
    return prediction.at_mean_progress(np.linspace(0.0, end, samples))


@dataclass(frozen=True)
class LevelRun:
    """A level's predictions of every release in one environment and their CPU cost."""

    level: str
    environment: str
    predictions: list[StepPrediction]
    cpu_s: float


def run_levels(module: Module, scheme, environment: Environment, properties: PrototypeProperties = PROTOTYPE,
               repeats: int = 3) -> dict[str, LevelRun]:
    """Every level's predictions in `environment`, each timed best of `repeats`."""
    runs = {}
    for level in LEVEL_NAMES:
        cost, predictions = math.inf, None
        for _ in range(repeats):
            start = time.process_time()
            predictions = predict(level, module, scheme, properties, environment)
            cost = min(cost, time.process_time() - start)
        runs[level] = LevelRun(level, environment.label, predictions, cost)
    return runs


def _horizons(reference: LevelRun) -> list[float]:
    return [HORIZON_MARGIN * max(NOMINAL_RELEASE_S, min(step.duration_s, 10.0)) for step in reference.predictions]


def _positions(module, scheme, run: LevelRun, rate_hz: float | None, horizons) -> list[np.ndarray]:
    """The level's key points per step: at `rate_hz` up to each horizon, or on the path (None)."""
    points = []
    for step, (prediction, horizon) in enumerate(zip(run.predictions, horizons)):
        released = on_path(prediction) if rate_hz is None else prediction.progress(np.arange(0.0, horizon, 1.0 / rate_hz))
        points.append(configurations(module, scheme, step, released))
    return points


def _worst(points, reference_points) -> float:
    return max(float(np.max(np.abs(p - q))) for p, q in zip(points, reference_points))


def latch_error_s(run: LevelRun, reference: LevelRun) -> float:
    """The worst latch-time error of any released square of any release."""
    return max(latch_time_error(t, r) for step, ref in zip(run.predictions, reference.predictions)
               for t, r in zip(step.latch_s, ref.latch_s))


def environment_summary(module: Module, scheme, runs: dict[str, LevelRun]) -> dict:
    """Per level: cost, every release's latches, credibility, pull check and energy balance,
    and the errors against the reference; and the reference's strip continuity."""
    reference = runs[REFERENCE]
    horizons = _horizons(reference)
    timed_ref, path_ref = (_positions(module, scheme, reference, rate, horizons) for rate in (TIMED_RATE_HZ, None))
    levels = []
    for level, run in runs.items():
        releases = []
        for j, prediction in enumerate(run.predictions):
            balance = release_balance(prediction)
            releases.append({
                "release": j + 1, "squares": list(prediction.squares), "latch_s": list(prediction.latch_s),
                "jammed": prediction.jammed, "credible": prediction.credible,
                "pull": None if prediction.pull is None else {
                    "valid": prediction.pull.valid, "peak_moment_nm": prediction.pull.peak_moment_nm,
                    "squares": [vars(square) for square in prediction.pull.squares]},
                "energy": None if balance is None else balance.as_dict()})
        levels.append({"level": level, "physics": next(lvl.physics for lvl in LEVELS if lvl.name == level),
                       "cpu_s": run.cpu_s, "releases": releases,
                       "latch_error_s": latch_error_s(run, reference),
                       "position_error_at_equal_time_m": _worst(_positions(module, scheme, run, TIMED_RATE_HZ, horizons),
                                                                timed_ref),
                       "position_error_on_path_m": _worst(_positions(module, scheme, run, None, horizons), path_ref)})
    continuity = max(strip_continuity_m(p) for p in timed_ref)
    return {"environment": reference.environment, "levels": levels, "reference_strip_continuity_m": continuity}


@dataclass(frozen=True)
class LevelMeasurement:
    """A level's cost on a scene's workload and its errors against the reference."""

    level: str
    cost_s: float
    position_error_m: float
    timing_error_s: float
    credible: bool

    def meets(self, scene: Scene) -> bool:
        """True if the level is accurate enough for the scene, and credible."""
        timing_ok = scene.timing_tolerance_s is None or self.timing_error_s <= scene.timing_tolerance_s
        return self.credible and timing_ok and self.position_error_m <= scene.position_tolerance_m


def measure_scene(module: Module, scheme, scene: Scene, runs: dict[str, LevelRun], repeats: int = 3
                  ) -> list[LevelMeasurement]:
    """Every level on the scene's workload, in LEVEL_NAMES order."""
    reference = runs[REFERENCE]
    horizons = _horizons(reference)
    rate = None if scene.timing_tolerance_s is None else scene.rate_hz
    workloads, costs = {}, {}
    for level, run in runs.items():
        costs[level] = math.inf
        for _ in range(repeats):
            start = time.process_time()
            workloads[level] = _positions(module, scheme, run, rate, horizons)
            costs[level] = min(costs[level], time.process_time() - start)
    return [LevelMeasurement(level, run.cpu_s + costs[level], _worst(workloads[level], workloads[REFERENCE]),
                             latch_error_s(run, reference), all(p.credible for p in run.predictions))
            for level, run in runs.items()]


def select_level(scene: Scene, measurements: list[LevelMeasurement]) -> LevelMeasurement:
    """The cheapest (lowest) level that meets the scene; the reference when none does."""
    return next((m for m in measurements if m.meets(scene)), next(m for m in measurements if m.level == REFERENCE))


def fidelity_report(module: Module, scheme, scenes: list[Scene], properties: PrototypeProperties = PROTOTYPE,
                    repeats: int = 3) -> dict:
    """Per environment the levels' summary (environment_summary); per scene every level measured,
    the one the selection gives, the table's and whether they agree."""
    environments = []
    for scene in scenes:
        for where in (scene.environment, scene.environment.without_retractor()):
            if where not in environments:
                environments.append(where)
    runs = {where.label: run_levels(module, scheme, where, properties, repeats) for where in environments}
    rows = []
    for scene in scenes:
        measured = measure_scene(module, scheme, scene, runs[scene.environment.label], repeats)
        chosen = select_level(scene, measured)
        reference = next(m for m in measured if m.level == REFERENCE)
        rows.append({"scene": scene.name, "description": scene.description, "environment": scene.environment.label,
                     "consumers": list(scene.consumers), "position_tolerance_m": scene.position_tolerance_m,
                     "timing_tolerance_s": scene.timing_tolerance_s, "rate_hz": scene.rate_hz,
                     "selected": chosen.level, "table_level": scene.level, "agrees": chosen.level == scene.level,
                     "credible": chosen.credible,
                     "cost_s": chosen.cost_s, "reference_cost_s": reference.cost_s,
                     "cost_saved_factor": reference.cost_s / chosen.cost_s,
                     "levels": [vars(m) | {"meets": m.meets(scene), "cost_ratio": m.cost_s / reference.cost_s}
                                for m in measured]})
    return {"environments": [environment_summary(module, scheme, runs[where.label]) for where in environments],
            "scenes": rows}


RETRACTOR_TENSIONS_N = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0)
"""Star tensions the retractor sweep takes, over the paper's "less than 4 N"."""


def retractor_sweep(module: Module, scheme, environment: Environment, properties: PrototypeProperties = PROTOTYPE,
                    tensions=RETRACTOR_TENSIONS_N) -> list[dict]:
    """The last release at the reference with the retractor's star tension over `tensions` (its
    flat tension keeping the nominal flat/star ratio): each square's latch and the pull's check."""
    ratio = properties.retractor_tension_flat_n / properties.retractor_tension_star_n
    step = len(scheme) - 1
    rows = []
    for tension in tensions:
        pulled = replace(properties, retractor_tension_star_n=tension, retractor_tension_flat_n=ratio * tension)
        prediction = predict_step(REFERENCE, module, scheme, step, pulled, environment)
        rows.append({"tension_star_n": tension, "tension_flat_n": ratio * tension, "squares": list(prediction.squares),
                     "latch_s": list(prediction.latch_s), "valid": prediction.pull.valid,
                     "fold_moment_ratio": [s.fold_moment_ratio for s in prediction.pull.squares],
                     "batten_moment_ratio": [s.batten_moment_ratio for s in prediction.pull.squares]})
    return rows
