"""The structure's configuration as plain arrays: what the predictor expects and sensors measure.

Shared by the kinematics, the monitor, the mock structure and the node shells, so that every
pure core speaks one data shape and only the node shells touch ROS messages.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ARMS = 4
"""Arms of the star (quadrants of the structure)."""

CHANNELS = ("inner_fold_deg", "outer_fold_deg", "strip_rotation_deg", "deployed_size")
"""Per-strip quantities compared by the monitor, in this order along axis 0 of `values`."""

FOLDED, PARTIAL, FULL, DEPLOYED = 0, 1, 2, 3
"""Phase of one strip (same numbering as deploy_ros_msgs/SquareConfiguration)."""

N_POINTS = 8
"""Key points of one strip: A, B, C, D, E, F, B', E' (SquareConfiguration.key_points)."""


@dataclass(frozen=True)
class StructureSample:
    """One configuration of the whole structure at one time.

    values[c, arm, square] is channel CHANNELS[c] of square loop `square` (0 = innermost) on
    arm `arm`; phases[arm, square] is the strip phase; points[arm, square] (optional) are the
    N_POINTS key points A, B, C, D, E, F, B', E' of that strip in its arm's half-strip frame (m).
    """

    stamp_s: float
    step_index: int
    values: np.ndarray
    phases: np.ndarray
    points: np.ndarray | None = None

    def __post_init__(self):
        if self.values.ndim != 3 or self.values.shape[0] != len(CHANNELS):
            raise ValueError(f"values must have shape ({len(CHANNELS)}, arms, squares), got {self.values.shape}")
        if self.phases.shape != self.values.shape[1:]:
            raise ValueError(f"phases shape {self.phases.shape} does not match values {self.values.shape[1:]}")
        if self.points is not None and self.points.shape != self.values.shape[1:] + (N_POINTS, 3):
            raise ValueError(f"points shape {self.points.shape} is not {self.values.shape[1:] + (N_POINTS, 3)}")

    @property
    def n_squares(self) -> int:
        return self.values.shape[2]

    def channel(self, name: str) -> np.ndarray:
        """The (arms, squares) array of one channel."""
        return self.values[CHANNELS.index(name)]


SENSOR_NOISE_SPEC = np.array([0.2, 0.2, 0.2, 0.002])
"""Sensor noise spec, 1 sigma per channel (CHANNELS order: deg, deg, deg, d/d_f)."""

SENSOR_BIAS_SPEC = np.array([0.5, 0.5, 0.5, 0.005])
"""Largest constant sensor bias per channel within spec (CHANNELS order): a calibration offset
that a healthy sensor may carry for a whole run, 2.5 sigma of its noise."""

STARTED_PROGRESS = 0.02
"""Fold progress from which an arm counts as moving in its release (above sensor noise and bias)."""

LATCHED_PROGRESS = 0.98
"""Fold progress from which an arm counts as latched: within sensor bias of the flat end."""


@dataclass(frozen=True)
class ReleaseEnvelope:
    """When the arms of the current release may start and latch, as the predictor streams it.

    release_stamps_s (arms,): when each arm's hairpin released (stamp, s); NaN: not yet or no
    release in this step. The limits count from each arm's own release: by latest_start_s its
    progress must reach STARTED_PROGRESS and by latest_latch_s LATCHED_PROGRESS; a latch before
    earliest_latch_s is early (reported, no fault); predicted_latch_s is the prediction's own.
    What the predictor learned from the releases seen so far: time_scale (observed / model
    time, 1 with none), arm_spread (half the range of the arms' latch times over their median,
    as a fraction), releases_learned (how many releases that comes from).
    """

    release_stamps_s: np.ndarray
    latest_start_s: float = np.inf
    earliest_latch_s: float = 0.0
    predicted_latch_s: float = 0.0
    latest_latch_s: float = np.inf
    time_scale: float = 1.0
    arm_spread: float = 0.0
    releases_learned: int = 0

    @classmethod
    def none(cls) -> "ReleaseEnvelope":
        """No release under way: no arm released, no limit."""
        return cls(np.full(ARMS, np.nan))

    @property
    def active(self) -> bool:
        """Whether any arm has released."""
        return bool(np.isfinite(self.release_stamps_s).any())
