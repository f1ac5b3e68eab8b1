"""Mock plant: the configuration a real structure would show, per arm, as hairpins release.

The simulated structure has its own truth (Plant), independent of the predictor's parameters:
each arm deploys on its own once its hairpin of a set is released, along the plant's own
timing (PlantTiming: a nominal smoothstep or the release dynamics of its own material
properties at the level config/scenes.yaml gives the structure simulator, stretched per arm),
and its sensors carry a constant bias within spec besides
Gaussian noise. Its geometry is its own too (Plant.module, the as-built structure; the model's
by default): measurements come from it, and a release stops where that geometry jams (the
clearance's contact_progress). PlantSpec describes how simulated structures vary and draws one.
Injectable faults (see StructureFaults) reproduce what the paper's FE model and tests found, and
sensor failures.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Mapping

import numpy as np

from ..dynamics.environment import ENVIRONMENTS, environment
from ..dynamics.levels import LEVEL_NAMES, NOMINAL_PATH, level_timing
from ..dynamics.properties import PROPERTY_RANGES, PROTOTYPE, PrototypeProperties, draw_properties
from ..dynamics.scenes import scene_for
from ..kinematics.clearance import contact_progress
from ..kinematics.module import Module
from ..model.structure import ARMS, CHANNELS, SENSOR_BIAS_SPEC, SENSOR_NOISE_SPEC, StructureSample
from ..model.validation import is_finite_number
from ..prediction.timeline import DeploymentTimeline, per_square, sample_from_progress

INCOMPLETE_PROGRESS = 0.8
"""Where the inner square stalls in its own step under the flange-interference fault."""


def release_stops(module: Module, scheme) -> np.ndarray:
    """Where each release of `scheme` stops against `module`'s own geometry (releases,): the
    progress at which two of its squares, one of them released, meet (contact_progress); 1 where
    the release's path stays clear."""
    stops = [contact_progress(module, scheme, step) for step in range(len(scheme))]
    return np.array([1.0 if stop is None else stop for stop in stops])


def stalled_progress(progress: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """Progress (..., releases, arms) of releases stopped at `stops` (releases,; 1 = not stopped).

    A release runs on its own drive up to its stop and the rest of the way with the next release,
    which frees it: min(p_j, stop_j) + (1 - stop_j) x the next release's own (stalled) progress;
    the last release stays where it stopped. Where square 1 jams against square 2's folded wall
    (config/plant_1p7m_jams_release1.yaml) the geometry allows this: along release 2 their
    clearance rises from 0 at the contact to the flat gap's 1.3 mm (never below -3 um on the way),
    while square 1 flat at once would penetrate 5.6 mm until square 2 is 60 % open (test_plant.py
    checks the clearance along the plant's own motion)."""
    stopped = np.array(progress, dtype=float)
    freed = 0.0
    for j in reversed(range(stopped.shape[-2])):
        stopped[..., j, :] = np.minimum(stopped[..., j, :], stops[j]) + (1 - stops[j]) * freed
        freed = stopped[..., j, :]
    return stopped


@dataclass
class StructureFaults:
    """Faults, changeable at run time.

    inner_square_incomplete: the first released squares stop at INCOMPLETE_PROGRESS of their step
    (or where the plant's own geometry stops them, if earlier) and finish only when the next set
    releases (the paper's FE result and first experiments), an obstruction of unknown cause.
    lagging_arm / lag_s: that arm starts every release lag_s late (-1: none).
    stuck_hairpin: that actuator reports released but its arm's squares do not move.
    snag_arm / snag_at_s: from time snag_at_s on, that arm's squares stay where they are, caught
    partway through a release step and held through any later step (-1: none).
    dropout: no measurement is produced.
    """

    inner_square_incomplete: bool = False
    lagging_arm: int = -1
    lag_s: float = 0.0
    stuck_hairpin: str = ""
    snag_arm: int = -1
    snag_at_s: float = math.inf
    dropout: bool = False

    def __post_init__(self):
        for name in ("lagging_arm", "snag_arm"):
            if getattr(self, name) not in range(-1, ARMS):
                raise ValueError(f"{name} = {getattr(self, name)!r} must be -1 (none) or an arm 0..{ARMS - 1}")
        if not (is_finite_number(self.lag_s) and self.lag_s >= 0):
            raise ValueError(f"lag_s = {self.lag_s!r} must be finite and >= 0")
        if math.isnan(self.snag_at_s):
            raise ValueError("snag_at_s must not be NaN")


PLANT_TIMINGS = ("nominal", "dynamics")
"""A simulated structure's timing: smoothstep over its release duration, or its own dynamics."""


@dataclass(frozen=True)
class AlongPath:
    """A level's timing as the plant moves: along the path on which a release's squares share
    one progress (the monitor's admissible path), a per-square timing's squares at their mean
    progress, which reaches 1 when the last one latches."""

    base: object

    @property
    def level(self) -> str:
        return self.base.level

    def progress(self, release_index: int, elapsed_s) -> np.ndarray:
        progress = self.base.progress(release_index, elapsed_s)
        return progress.mean(axis=-1) if per_square(self.base) else progress

    def duration_s(self, release_index: int) -> float:
        return self.base.duration_s(release_index)


MAX_ARM_SPREAD = 0.5
"""arm_spread must stay below this: an arm's duration factor 1 ± arm_spread stays well above 0."""


@dataclass(frozen=True)
class PlantTiming:
    """The plant's own release timing: each release's base profile, stretched per arm.

    base: a timing profile with progress(release_index, elapsed_s) and duration_s(release_index),
    one progress per arm (dynamics.levels.LevelTiming of a shared level, AlongPath). arm_scale
    (releases, arms): arm a takes arm_scale[j, a] times as long as the base through release j.
    """

    base: object
    arm_scale: np.ndarray

    def __post_init__(self):
        scale = np.array(self.arm_scale, dtype=float)
        if scale.ndim != 2 or scale.shape[1] != ARMS or not np.all(np.isfinite(scale) & (scale > 0)):
            raise ValueError(f"arm_scale must be (releases, {ARMS}) finite factors > 0, got {self.arm_scale!r}")
        scale.flags.writeable = False
        object.__setattr__(self, "arm_scale", scale)

    def progress(self, release_index: int, elapsed_s) -> np.ndarray:
        """Progress of release `release_index` at times elapsed_s (..., arms) after each arm's release."""
        return self.base.progress(release_index, np.asarray(elapsed_s, dtype=float) / self.arm_scale[release_index])

    def duration_s(self, release_index: int, arm: int) -> float:
        """When that arm reaches the end of release `release_index` (its latch)."""
        return self.base.duration_s(release_index) * float(self.arm_scale[release_index, arm])


@dataclass(frozen=True)
class Plant:
    """One simulated structure: its timing, the constant bias of its sensors (channels, arms,
    squares; channel units), its as-built geometry and the material properties its dynamics
    came from (None: nominal)."""

    timing: PlantTiming
    bias: np.ndarray
    module: Module
    properties: PrototypeProperties | None = None

    def __post_init__(self):
        bias = np.array(self.bias, dtype=float)
        if bias.ndim != 3 or bias.shape[:2] != (len(CHANNELS), ARMS) or not np.all(np.isfinite(bias)):
            raise ValueError(f"bias must be finite, shaped ({len(CHANNELS)}, {ARMS}, squares), got {bias.shape}")
        if bias.shape[2] != self.module.n:
            raise ValueError(f"bias has {bias.shape[2]} squares, the plant's module {self.module.n}")
        bias.flags.writeable = False  # constant over a run
        object.__setattr__(self, "bias", bias)

    @classmethod
    def as_predicted(cls, timeline: DeploymentTimeline) -> "Plant":
        """The structure `timeline` predicts: its geometry, its timing on every arm, unbiased sensors."""
        return cls(PlantTiming(timeline.timing, np.ones((len(timeline.scheme), ARMS))),
                   np.zeros((len(CHANNELS), ARMS, timeline.module.n)), timeline.module)

    def describe(self) -> str:
        """One line for a log: per release each arm's duration, the largest bias per channel as a
        fraction of the spec, and the properties drawn apart from PROTOTYPE's."""
        durations = "; ".join(
            f"release {j}: " + " ".join(f"{self.timing.duration_s(j, arm):.3f}" for arm in range(ARMS)) + " s"
            for j in range(len(self.timing.arm_scale)))
        worst = np.abs(self.bias).reshape(len(CHANNELS), -1).max(axis=1) / SENSOR_BIAS_SPEC
        bias = " ".join(f"{name} {fraction:.2f}" for name, fraction in zip(CHANNELS, worst))
        text = f"{self.timing.base.level} timing; arm durations {durations}; largest bias / spec: {bias}"
        if self.properties is not None:
            drawn = {spec.name: getattr(self.properties, spec.name) for spec in fields(self.properties)}
            text += "; properties " + " ".join(f"{name}={value:.3g}" for name, value in drawn.items()
                                               if value != getattr(PROTOTYPE, name))
        return text


@dataclass(frozen=True)
class PlantSpec:
    """How simulated structures vary; draw() gives one of them.

    release_duration_s: each release's duration along smoothstep (timing "nominal" only).
    timing: "nominal" (smoothstep), or "dynamics": the release dynamics of material properties
        drawn within property_ranges (deploy_ros.dynamics.properties) in `environment` (flight,
        ground) at `level` ("": the level config/scenes.yaml gives the structure simulator
        there), along the path on which a release's squares share one progress (AlongPath).
    arm_spread: each arm's duration factor is drawn uniformly within 1 ± arm_spread of its release's.
    bias_fraction: each channel element's constant sensor bias is drawn uniformly within
        ± bias_fraction × SENSOR_BIAS_SPEC (1, the default: anywhere within spec).
    """

    release_duration_s: float = 2.0
    timing: str = "nominal"
    environment: str = "flight"
    level: str = ""
    arm_spread: float = 0.02
    bias_fraction: float = 1.0
    property_ranges: Mapping[str, tuple[float, float]] = field(default_factory=PROPERTY_RANGES.copy)

    def __post_init__(self):
        if not (is_finite_number(self.release_duration_s) and self.release_duration_s > 0):
            raise ValueError(f"release_duration_s = {self.release_duration_s!r} must be finite and > 0")
        if self.timing not in PLANT_TIMINGS:
            raise ValueError(f"timing = {self.timing!r} must be one of {', '.join(PLANT_TIMINGS)}")
        if self.environment not in ENVIRONMENTS:
            raise ValueError(f"environment = {self.environment!r} must be one of {', '.join(ENVIRONMENTS)}")
        if self.level and self.level not in LEVEL_NAMES:
            raise ValueError(f"level = {self.level!r} must be empty (the scene table's) or one of {', '.join(LEVEL_NAMES)}")
        if not 0 <= self.arm_spread < MAX_ARM_SPREAD:  # False for NaN too
            raise ValueError(f"arm_spread = {self.arm_spread!r} must be within [0, {MAX_ARM_SPREAD})")
        if not 0 <= self.bias_fraction <= 1:
            raise ValueError(f"bias_fraction = {self.bias_fraction!r} must be within [0, 1]")

    def draw(self, module: Module, scheme, rng: np.random.Generator,
             library: tuple[tuple[PrototypeProperties, object], ...] = ()) -> Plant:
        """One structure of geometry `module` (its as-built one) released along `scheme`. With
        timing "dynamics" its properties and their timing come from `library` (see
        dynamics_library) when given, else they are drawn and integrated on `module`."""
        properties = None
        if self.timing == "nominal":
            base = level_timing(NOMINAL_PATH, module, scheme, release_duration_s=self.release_duration_s)
        elif library:
            properties, base = library[rng.integers(len(library))]
        else:
            properties, base = self._draw_dynamics(module, scheme, rng)
        scale = 1 + rng.uniform(-self.arm_spread, self.arm_spread, (len(scheme), ARMS))
        within_spec = rng.uniform(-1, 1, (len(CHANNELS), ARMS, module.n)) * SENSOR_BIAS_SPEC[:, None, None]
        return Plant(PlantTiming(base, scale), self.bias_fraction * within_spec, module, properties)

    def dynamics_library(self, module: Module, scheme, size: int, seed: int = 0):
        """`size` (properties, timing profile) pairs drawn and integrated once, for draw() to
        pick from: a Monte-Carlo then draws a dynamics plant without integrating it."""
        rng = np.random.default_rng(seed)
        return tuple(self._draw_dynamics(module, scheme, rng) for _ in range(size))

    @property
    def dynamics_level(self) -> str:
        """The level of a dynamics timing: `level`, or the scene table's for the structure simulator."""
        return self.level or scene_for("structure_simulator", self.environment).level

    def _draw_dynamics(self, module: Module, scheme, rng: np.random.Generator):
        properties = draw_properties(rng, self.property_ranges)
        return properties, AlongPath(level_timing(self.dynamics_level, module, scheme, properties,
                                                  environment(self.environment)))


class StructureSimulator:
    """Per-arm deployment driven by actuator releases; call on_released, then sample(t)."""

    def __init__(self, timeline: DeploymentTimeline, actuator_sets, plant: Plant,
                 noise_fold_deg: float = float(SENSOR_NOISE_SPEC[0]),
                 noise_size: float = float(SENSOR_NOISE_SPEC[CHANNELS.index("deployed_size")]),
                 seed=0, faults: StructureFaults | None = None):
        """`timeline`: the sequence's release steps on the model's module (its timing is the
        predictor's, not used here); `actuator_sets`: set id -> actuator ids in arm order (the
        sequence's `actuators`); `plant`: this structure's geometry, how it moves and its sensors'
        bias; `seed`: of the sensor noise (anything numpy.random.default_rng takes)."""
        if plant.timing.arm_scale.shape[0] != len(timeline.scheme) or plant.module.n != timeline.module.n:
            raise ValueError("the plant does not fit the timeline: drawn for another module or scheme")
        self.timeline = timeline
        self.plant = plant
        self.stops = release_stops(plant.module, timeline.scheme)
        """Where each release stops against the plant's own geometry (1: it does not)."""
        self.faults = faults or StructureFaults()
        self.noise = np.array([noise_fold_deg, noise_fold_deg, noise_fold_deg, noise_size])
        if np.any(~np.isfinite(self.noise) | (self.noise < 0)):
            raise ValueError("sensor noise must be finite and >= 0")
        self._rng = np.random.default_rng(seed)
        self._arm_of = {}
        for set_id, members in actuator_sets.items():
            if len(members) != ARMS:
                raise ValueError(f"set {set_id} has {len(members)} actuators, expected one per arm ({ARMS})")
            for arm, actuator in enumerate(members):
                self._arm_of[actuator] = (set_id, arm)
        self._release_index = {timeline.steps[i].set_id: j for i, j in timeline.release_of_step.items()}
        self._released_at = np.full((len(timeline.scheme), ARMS), np.nan)

    def on_released(self, actuator_id: str, t: float) -> bool:
        """Record a hairpin release (first report counts); False for an actuator it does not know."""
        if actuator_id not in self._arm_of:
            return False
        set_id, arm = self._arm_of[actuator_id]
        j = self._release_index.get(set_id)
        if j is not None and np.isnan(self._released_at[j, arm]):
            self._released_at[j, arm] = t
        return True

    def _release_progress(self, t) -> np.ndarray:
        """Progress (..., releases, arms) of every release step on every arm at time(s) t."""
        start = self._released_at.copy()
        f = self.faults
        if 0 <= f.lagging_arm < ARMS:
            start[:, f.lagging_arm] += f.lag_s
        if f.stuck_hairpin in self._arm_of:
            set_id, arm = self._arm_of[f.stuck_hairpin]
            start[self._release_index[set_id], arm] = np.nan
        t = np.asarray(t, dtype=float)[..., None]
        arm_time = np.where(np.arange(ARMS) == f.snag_arm, np.minimum(t, f.snag_at_s), t)
        elapsed = np.where(np.isnan(start), 0.0, np.maximum(arm_time[..., None, :] - start, 0.0))
        progress = np.stack([self.plant.timing.progress(j, elapsed[..., j, :]) for j in range(len(self.timeline.scheme))],
                            axis=-2)
        return np.where(np.isnan(start), 0.0, progress)

    def _stops(self) -> np.ndarray:
        """Where each release stops: against the plant's geometry, or the fault's obstruction."""
        stops = self.stops.copy()
        if self.faults.inner_square_incomplete:
            stops[0] = min(stops[0], INCOMPLETE_PROGRESS)
        return stops

    def fold_progress(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free (partial, full) fold progress, shaped np.shape(t) + (arms, squares), at
        time(s) t: one call covers a whole time series."""
        progress = stalled_progress(self._release_progress(t), self._stops())
        shape = np.shape(t) + (ARMS, self.timeline.module.n)
        partial, full = np.zeros(shape), np.zeros(shape)
        for j, release in enumerate(self.timeline.scheme):
            for sq in release.full:
                full[..., sq - 1] = progress[..., j, :]
            for sq in release.partial:
                partial[..., sq - 1] = progress[..., j, :]
        return partial, full

    def true_sample(self, t: float, step_index: int) -> StructureSample:
        """The noise-free configuration of the plant's own geometry at time t."""
        return sample_from_progress(self.plant.module, t, step_index, *self.fold_progress(t))

    def sample(self, t: float, step_index: int) -> StructureSample | None:
        """What the sensors report at time t (truth + bias + noise), or None while they drop out."""
        if self.faults.dropout:
            return None
        truth = self.true_sample(t, step_index)
        noise = self._rng.normal(size=truth.values.shape) * self.noise[:, None, None]
        values = truth.values + self.plant.bias + noise
        values[CHANNELS.index("deployed_size")] = np.clip(values[CHANNELS.index("deployed_size")], 0.0, None)
        return StructureSample(truth.stamp_s, truth.step_index, values, truth.phases, truth.points)
