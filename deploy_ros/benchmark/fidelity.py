"""Model no more than a scene needs: pick the cheapest fidelity level that meets its accuracy.

The levels differ in physics, each adding one effect to the one before: "nominal-path" (the
kinematic path at the timeline's smoothstep timing), "one-dof" (the released squares share one
fold progress, dynamics of dynamics.model), "dof-per-square" (each released square its own
progress, coupled by the z-stacking and the tension-only cords, dynamics.coupled),
"cord-tension" (plus the cord retractor's pull) and "per-arm" (plus each of the four arms with its own properties, drawn
around the nominal with ARM_SCATTER: the most faithful level, the yardstick). Each level is
measured against it on the scene's workload: cost = CPU time (time.process_time) of the
integrations plus the configurations at the scene's rate; error = worst key-point coordinate
error (at equal time if the scene needs timing, at equal mean progress of the released squares
otherwise) and worst latch-time error over the arms.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping

import numpy as np
import yaml

from ..dynamics.coupled import build_coupled_model, integrate_coupled
from ..dynamics.integrate import DEFAULT_DYNAMICS_METHOD, dynamics_method, latch_time_error
from ..dynamics.model import build_step_model
from ..dynamics.properties import PROTOTYPE, PrototypeProperties
from ..kinematics.module import Module, module_from_progress, scheme_progress
from ..model.files import config_path
from ..model.structure import ARMS
from ..prediction.timeline import smoothstep

DEFAULT_SCENES = config_path("scenes.yaml")
NOMINAL_RELEASE_S = 2.0
"""The timeline's nominal release duration (the predictor's release_duration_s default)."""
PATH_SAMPLES = 101
"""Mean-progress values a path-only scene compares configurations at, per release step."""


@dataclass(frozen=True)
class Scene:
    """What a use of the model needs: key-point accuracy, latch-time accuracy (None: timing does
    not matter), and the rate it samples configurations at."""

    name: str
    description: str
    position_tolerance_m: float
    timing_tolerance_s: float | None
    rate_hz: float


def load_scenes(path: str | Path = DEFAULT_SCENES) -> list[Scene]:
    """Scenes of a scene file (config/scenes.yaml); ValueError naming the scene and key at fault."""
    try:
        document = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ValueError(f"cannot read scene file {path}: {error}") from None
    entries = (document or {}).get("scenes") if isinstance(document, dict) else None
    if not isinstance(entries, dict) or not entries:
        raise ValueError(f"{path}: needs a non-empty `scenes` mapping")
    scenes = []
    for name, entry in entries.items():
        entry = entry if isinstance(entry, dict) else {}
        for key in ("position_tolerance_m", "rate_hz"):
            value = entry.get(key)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0):
                raise ValueError(f"{path}: scene {name}: {key} must be a number > 0, got {value!r}")
        timing = entry.get("timing_tolerance_s")
        if timing is not None and not (isinstance(timing, (int, float)) and math.isfinite(timing) and timing > 0):
            raise ValueError(f"{path}: scene {name}: timing_tolerance_s must be > 0 or null, got {timing!r}")
        scenes.append(Scene(str(name), str(entry.get("description", "")), float(entry["position_tolerance_m"]),
                            None if timing is None else float(timing), float(entry["rate_hz"])))
    return scenes


@dataclass(frozen=True)
class FidelityLevel:
    """One way to predict the deployment: `physics` is what it models ("path", "one-dof",
    "per-square"); `retractor` adds the cord retractor, `per_arm` the arms' own properties."""

    name: str
    physics: str
    retractor: bool = False
    per_arm: bool = False


LEVELS = (  # least faithful first, each adding one effect
    FidelityLevel("nominal-path", "path"),
    FidelityLevel("one-dof", "one-dof"),
    FidelityLevel("dof-per-square", "per-square"),
    FidelityLevel("cord-tension", "per-square", retractor=True),
    FidelityLevel("per-arm", "per-square", retractor=True, per_arm=True),
)
FULL_MODEL = LEVELS[-1]
ARM_SCATTER: Mapping[str, float] = {
    # Arm to arm, within one build: strips cut from one laminate batch, connectors from one
    # print run. Nominal guesses, a few percent, wider for the damping nobody measured.
    "laminate_thickness_m": 0.05,
    "laminate_bending_modulus_pa": 0.05,
    "connector_mass_kg": 0.10,
    "hinge_damping_nms_per_rad": 0.30,
}
"""Half-width of each property's arm-to-arm scatter, relative to its value (uniform)."""
ARM_SEED = 0
"""Seed of the arms' draws, so that every run measures against the same yardstick."""


def arm_properties(base: PrototypeProperties = PROTOTYPE, seed: int = ARM_SEED,
                   scatter: Mapping[str, float] = ARM_SCATTER) -> tuple[PrototypeProperties, ...]:
    """The four arms' properties: each of `scatter` drawn within (1 +/- scatter) of `base`."""
    rng = np.random.default_rng(seed)
    return tuple(replace(base, **{name: getattr(base, name) * (1 + rng.uniform(-width, width))
                                  for name, width in scatter.items()}) for _ in range(ARMS))


def arm_of_half_strip() -> np.ndarray:
    """The arm (the diagonal at 45 + 90 a deg) each of the eight half-strips of symmetry_copies
    belongs to: a half-strip and its mirror across that diagonal are one arm."""
    return np.array([(quarter - mirror) % ARMS for quarter in range(4) for mirror in (0, 1)])


def symmetry_copies() -> np.ndarray:
    """(8, 3, 3) maps from the half-strip frame to each half-strip's place: rotations by 90 deg
    about the central axis, each with and without the mirror y -> -y of the strip mid-plane."""
    copies = []
    for quarter in range(4):
        c, s = np.cos(quarter * np.pi / 2), np.sin(quarter * np.pi / 2)
        rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        copies += [rotation, rotation @ np.diag([1.0, -1.0, 1.0])]
    return np.array(copies)


def structure_points(module: Module, partial: np.ndarray, full: np.ndarray) -> np.ndarray:
    """Key points of all eight half-strips of every square, (samples, 8, N, 8, 3), from each
    arm's per-square fold progress (samples, arms, N): each arm computed once and mapped onto
    its two half-strips."""
    points = module_from_progress(module, partial, full).points  # (samples, arms, N, 8, 3)
    return np.einsum("hij,shnkj->shnki", symmetry_copies(), points[:, arm_of_half_strip()])


@dataclass(frozen=True)
class StepPrediction:
    """A level's prediction of one release step for every arm."""

    progress: object  # elapsed s (samples,) -> released squares' progress (samples, arms, dof)
    latch_s: np.ndarray  # (arms,)
    duration_s: float  # when the last arm's history ends


def _predict_step(level: FidelityLevel, module: Module, scheme, step: int,
                  arms: tuple[PrototypeProperties, ...]) -> StepPrediction:
    dof = len(scheme[step].squares)
    if level.physics == "path":
        def progress(t):
            return np.repeat(smoothstep(np.asarray(t) / NOMINAL_RELEASE_S)[:, None, None], ARMS, 1).repeat(dof, 2)
        return StepPrediction(progress, np.full(ARMS, NOMINAL_RELEASE_S), NOMINAL_RELEASE_S)
    if level.physics == "one-dof":
        history = dynamics_method(DEFAULT_DYNAMICS_METHOD).integrate(build_step_model(module, scheme, step, arms[0]))

        def progress(t):
            return np.repeat(history.progress(t)[:, None, None], ARMS, 1).repeat(dof, 2)
        return StepPrediction(progress, np.full(ARMS, history.time_to_latch_s), float(history.t[-1]))
    distinct = arms if level.per_arm else arms[:1]
    histories = [integrate_coupled(build_coupled_model(module, scheme, step, properties, retractor=level.retractor))
                 for properties in distinct]
    histories = histories * (ARMS // len(histories))

    def progress(t):
        return np.stack([h.progress(t) for h in histories], axis=1)
    return StepPrediction(progress, np.array([h.time_to_latch_s for h in histories]),
                          max(float(h.t[-1]) for h in histories))


def predict(level: FidelityLevel, module: Module, scheme, properties: PrototypeProperties = PROTOTYPE
            ) -> list[StepPrediction]:
    """Every release step as the level predicts it."""
    arms = arm_properties(properties) if level.per_arm else (properties,) * ARMS
    return [_predict_step(level, module, scheme, step, arms) for step in range(len(scheme))]


def _per_square(module: Module, scheme, step: int, released: np.ndarray):
    """Per-square (partial, full) progress (samples, arms, N) from the released squares' (samples, arms, dof)."""
    partial, full = (np.broadcast_to(v, released.shape[:2] + v.shape).copy()
                     for v in scheme_progress(module, scheme, step, 0.0))
    for column, square in enumerate(sorted(scheme[step].squares)):
        (full if square in scheme[step].full else partial)[..., square - 1] = released[..., column]
    return partial, full


def _at_mean_progress(prediction: StepPrediction, samples: int) -> np.ndarray:
    """Released progress (samples, arms, dof) at evenly spaced mean progress of the released squares."""
    t = np.linspace(0.0, prediction.duration_s, 2001)
    released = prediction.progress(t)  # (t, arms, dof)
    mean = np.maximum.accumulate(released.mean(axis=-1), axis=0)
    target = np.linspace(0.0, 1.0, samples)
    index = np.array([[min(np.searchsorted(mean[:, arm], tau), t.size - 1) for arm in range(ARMS)] for tau in target])
    return released[index, np.arange(ARMS)[None, :]]


@dataclass(frozen=True)
class LevelMeasurement:
    """A level's cost on a scene's workload and its errors against the full model."""

    level: str
    cost_s: float
    position_error_m: float
    timing_error_s: float

    def meets(self, scene: Scene) -> bool:
        """True if the level is accurate enough for the scene."""
        timing_ok = scene.timing_tolerance_s is None or self.timing_error_s <= scene.timing_tolerance_s
        return timing_ok and self.position_error_m <= scene.position_tolerance_m


HORIZON_MARGIN = 1.2
"""Each step is sampled to this multiple of the later of its latch and the nominal duration."""


def _workload(module: Module, scheme, predictions: list[StepPrediction], scene: Scene, horizons) -> list[np.ndarray]:
    """The scene's configurations of every step: at its rate (timed scenes) or at even mean progress."""
    points = []
    for step, (prediction, horizon) in enumerate(zip(predictions, horizons)):
        if scene.timing_tolerance_s is None:
            released = _at_mean_progress(prediction, PATH_SAMPLES)
        else:
            released = prediction.progress(np.arange(0.0, horizon, 1.0 / scene.rate_hz))
        points.append(structure_points(module, *_per_square(module, scheme, step, released)))
    return points


def measure_levels(module: Module, scheme, scenes: list[Scene], properties: PrototypeProperties = PROTOTYPE,
                   repeats: int = 3) -> dict[str, list[LevelMeasurement]]:
    """Per scene, every level's cost (CPU time, best of `repeats`) and errors against the full
    model, in LEVELS order. A level's integrations are timed once and shared by the scenes."""
    predicted, integration_cost = {}, {}
    for level in LEVELS:
        cost = math.inf
        for _ in range(repeats):
            start = time.process_time()
            predicted[level.name] = predict(level, module, scheme, properties)
            cost = min(cost, time.process_time() - start)
        integration_cost[level.name] = cost
    reference = predicted[FULL_MODEL.name]
    horizons = [HORIZON_MARGIN * max(NOMINAL_RELEASE_S, step.duration_s) for step in reference]
    result = {}
    for scene in scenes:
        workloads, rows = {}, []
        for level in LEVELS:
            cost = math.inf
            for _ in range(repeats):
                start = time.process_time()
                workloads[level.name] = _workload(module, scheme, predicted[level.name], scene, horizons)
                cost = min(cost, time.process_time() - start)
            rows.append((level.name, integration_cost[level.name] + cost))
        measurements = []
        for name, cost in rows:
            position = max(float(np.max(abs(p - q))) for p, q in zip(workloads[name], workloads[FULL_MODEL.name]))
            timing = max(latch_time_error(float(t), float(r)) for step, ref in zip(predicted[name], reference)
                         for t, r in zip(step.latch_s, ref.latch_s))
            measurements.append(LevelMeasurement(name, cost, position, timing))
        result[scene.name] = measurements
    return result


def select_fidelity(scene: Scene, measurements: list[LevelMeasurement]) -> LevelMeasurement:
    """The lowest level (in LEVELS order) that meets the scene; the full model meets every scene
    by construction (it is the yardstick)."""
    return next(m for m in measurements if m.meets(scene) or m.level == FULL_MODEL.name)


def scene_report(module: Module, scheme, scenes: list[Scene], properties: PrototypeProperties = PROTOTYPE,
                 repeats: int = 3) -> list[dict]:
    """Per scene: every level measured, the one selected, and the cost saved against the full model."""
    measured = measure_levels(module, scheme, scenes, properties, repeats)
    report = []
    for scene in scenes:
        measurements = measured[scene.name]
        chosen = select_fidelity(scene, measurements)
        full = next(m for m in measurements if m.level == FULL_MODEL.name)
        report.append({"scene": scene.name, "description": scene.description,
                       "position_tolerance_m": scene.position_tolerance_m,
                       "timing_tolerance_s": scene.timing_tolerance_s, "rate_hz": scene.rate_hz,
                       "selected": chosen.level, "cost_s": chosen.cost_s, "full_model_cost_s": full.cost_s,
                       "cost_saved_factor": full.cost_s / chosen.cost_s,
                       "levels": [vars(m) | {"meets": m.meets(scene), "cost_ratio": m.cost_s / full.cost_s}
                                  for m in measurements]})
    return report
