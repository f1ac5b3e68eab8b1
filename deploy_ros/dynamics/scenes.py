"""The scene table (config/scenes.yaml): what each use of the release model needs, in which
environment, and the level it uses.

A scene is one use: its tolerances on the key points (m) and on the latch times (s; None: the
sequence of configurations matters, not when), the rate it samples configurations at, its
environment (dynamics.environment), the consumers that take their level from it and that level.
The level is the cheapest meeting the tolerances against the reference (deploy_ros.benchmark
.fidelity measures it; a test re-runs the selection and fails if the table says otherwise).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from .environment import ENVIRONMENTS, Environment, environment
from .levels import check_level
from ..model.files import config_path
from ..model.validation import is_finite_number

DEFAULT_SCENES = config_path("scenes.yaml")
CONSUMERS = ("predictor", "envelope", "structure_simulator", "figures")
"""What takes its level from the table: the predictor's stream, the predictor's latch-time envelope
for the monitor, the structure simulator's dynamics timing and `deploy-ros figures`."""


@dataclass(frozen=True)
class Scene:
    """One use of the model (see the module docstring)."""

    name: str
    description: str
    position_tolerance_m: float
    timing_tolerance_s: float | None
    rate_hz: float
    environment: Environment
    level: str
    consumers: tuple[str, ...]


def _positive(path, name, key, value) -> float:
    if not (is_finite_number(value) and value > 0):
        raise ValueError(f"{path}: scene {name}: {key} must be a number > 0, got {value!r}")
    return float(value)


def load_scenes(path: str | Path = DEFAULT_SCENES) -> list[Scene]:
    """Scenes of a scene file; ValueError naming the scene and key at fault."""
    try:
        document = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ValueError(f"cannot read scene file {path}: {error}") from None
    entries = (document or {}).get("scenes") if isinstance(document, dict) else None
    if not isinstance(entries, dict) or not entries:
        raise ValueError(f"{path}: needs a non-empty `scenes` mapping")
    scenes, claimed = [], {}
    for name, entry in entries.items():
        entry = entry if isinstance(entry, dict) else {}
        position = _positive(path, name, "position_tolerance_m", entry.get("position_tolerance_m"))
        rate = _positive(path, name, "rate_hz", entry.get("rate_hz"))
        timing = entry.get("timing_tolerance_s")
        if timing is not None:
            timing = _positive(path, name, "timing_tolerance_s", timing)
        try:
            where = environment(str(entry.get("environment")))
            level = check_level(str(entry.get("level")))
        except ValueError as error:
            raise ValueError(f"{path}: scene {name}: {error}") from None
        consumers = entry.get("consumers", [])
        if not isinstance(consumers, list) or not set(consumers) <= set(CONSUMERS):
            raise ValueError(f"{path}: scene {name}: consumers must be a list of {', '.join(CONSUMERS)}, got {consumers!r}")
        for consumer in consumers:
            if (consumer, where.name) in claimed:
                raise ValueError(f"{path}: scene {name}: {consumer} in {where.name} already takes its level from "
                                 f"scene {claimed[consumer, where.name]}")
            claimed[consumer, where.name] = name
        scenes.append(Scene(str(name), str(entry.get("description", "")), position, timing, rate, where, level,
                            tuple(consumers)))
    return scenes


def scene_for(consumer: str, environment_name: str = "flight", scenes: list[Scene] | None = None) -> Scene:
    """The scene `consumer` takes its level from in `environment_name`; ValueError if none."""
    if consumer not in CONSUMERS:
        raise ValueError(f"unknown consumer {consumer!r}; choose one of {', '.join(CONSUMERS)}")
    if environment_name not in ENVIRONMENTS:
        raise ValueError(f"unknown environment {environment_name!r}; choose one of {', '.join(ENVIRONMENTS)}")
    for scene in load_scenes() if scenes is None else scenes:
        if consumer in scene.consumers and scene.environment.name == environment_name:
            return scene
    raise ValueError(f"no scene in the scene table gives {consumer} its level in {environment_name}")
