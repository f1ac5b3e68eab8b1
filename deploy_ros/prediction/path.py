"""The admissible configurations of every sequence step, and a measured configuration's place on them.

The kinematics guarantee the path, not the timing: during a release each arm moves along the
configurations of its released folds at some progress tau in [0, 1], the same for all four arms;
between releases it holds one configuration. `StepPath.project` finds, per arm, the tau whose
configuration is nearest the measured one (channels weighted by their spread within spec) and
what is left over: the fold progress read off the measurement itself, and the shape residual.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..kinematics.module import module_from_progress
from .timeline import DeploymentTimeline, channel_values

PATH_ENTRIES = 65
"""Grid points in tau per release path: linear interpolation between them is within 0.02 deg
of the model (0.1 of the sensor noise), the projection within 2e-4 in tau."""


@dataclass(frozen=True)
class StepPath:
    """One arm's admissible configurations in one step: channel values (entries, channels,
    squares) and phases (entries, squares) along tau; one entry for a step that holds still."""

    values: np.ndarray
    phases: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def moving(self) -> bool:
        """Whether the step is a release (a path, not a point)."""
        return self.values.shape[0] > 1

    def project(self, measured: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(tau (..., arms), residual (..., channels, arms, squares), phases (..., arms, squares))
        of measured values (..., channels, arms, squares): the nearest point of the path per arm,
        distance in units of `scale` (channels,); tau is NaN for a step that holds still."""
        entries, channels, squares = self.values.shape
        arms = measured.shape[:-3] + measured.shape[-2:-1]
        if not self.moving:
            return self._unknown(arms), measured - self.values[0][:, None, :], self.phases[np.zeros(arms, dtype=np.intp)]
        divisor, doubled, norms = self._weighted(np.asarray(scale, dtype=float))
        weighted = np.divide(measured.swapaxes(-3, -2), divisor, order="C").reshape(arms + (channels * squares,))
        distance = (norms - weighted @ doubled.T).reshape(-1, entries)  # |x - p|^2 less |x|^2
        inner, neighbours = self._search(distance.shape[0])
        inner = inner[distance.argmin(axis=1)]
        # the parabola's vertex through the nearest entry and its neighbours, per arm: a few
        # numbers each, cheaper as Python floats (the same IEEE arithmetic) than as arrays
        positions = []
        for k, (before, at, after) in zip(inner.tolist(), distance.reshape(-1)[neighbours + inner[:, None]].tolist()):
            curvature = before - 2 * at + after
            offset = 0.5 * (before - after) / curvature if curvature > 0 else 0.0
            positions.append(k + min(max(offset, -1.0), 1.0))
        low = [int(position) for position in positions]
        position = np.array(positions).reshape(arms)
        return (position / (entries - 1),
                measured - self._interpolate(np.array(low).reshape(arms),
                                             np.subtract(positions, low).reshape(arms)),
                self.phases[np.array([round(p) for p in positions]).reshape(arms)])

    def _unknown(self, shape: tuple) -> np.ndarray:
        """A read-only NaN tau of that shape (cached): a held step's."""
        cached = self._cache.get(("unknown", shape))
        if cached is None:
            cached = self._cache["unknown", shape] = np.full(shape, np.nan)
            cached.flags.writeable = False
        return cached

    def _weighted(self, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`scale` shaped to divide (..., arms, channels, squares) by; the path in units of
        `scale`, flattened per entry and doubled; each entry's squared norm (cached)."""
        key = "weighted", scale.tobytes()
        cached = self._cache.get(key)
        if cached is None:
            path = (self.values / scale[:, None]).reshape(self.values.shape[0], -1)
            cached = self._cache[key] = (scale[:, None], 2.0 * path, (path * path).sum(axis=1))
        return cached

    def _search(self, rows: int) -> tuple[np.ndarray, np.ndarray]:
        """For `rows` rows of distances to the entries: the entry whose neighbours bracket each
        entry's (the nearest, kept off the path's ends), and the flat indices, per row, of an
        entry's two neighbours and itself relative to it (cached)."""
        cached = self._cache.get(("search", rows))
        if cached is None:
            entries = self.values.shape[0]
            cached = self._cache["search", rows] = (np.clip(np.arange(entries), 1, entries - 2),
                                          np.arange(rows)[:, None] * entries + np.array([-1, 0, 1]))
        return cached

    def at(self, tau: np.ndarray) -> np.ndarray:
        """The path's values (..., channels, arms, squares) at progress tau (..., arms) in [0, 1],
        linearly interpolated between its entries."""
        return self._at_position(np.clip(np.asarray(tau, dtype=float), 0.0, 1.0) * (self.values.shape[0] - 1))

    def _at_position(self, position: np.ndarray) -> np.ndarray:
        """at() of a position in entries (..., arms), 0 to entries - 1."""
        low = position.astype(int)
        return self._interpolate(low, position - low)

    def _interpolate(self, low: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """The values (..., channels, arms, squares) `weight` (..., arms) of the way from entry
        `low` to the next."""
        weight = weight[..., None, None]
        pairs = self._pairs()[low]  # (..., arms, 2, channels, squares)
        values = pairs[..., 0, :, :] * (1 - weight) + pairs[..., 1, :, :] * weight
        return values.swapaxes(-3, -2)

    def _pairs(self) -> np.ndarray:
        """Each entry's values with the next entry's, the last one's with itself: (entries, 2,
        channels, squares), cached."""
        pairs = self._cache.get("pairs")
        if pairs is None:
            following = np.minimum(np.arange(1, len(self.values) + 1), len(self.values) - 1)
            pairs = self._cache["pairs"] = np.stack([self.values, self.values[following]], axis=1)
        return pairs


class AdmissiblePaths:
    """Every step's StepPath for a timeline: a release's path of its folds, a held step's one configuration."""

    def __init__(self, timeline: DeploymentTimeline, entries: int = PATH_ENTRIES):
        if entries < 3:
            raise ValueError(f"a path needs at least 3 entries, got {entries}")
        self.timeline = timeline
        grid = np.linspace(0.0, 1.0, entries)
        self._paths = []
        for index in range(len(timeline.steps)):
            release = timeline.release_of_step.get(index)
            if release is None:
                progress = timeline.release_path(timeline.releases_done_before(index), None, np.zeros(1))
            else:
                progress = timeline.release_path(release, release, grid)
            state = module_from_progress(timeline.module, *progress)
            self._paths.append(StepPath(np.ascontiguousarray(channel_values(state).transpose(1, 0, 2)),
                                        state.phases.astype(np.uint8)))
        flat = module_from_progress(timeline.module, *timeline.release_path(len(timeline.scheme), None, np.zeros(1)))
        self._complete = StepPath(np.ascontiguousarray(channel_values(flat).transpose(1, 0, 2)),
                                  flat.phases.astype(np.uint8))

    def __len__(self) -> int:
        return len(self._paths)

    def step(self, step_index: int) -> StepPath:
        """The path of sequence step `step_index`; past the last step, the flat structure."""
        return self._paths[step_index] if step_index < len(self._paths) else self._complete
