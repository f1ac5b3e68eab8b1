"""Shape channels and residuals: measured minus expected (the nearest admissible configuration)
per strip channel, plus the spread of each channel's residual across the four arms (arm
symmetry), with per-phase enabling.

Channel names are those of DivergenceChannel.channel: the CHANNELS of deploy_ros.model.structure
without the unit suffix, and "arm_symmetry_<channel>" for the spread of <channel> across arms.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from deploy_ros.model.structure import CHANNELS

STRIP_CHANNELS = tuple(name.removesuffix("_deg") for name in CHANNELS)
"""Per arm and square, in the order of StructureSample.values axis 0."""

SYMMETRY_CHANNELS = tuple(f"arm_symmetry_{name}" for name in STRIP_CHANNELS)
"""Per square: max - min over the arms of the strip channel's residual."""

MONITOR_CHANNELS = STRIP_CHANNELS + SYMMETRY_CHANNELS


@dataclass(frozen=True)
class ChannelResiduals:
    """One channel's residuals as (rows, squares) arrays: `values`, the arm each value is
    reported on (`arms`) and whether it is judged in the expected phase (`enabled`). Strip
    channels have one row per arm; symmetry channels one row, reported on the arm farthest from
    the median."""

    values: np.ndarray
    arms: np.ndarray
    enabled: np.ndarray


class Residuals(Mapping[str, ChannelResiduals]):
    """Every monitor channel's residuals, stacked as the detectors take them: the strip channels'
    (STRIP_CHANNELS order) values and enabled flags (channels, arms, squares), the symmetry
    channels' (channels, 1, squares) with the arm each is reported on (when not given, the arm
    farthest from the median, found when first asked for); one channel's, by name, as a
    ChannelResiduals view."""

    def __init__(self, strip_values: np.ndarray, strip_enabled: np.ndarray, symmetry_values: np.ndarray,
                 symmetry_arms: np.ndarray | None, symmetry_enabled: np.ndarray):
        self.strip_values, self.strip_enabled = strip_values, strip_enabled
        self.symmetry_values, self._symmetry_arms, self.symmetry_enabled = symmetry_values, symmetry_arms, symmetry_enabled
        self._normalized: tuple[bytes, np.ndarray] | None = None

    def normalized(self, sigma: np.ndarray) -> np.ndarray:
        """The strip values divided by `sigma` (channels, 1, 1): the detectors' z, computed once for
        the sigma they share."""
        key = sigma.tobytes()
        if self._normalized is None or self._normalized[0] != key:
            self._normalized = key, self.strip_values / sigma
        return self._normalized[1]

    @property
    def symmetry_arms(self) -> np.ndarray:
        if self._symmetry_arms is None:
            self._symmetry_arms = _odd_arm(self.strip_values)[:, None]
        return self._symmetry_arms

    def __getitem__(self, name: str) -> ChannelResiduals:
        if name in _STRIP_INDEX:
            values = self.strip_values[_STRIP_INDEX[name]]
            arms = np.broadcast_to(np.arange(values.shape[0])[:, None], values.shape)
            return ChannelResiduals(values, arms, self.strip_enabled[_STRIP_INDEX[name]])
        index = _SYMMETRY_INDEX[name]
        return ChannelResiduals(self.symmetry_values[index], self.symmetry_arms[index], self.symmetry_enabled[index])

    def __iter__(self):
        return iter(MONITOR_CHANNELS)

    def __len__(self) -> int:
        return len(MONITOR_CHANNELS)


_STRIP_INDEX = {name: index for index, name in enumerate(STRIP_CHANNELS)}
_SYMMETRY_INDEX = {name: index for index, name in enumerate(SYMMETRY_CHANNELS)}


class PhaseTables:
    """Which expected strip phases (0..3) each channel is judged in (channel_phases), as lookup
    tables: strip channels (channels, 256), symmetry channels likewise. `enabled` keeps the
    flags of the last phases it was given, which change only when a strip changes phase."""

    def __init__(self, channel_phases: Mapping[str, frozenset[int]]):
        def table(names):
            out = np.zeros((len(names), 256), dtype=bool)
            for index, name in enumerate(names):
                out[index, list(channel_phases[name])] = True
            return out
        self.strip, self.symmetry = table(STRIP_CHANNELS), table(SYMMETRY_CHANNELS)
        self._last: tuple[tuple, tuple[np.ndarray, np.ndarray]] | None = None

    def enabled(self, phases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Strip channels' (channels, arms, columns) and symmetry channels' (channels, 1, columns)
        enabled flags for expected phases (arms, columns); a symmetry channel is enabled for a
        column when it is on every arm. Read-only arrays: the same ones come back for the same phases."""
        key = phases.shape, phases.tobytes()
        if self._last is None or self._last[0] != key:
            strip, symmetry = self.strip[:, phases], self.symmetry[:, phases].all(axis=1)[:, None]
            strip.flags.writeable = symmetry.flags.writeable = False
            self._last = key, (strip, symmetry)
        return self._last[1]


def _odd_arm(residual: np.ndarray) -> np.ndarray:
    """Per channel and column of (channels, arms, columns) residuals, the arm farthest from the median over arms."""
    n_arms = residual.shape[1]
    ordered = np.sort(residual, axis=1)
    middle = n_arms // 2
    median = ordered[:, middle] if n_arms % 2 else 0.5 * (ordered[:, middle - 1] + ordered[:, middle])
    return np.abs(residual - median[:, None]).argmax(axis=1)


def compute_residuals(residual: np.ndarray, expected_phases: np.ndarray, tables: PhaseTables) -> Residuals:
    """Residuals of every monitor channel from the shape residual, (channels, arms, columns): a
    channel is enabled for a strip when the strip's expected phase (arms, columns) is one it is
    judged in, and a symmetry channel for a column when it is enabled on every arm; a symmetry
    channel's value is the spread of its strip channel's residual over the arms."""
    strip_enabled, symmetry_enabled = tables.enabled(expected_phases)
    spread = np.subtract(residual.max(axis=1, keepdims=True), residual.min(axis=1, keepdims=True))
    return Residuals(residual, strip_enabled, spread, None, symmetry_enabled)
