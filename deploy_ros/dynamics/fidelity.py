"""Model no more than a scene needs: pick the cheapest fidelity level that meets its accuracy.

Levels differ in two ways. Symmetry: "eighth" computes one half-strip per square loop and maps
it onto all eight by the structure's 4-fold and mirror symmetry (as the paper's 1/8 FE model
does); "full" computes all eight half-strips of every square, and one dynamics solve for each.
Timing: "nominal" is the kinematic path at the plan's smoothstep profile (enough where only the
sequence of configurations matters), "dynamics" integrates each release step. The full model is
full symmetry with the reference dynamics. Each level is measured against it on the scene's
workload: every release step sampled at the scene's rate, cost = wall time of timing plus
configurations; error = worst key-point error (at equal time if the scene needs timing, at equal
progress otherwise) and worst latch-time error.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..kinematics.module import Module, module_from_progress, scheme_progress
from ..model.files import config_path
from ..prediction.plan import smoothstep
from .integrate import REFERENCE_DYNAMICS, DynamicsMethod, event_located, latch_time_error
from .model import build_step_model
from .properties import PROTOTYPE, PrototypeProperties

DEFAULT_SCENES = config_path("scenes.yaml")
NOMINAL_RELEASE_S = 2.0
"""The plan's nominal release duration (the predictor's release_duration_s default)."""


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
    """One way to predict the deployment: symmetry "eighth" or "full"; timing from a dynamics
    method, or the nominal profile when `dynamics` is None."""

    name: str
    symmetry: str
    dynamics: DynamicsMethod | None


FULL_MODEL = FidelityLevel("full-model", "full", REFERENCE_DYNAMICS)
LEVELS = (  # lowest fidelity first
    FidelityLevel("kinematics-eighth", "eighth", None),
    FidelityLevel("kinematics-full", "full", None),
    FidelityLevel("dynamics-eighth-rtol1e-3", "eighth", DynamicsMethod("rk45-1e-3", "RK45 rtol 1e-3", event_located("RK45", 1e-3))),
    FidelityLevel("dynamics-eighth-rtol1e-8", "eighth", DynamicsMethod("rk45-1e-8", "RK45 rtol 1e-8", event_located("RK45", 1e-8))),
    FULL_MODEL,
)
HALF_STRIPS = 8
"""Half-strips per square loop: 4 strips, each mirror-symmetric about its mid-plane."""


def symmetry_copies() -> np.ndarray:
    """(8, 3, 3) maps from the half-strip frame to each half-strip's place: rotations by 90 deg
    about the central axis, each with and without the mirror y -> -y of the strip mid-plane."""
    copies = []
    for quarter in range(4):
        c, s = np.cos(quarter * np.pi / 2), np.sin(quarter * np.pi / 2)
        rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        copies += [rotation, rotation @ np.diag([1.0, -1.0, 1.0])]
    return np.array(copies)


def structure_points(module: Module, scheme, step: int, progress: np.ndarray, symmetry: str) -> np.ndarray:
    """Key points of all eight half-strips of every square, (samples, 8, N, 8, 3), at progress
    values of release step `step`: computed once and mapped ("eighth") or computed for each ("full")."""
    copies = symmetry_copies()
    if symmetry == "eighth":
        points = module_from_progress(module, *scheme_progress(module, scheme, step, progress)).points
        return np.einsum("hij,snkj->shnki", copies, points)
    if symmetry != "full":
        raise ValueError(f"symmetry must be 'eighth' or 'full', got {symmetry!r}")
    each = np.repeat(np.asarray(progress, dtype=float)[:, None], HALF_STRIPS, axis=1)
    points = module_from_progress(module, *scheme_progress(module, scheme, step, each)).points
    return np.einsum("hij,shnkj->shnki", copies, points)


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


def _predict(level: FidelityLevel, module: Module, scheme, models, scene: Scene, horizons):
    """(key points per step, latch time per step) of a level on the scene's workload."""
    points, latch = [], []
    for step, (model, horizon) in enumerate(zip(models, horizons)):
        times = np.arange(0.0, horizon, 1.0 / scene.rate_hz)
        if level.dynamics is None:
            progress = smoothstep(times / NOMINAL_RELEASE_S)
            latch.append(NOMINAL_RELEASE_S)
        else:
            # The full model gives every half-strip its own degree of freedom: eight solves.
            for _ in range(1 if level.symmetry == "eighth" else HALF_STRIPS):
                history = level.dynamics.integrate(model)
            progress = history.progress(times)
            latch.append(history.time_to_latch_s)
        if scene.timing_tolerance_s is None:
            progress = np.linspace(0.0, 1.0, times.size)  # only the path matters: compare at equal progress
        points.append(structure_points(module, scheme, step, progress, level.symmetry))
    return points, latch


def measure_levels(module: Module, scheme, scene: Scene, properties: PrototypeProperties = PROTOTYPE,
                   repeats: int = 3) -> list[LevelMeasurement]:
    """Every level's cost (best of `repeats` runs) and errors against the full model on the
    scene's workload, in LEVELS order."""
    models = [build_step_model(module, scheme, step, properties) for step in range(len(scheme))]
    horizons = [HORIZON_MARGIN * max(NOMINAL_RELEASE_S, REFERENCE_DYNAMICS.integrate(model).t[-1]) for model in models]
    results = {}
    for level in LEVELS:
        cost = math.inf
        for _ in range(repeats):
            start = time.perf_counter()
            points, latch = _predict(level, module, scheme, models, scene, horizons)
            cost = min(cost, time.perf_counter() - start)
        results[level.name] = (points, latch, cost)
    full_points, full_latch, _ = results[FULL_MODEL.name]
    measurements = []
    for name, (points, latch, cost) in results.items():
        position = max(float(np.max(abs(p - q))) for p, q in zip(points, full_points))
        timing = max(latch_time_error(t, reference) for t, reference in zip(latch, full_latch))
        measurements.append(LevelMeasurement(name, cost, position, timing))
    return measurements


def select_fidelity(scene: Scene, measurements: list[LevelMeasurement]) -> LevelMeasurement:
    """The lowest level (in LEVELS order) that meets the scene; the full model meets every scene
    by construction (it is the yardstick)."""
    return next(m for m in measurements if m.meets(scene) or m.level == FULL_MODEL.name)


def scene_report(module: Module, scheme, scenes: list[Scene], properties: PrototypeProperties = PROTOTYPE,
                 repeats: int = 3) -> list[dict]:
    """Per scene: every level measured, the one selected, and the cost saved against the full model."""
    report = []
    for scene in scenes:
        measurements = measure_levels(module, scheme, scene, properties, repeats)
        chosen = select_fidelity(scene, measurements)
        full = next(m for m in measurements if m.level == FULL_MODEL.name)
        report.append({"scene": scene.name, "description": scene.description,
                       "position_tolerance_m": scene.position_tolerance_m,
                       "timing_tolerance_s": scene.timing_tolerance_s, "rate_hz": scene.rate_hz,
                       "selected": chosen.level, "cost_s": chosen.cost_s, "full_model_cost_s": full.cost_s,
                       "cost_saved_factor": full.cost_s / chosen.cost_s,
                       "levels": [vars(m) | {"meets": m.meets(scene)} for m in measurements]})
    return report
