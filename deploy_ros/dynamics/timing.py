"""Release timing from the dynamics: the profile DeploymentTimeline follows with timing="dynamics"."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.module import Module
from .integrate import DEFAULT_DYNAMICS_METHOD, ReleaseHistory, dynamics_method
from .model import build_step_model
from .properties import PROTOTYPE, PrototypeProperties


def release_histories(module: Module, scheme, properties: PrototypeProperties = PROTOTYPE,
                      method: str = DEFAULT_DYNAMICS_METHOD) -> list[ReleaseHistory]:
    """The time history of every release step of `scheme`, each from rest at its release."""
    integrate = dynamics_method(method).integrate
    return [integrate(build_step_model(module, scheme, step, properties)) for step in range(len(scheme))]


@dataclass(frozen=True)
class DynamicsTiming:
    """Fold progress against time since release, per release step, from its time history."""

    histories: tuple[ReleaseHistory, ...]

    def progress(self, release_index: int, elapsed_s) -> np.ndarray:
        """Progress of release `release_index` at times `elapsed_s` after it (held at the end of its history)."""
        return self.histories[release_index].progress(elapsed_s)

    def duration_s(self, release_index: int) -> float:
        """When the release reaches its end configuration: its latch, or the horizon if it stalled."""
        return float(self.histories[release_index].t[-1])


def dynamics_timing(module: Module, scheme, properties: PrototypeProperties = PROTOTYPE,
                    method: str = DEFAULT_DYNAMICS_METHOD) -> DynamicsTiming:
    """The timing profile of `scheme` on `module` from the reduced-order dynamics."""
    return DynamicsTiming(tuple(release_histories(module, scheme, properties, method)))
