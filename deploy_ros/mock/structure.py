"""Mock plant: the configuration a real structure would show, per arm, as hairpins release.

Each arm deploys on its own once its hairpin of a set is released, along the timing profile of
its deploy_ros.prediction.plan (nominal smoothstep, or the reduced-order dynamics), with
Gaussian sensor noise. Injectable faults (see StructureFaults)
reproduce what the paper's FE model and tests found, and sensor failures.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..configuration import ARMS, CHANNELS, StructureSample
from ..prediction.plan import DeploymentPlan

INCOMPLETE_PROGRESS = 0.8
"""Where the inner square stalls in its own step under the flange-interference fault."""


@dataclass
class StructureFaults:
    """Faults, changeable at run time.

    inner_square_incomplete: the first released squares stop at INCOMPLETE_PROGRESS of their step
    and finish only when the next set releases (the paper's FE result and first experiments).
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
        if not (math.isfinite(self.lag_s) and self.lag_s >= 0):
            raise ValueError(f"lag_s = {self.lag_s!r} must be finite and >= 0")
        if math.isnan(self.snag_at_s):
            raise ValueError("snag_at_s must not be NaN")


class StructureSimulator:
    """Per-arm deployment driven by actuator releases; call on_released, then sample(t)."""

    def __init__(self, plan: DeploymentPlan, actuator_sets, noise_fold_deg: float = 0.2,
                 noise_size: float = 0.002, seed: int = 0, faults: StructureFaults | None = None):
        """`actuator_sets`: set id -> actuator ids in arm order (the sequence's `actuators`)."""
        self.plan = plan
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
        self._release_index = {plan.steps[i].set_id: j for i, j in plan.release_of_step.items()}
        self._released_at = np.full((len(plan.scheme), ARMS), np.nan)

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
        progress = np.stack([self.plan.timing.progress(j, elapsed[..., j, :]) for j in range(len(self.plan.scheme))],
                            axis=-2)
        return np.where(np.isnan(start), 0.0, progress)

    def fold_progress(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free (partial, full) fold progress, shaped np.shape(t) + (arms, squares), at
        time(s) t: one call covers a whole time series."""
        progress = self._release_progress(t)
        shape = np.shape(t) + (ARMS, self.plan.module.n)
        partial, full = np.zeros(shape), np.zeros(shape)
        for j, release in enumerate(self.plan.scheme):
            p = progress[..., j, :]
            if self.faults.inner_square_incomplete and j == 0:
                later = progress[..., 1, :] if len(self.plan.scheme) > 1 else 0.0
                p = np.minimum(p, INCOMPLETE_PROGRESS) + (1 - INCOMPLETE_PROGRESS) * later * (p >= 1)
            for sq in release.full:
                full[..., sq - 1] = p
            for sq in release.partial:
                partial[..., sq - 1] = p
        return partial, full

    def true_sample(self, t: float, step_index: int) -> StructureSample:
        """The noise-free configuration at time t."""
        return self.plan.sample(t, step_index, *self.fold_progress(t))

    def sample(self, t: float, step_index: int) -> StructureSample | None:
        """What the sensors report at time t, or None while they drop out."""
        if self.faults.dropout:
            return None
        truth = self.true_sample(t, step_index)
        noise = self._rng.normal(size=truth.values.shape) * self.noise[:, None, None]
        values = truth.values + noise
        values[CHANNELS.index("deployed_size")] = np.clip(values[CHANNELS.index("deployed_size")], 0.0, None)
        return StructureSample(truth.stamp_s, truth.step_index, values, truth.phases, truth.points)
