"""Map a deployment sequence onto the module model and predict its configuration against time.

Timing within a release step comes from a timing profile: a fidelity level of
deploy_ros.dynamics.levels in an environment ("nominal-path", the default, opens the released
folds along the kinematic path with progress smoothstep(t / T), T the nominal release duration;
"one-dof" and "reference" follow the release dynamics), or any profile with progress() and
duration_s(). A per-square profile (`per_square`, the reference) gives each released square its
own progress. Before a step's release (while commands are acknowledged) the structure is where
the previous step left it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics.environment import FLIGHT, Environment
from ..dynamics.levels import NOMINAL_PATH, check_level, level_timing
from ..model.structure import ARMS, StructureSample
from ..model.validation import is_finite_number
from ..kinematics.module import Module, ModuleState, module_from_progress, scheme_from_groups
from ..kinematics.strip import GeometryError


def per_square(timing) -> bool:
    """Whether a timing profile gives each released square its own progress."""
    return bool(getattr(timing, "per_square", False))


@dataclass(frozen=True)
class StepProgress:
    """Per-square fold progress (arms, N) and how far along its nominal path the step is.

    During a release step, `release_index` is its index in the scheme and `tau` (arms,) the
    progress of its folds on each arm, (arms, squares) for a per-square timing; both are None
    when nothing moves (the configuration then depends only on `partial` and `full`, which are
    the timeline's `release_path` at `tau`).
    """

    partial: np.ndarray
    full: np.ndarray
    step_progress: float
    release_index: int | None = None
    tau: np.ndarray | None = None


class DeploymentTimeline:
    """A sequence (uncoil, release steps, tension) mapped onto a module's release scheme, and by a
    timing profile onto time."""

    def __init__(self, module: Module, steps, release_duration_s: float, timing=NOMINAL_PATH,
                 environment: Environment = FLIGHT):
        """`steps`: objects with `kind` and, for releases, `squares` (deploy_ros.sequencing Step).
        `timing`: a level name, predicted in `environment` with the nominal properties, or a
        profile with progress(release_index, elapsed_s) (elementwise over an array of times)
        and duration_s(release_index)."""
        if not is_finite_number(release_duration_s) or release_duration_s <= 0:
            raise GeometryError(f"release_duration_s must be > 0, got {release_duration_s}")
        if isinstance(timing, str):
            check_level(timing)
        self.module = module
        self.environment = environment
        self.steps = tuple(steps)
        self.release_duration_s = float(release_duration_s)
        self.release_of_step: dict[int, int] = {}
        groups = []
        for index, step in enumerate(self.steps):
            if step.kind == "release":
                self.release_of_step[index] = len(groups)
                groups.append(tuple(step.squares))
        self.scheme = scheme_from_groups(groups)
        module.check_scheme(self.scheme)  # every square released exactly once, none unknown
        if isinstance(timing, str):
            timing = level_timing(timing, module, self.scheme, environment=environment,
                                  release_duration_s=self.release_duration_s)
        self.timing = timing

    def with_timing(self, timing) -> "DeploymentTimeline":
        """The same timeline with another timing profile (see __init__)."""
        return DeploymentTimeline(self.module, self.steps, self.release_duration_s, timing, self.environment)

    def releases_done_before(self, step_index: int) -> int:
        """How many release steps precede sequence step `step_index`."""
        return sum(1 for index in self.release_of_step if index < step_index)

    def progress(self, step_index: int, elapsed_s, complete: bool = False) -> StepProgress:
        """Fold progress during sequence step `step_index`, `elapsed_s` after its release: one
        value for every arm, or one per arm (arms released at different instants); None (or NaN
        for an arm) = not released yet. `complete` = the whole sequence is done (flat)."""
        current = None if complete else self.release_of_step.get(step_index)
        if current is None:
            done = len(self.scheme) if complete else self.releases_done_before(step_index)
            partial, full = self.release_path(done, None, np.zeros(ARMS))
            return StepProgress(partial, full, 1.0)
        elapsed = np.broadcast_to(np.nan if elapsed_s is None else np.asarray(elapsed_s, dtype=float), (ARMS,))
        elapsed = np.where(np.isnan(elapsed), 0.0, np.maximum(elapsed, 0.0))
        tau = np.asarray(self.timing.progress(current, elapsed), dtype=float)
        partial, full = self.release_path(current, current, tau, per_square(self.timing))
        step_progress = float(min(elapsed.min() / self.timing.duration_s(current), 1.0))
        return StepProgress(partial, full, step_progress, current, tau)

    def release_path(self, releases_done: int, current: int | None, tau,
                     each_square: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Per-square (partial, full) fold progress, shape tau.shape + (N,): the first
        `releases_done` releases flat, release `current` (None: none) at progress tau, others held.
        `each_square`: tau's last axis is the released squares' own progress (ascending), replaced by N."""
        tau = np.asarray(tau, dtype=float)
        moving = () if current is None else sorted(self.scheme[current].squares)
        each = each_square and current is not None
        shape = tau.shape[:-1] if each else tau.shape
        full = np.zeros(shape + (self.module.n,))
        partial = np.zeros_like(full)
        for release in self.scheme[:releases_done]:
            for sq in release.full:
                full[..., sq - 1] = 1.0
            for sq in release.partial:
                partial[..., sq - 1] = 1.0
        for column, sq in enumerate(moving):
            (full if sq in self.scheme[current].full else partial)[..., sq - 1] = tau[..., column] if each else tau
        return partial, full

    def sample(self, stamp_s: float, step_index: int, partial, full) -> StructureSample:
        """The structure sample (channels and key points) for per-arm fold progress (arms, N)."""
        return sample_from_progress(self.module, stamp_s, step_index, partial, full)


def sample_from_progress(module: Module, stamp_s: float, step_index: int, partial, full) -> StructureSample:
    """Structure sample from per-arm, per-square fold progress arrays of shape (arms, N)."""
    state = module_from_progress(module, partial, full)
    return StructureSample(float(stamp_s), int(step_index), channel_values(state), state.phases.astype(np.uint8),
                           np.ascontiguousarray(state.points))


def channel_values(state: ModuleState) -> np.ndarray:
    """The CHANNELS of a module state stacked on a new first axis: (channels, ...)."""
    return np.stack([np.degrees(state.inner_fold), np.degrees(state.outer_fold), np.degrees(state.phi), state.size])
