"""Sweeps of the module model behind the paper's design charts (Figs. 10-11) and the planner."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .module import (Module, cord_attachment, cord_lengths, joint_distances, module_height, module_state,
                     scheme_extremes)
from .strip import POINT_NAMES

_D = POINT_NAMES.index("D")


def with_fold_location(module: Module, fraction: float, joint_spacing: float | None = None) -> Module:
    """The module with every square's constrained fold at `fraction` of L2/2 (0 = centre, 1 = tip)."""
    squares = tuple(replace(sq, d_outer=fraction * sq.geometry.L2 / 2) for sq in module.squares)
    return replace(module, squares=squares,
                   joint_spacing=module.joint_spacing if joint_spacing is None else joint_spacing)


def max_height_ratio(module: Module, scheme, samples: int = 201) -> float:
    """Largest height over the scheme's nominal paths, divided by the folded height."""
    return max(e.max_height for e in scheme_extremes(module, scheme, samples)) / module.folded_height


def joint_excess(module: Module, scheme, samples: int = 201) -> float:
    """Largest amount by which any connector distance j_d exceeds its cord over the scheme (m)."""
    _, cords = cord_lengths(module)
    if not cords.size:
        return 0.0
    return float(max(np.max(e.max_joint_distance - cords) for e in scheme_extremes(module, scheme, samples)))


@dataclass(frozen=True)
class AttachmentTrace:
    """OD along a scheme: progress runs 0..len(scheme), step j covering [j, j+1]."""

    progress: np.ndarray
    od: np.ndarray
    cord: float

    @property
    def max_excess(self) -> float:
        """How far OD ever exceeds the O cord (m); <= 0 when it never does."""
        return float(np.max(self.od - self.cord))

    def centre_travel(self, tol: float = 1e-9) -> float:
        """Once OD first reaches the cord length, how far it later moves away from it (m).

        Zero means the innermost point stays put under a fixed, taut centre cord.
        """
        taut = np.nonzero(self.od >= self.cord - tol)[0]
        if not taut.size:
            return float("inf")
        return float(np.max(abs(self.od[taut[0]:] - self.cord)))


def innermost_trace(module: Module, scheme, samples_per_step: int = 101) -> tuple[np.ndarray, np.ndarray]:
    """(progress 0..len(scheme), innermost point D of square 1 (samples, 3)) from the star to flat."""
    tau = np.linspace(0.0, 1.0, samples_per_step)
    progress, points = [], []
    for step in range(len(scheme)):
        progress.append(step + tau)
        points.append(module_state(module, scheme, step, tau).points[..., 0, _D, :])
    return np.concatenate(progress), np.concatenate(points)


def attachment_trace(module: Module, scheme, samples_per_step: int = 101) -> AttachmentTrace:
    """OD from the folded star to the flat module for a release scheme."""
    cord, _ = cord_lengths(module)
    progress, innermost = innermost_trace(module, scheme, samples_per_step)
    return AttachmentTrace(progress, np.linalg.norm(innermost - cord_attachment(module), axis=-1), cord)


def overstretch_by_height(module: Module, scheme, heights, samples_per_step: int = 101) -> np.ndarray:
    """Largest OD - cord over the scheme for each attachment height z of O (m): the D path does
    not depend on where O is, only the cord length and the distances do."""
    _, innermost = innermost_trace(module, scheme, samples_per_step)
    flat_d = innermost[-1]
    heights = np.asarray(heights, dtype=float)
    attach = np.stack([np.zeros_like(heights), np.zeros_like(heights), heights], axis=-1)
    od = np.linalg.norm(innermost[None, :, :] - attach[:, None, :], axis=-1)
    return od.max(axis=1) - np.linalg.norm(flat_d - attach, axis=-1)


def scheme_points(module: Module, scheme, samples_per_step: int = 51):
    """(progress, points) over a whole scheme, for plots and snapshots."""
    tau = np.linspace(0.0, 1.0, samples_per_step)
    return [(step + tau, module_state(module, scheme, step, tau).points) for step in range(len(scheme))]


__all__ = ["AttachmentTrace", "attachment_trace", "innermost_trace", "overstretch_by_height", "joint_distances", "joint_excess", "max_height_ratio",
           "module_height", "scheme_points", "with_fold_location"]
