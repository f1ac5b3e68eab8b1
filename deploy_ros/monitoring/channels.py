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


def compute_residuals(measured: np.ndarray, expected: np.ndarray, expected_phases: np.ndarray,
                      channel_phases: Mapping[str, frozenset[int]]) -> dict[str, ChannelResiduals]:
    """Residuals of every monitor channel from (channels, arms, squares) value arrays; a
    channel is enabled for a strip when the strip's expected phase is in channel_phases, and
    a symmetry channel for a square when it is enabled on every arm."""
    residual = measured - expected
    n_arms, n_squares = expected_phases.shape
    arm_rows = np.broadcast_to(np.arange(n_arms)[:, None], (n_arms, n_squares))
    ordered = np.sort(residual, axis=1)
    spread = ordered[:, -1] - ordered[:, 0]
    middle = n_arms // 2
    median = ordered[:, middle] if n_arms % 2 else 0.5 * (ordered[:, middle - 1] + ordered[:, middle])
    odd_arm = np.abs(residual - median[:, None]).argmax(axis=1)
    result = {}
    for index, (strip, symmetry) in enumerate(zip(STRIP_CHANNELS, SYMMETRY_CHANNELS)):
        result[strip] = ChannelResiduals(residual[index], arm_rows, _in_phases(expected_phases, channel_phases[strip]))
        all_enabled = _in_phases(expected_phases, channel_phases[symmetry]).all(axis=0)
        result[symmetry] = ChannelResiduals(spread[index][None, :], odd_arm[index][None, :], all_enabled[None, :])
    return result


def _in_phases(phases: np.ndarray, enabled_in: frozenset[int]) -> np.ndarray:
    """Where a phase array holds one of the phases `enabled_in` (phases are 0..3)."""
    table = np.zeros(256, dtype=bool)
    table[list(enabled_in)] = True
    return table[phases]
