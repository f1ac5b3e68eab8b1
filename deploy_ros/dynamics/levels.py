"""The fidelity levels of a release prediction, least faithful first, and a release predicted at one.

- "nominal-path": the kinematic path (the squares of a release at one progress) at the timeline's
  smoothstep timing over the nominal release duration: no dynamics.
- "one-dof": the released squares share one fold progress (dynamics.model): folds, bent battens,
  contact along the shared path, sheet mass and the environment's loads.
- "reference": one progress per released square (dynamics.coupled), coupled by the z-stacking and
  the tension-only cords, contact per square, with everything "one-dof" has. Every square is one
  symmetric body (its eight half-strips share its progress and its properties), so its strips
  stay continuous across their mid-planes; the level every other is measured against.

Each prediction is in an environment (dynamics.environment); where it has the retractor, the
pull's effect on the path the model assumes is checked (dynamics.pull) and a release whose path
is invalid under it says so (`credible` False). LevelTiming turns a level's predictions into the
timing profile deploy_ros.prediction.timeline follows.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.module import Module
from .coupled import build_coupled_model, integrate_coupled
from .environment import FLIGHT, Environment
from .integrate import DEFAULT_DYNAMICS_METHOD, SquareLatches, dynamics_method
from .model import build_step_model
from .properties import PROTOTYPE, PrototypeProperties
from .pull import PullCheck, pull_check


@dataclass(frozen=True)
class Level:
    """One fidelity level: its name and the physics it has."""

    name: str
    physics: str


NOMINAL_PATH, ONE_DOF, REFERENCE = "nominal-path", "one-dof", "reference"
LEVELS = (
    Level(NOMINAL_PATH, "kinematic path, squares of a release at one progress, smoothstep over the nominal duration"),
    Level(ONE_DOF, "one shared fold progress per release: folds, battens, contact, sheet, environment loads"),
    Level(REFERENCE, "one progress per released square, coupled by the z-stacking and the cords, contact per square"),
)
LEVEL_NAMES = tuple(level.name for level in LEVELS)
NOMINAL_RELEASE_S = 2.0
"""The timeline's nominal release duration (the predictor's release_duration_s default)."""
MEAN_PROGRESS_SAMPLES = 2001
"""Times along a release at which its mean progress is looked up."""


def check_level(name: str) -> str:
    """`name` if it is a level, else ValueError listing them."""
    if name not in LEVEL_NAMES:
        raise ValueError(f"unknown level {name!r}; choose one of {', '.join(LEVEL_NAMES)}")
    return name


def smoothstep(u) -> np.ndarray:
    """Nominal progress 3u^2 - 2u^3 of a release, u = elapsed / duration clipped to [0, 1]."""
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return u * u * (3 - 2 * u)


@dataclass(frozen=True)
class StepPrediction(SquareLatches):
    """One release step at one level: each released square's progress against time since the
    release, when each latched (inf: it did not), whether the step jammed against a contact,
    when its history ends, and under a retractor the pull's check of the path (None: no pull)."""

    level: str
    environment: str
    squares: tuple[int, ...]  # 1-based, ascending
    latch_s: tuple[float, ...]
    jammed: bool
    duration_s: float
    history: object = None  # integrate.ReleaseHistory or coupled.CoupledHistory; None for nominal-path
    model: object = None
    pull: PullCheck | None = None
    release_duration_s: float = NOMINAL_RELEASE_S

    @property
    def credible(self) -> bool:
        """False when the pull makes the path the model assumes invalid: its timing is not a prediction."""
        return self.pull is None or self.pull.valid

    def progress(self, elapsed_s) -> np.ndarray:
        """Each released square's progress (..., squares) at times since the release."""
        elapsed = np.asarray(elapsed_s, dtype=float)
        if self.history is None:
            shared = smoothstep(elapsed / self.release_duration_s)
        elif self.level == ONE_DOF:
            shared = self.history.progress(elapsed)
        else:
            return self.history.progress(elapsed)
        return np.repeat(shared[..., None], len(self.squares), axis=-1)

    def at_mean_progress(self, means) -> np.ndarray:
        """Each released square's progress (len(means), squares) where their mean progress first
        reaches each of `means` (the end of the history for a mean it never reaches)."""
        t = np.linspace(0.0, self.duration_s, MEAN_PROGRESS_SAMPLES)
        released = self.progress(t)
        mean = np.maximum.accumulate(released.mean(axis=-1))
        return released[np.minimum(np.searchsorted(mean, np.asarray(means, dtype=float)), t.size - 1)]


def predict_step(level: str, module: Module, scheme, step: int, properties: PrototypeProperties = PROTOTYPE,
                 environment: Environment = FLIGHT, square_properties=None,
                 release_duration_s: float = NOMINAL_RELEASE_S) -> StepPrediction:
    """Release step `step` of `scheme` at `level` in `environment`; `square_properties` (the
    reference only) gives each square its own structure properties."""
    check_level(level)
    if square_properties is not None and level != REFERENCE:
        raise ValueError(f"square_properties need the {REFERENCE} level: {level} has one body for the release")
    squares = tuple(sorted(scheme[step].squares))
    if level == NOMINAL_PATH:
        def nominal(t):
            return np.repeat(smoothstep(np.asarray(t) / release_duration_s)[..., None], len(squares), -1)
        pull = pull_check(module, scheme, step, properties, environment, squares, nominal, [0.0, release_duration_s])
        return StepPrediction(level, environment.label, squares, (release_duration_s,) * len(squares), False,
                              release_duration_s, pull=pull, release_duration_s=release_duration_s)
    if level == ONE_DOF:
        model = build_step_model(module, scheme, step, properties, environment)
        history = dynamics_method(DEFAULT_DYNAMICS_METHOD).integrate(model)
        pull = pull_check(module, scheme, step, properties, environment, squares,
                          lambda t: np.repeat(history.progress(t)[..., None], len(squares), -1), history.t)
        return StepPrediction(level, environment.label, squares, (history.time_to_latch_s,) * len(squares),
                              history.jammed, float(history.t[-1]), history, model, pull)
    model = build_coupled_model(module, scheme, step, properties, environment, square_properties)
    history = integrate_coupled(model)
    pull = pull_check(module, scheme, step, properties, environment, squares, history.progress, history.t)
    return StepPrediction(level, environment.label, squares, history.latch_s, any(history.jammed),
                          float(history.t[-1]), history, model, pull)


def predict(level: str, module: Module, scheme, properties: PrototypeProperties = PROTOTYPE,
            environment: Environment = FLIGHT, square_properties=None,
            release_duration_s: float = NOMINAL_RELEASE_S) -> list[StepPrediction]:
    """Every release step of `scheme` at `level`."""
    return [predict_step(level, module, scheme, step, properties, environment, square_properties, release_duration_s)
            for step in range(len(scheme))]


@dataclass(frozen=True)
class LevelTiming:
    """The timing profile (deploy_ros.prediction.timeline) of a level's predictions: progress
    (..., arms) of a release on every arm at times since its release, or with `per_square`
    (the reference) (..., arms, squares) of each released square in ascending order."""

    predictions: tuple[StepPrediction, ...]

    @property
    def level(self) -> str:
        return self.predictions[0].level if self.predictions else NOMINAL_PATH

    @property
    def per_square(self) -> bool:
        """Whether the squares of a release move each at its own progress."""
        return self.level == REFERENCE

    def progress(self, release_index: int, elapsed_s) -> np.ndarray:
        progress = self.predictions[release_index].progress(elapsed_s)
        return progress if self.per_square else progress[..., 0]

    def duration_s(self, release_index: int) -> float:
        """When the release reaches its end configuration: its last latch, the end of its history
        if it stalled (the integrators stop at their horizon), or the nominal snap's duration."""
        return self.predictions[release_index].duration_s


def level_timing(level: str, module: Module, scheme, properties: PrototypeProperties = PROTOTYPE,
                 environment: Environment = FLIGHT, release_duration_s: float = NOMINAL_RELEASE_S) -> LevelTiming:
    """The timing profile of `scheme` on `module` at `level`."""
    return LevelTiming(tuple(predict(level, module, scheme, properties, environment,
                                     release_duration_s=release_duration_s)))
