"""The whole structure in 3-D from the half-strip model: 4 arms x 2 mirror halves per strip."""
from __future__ import annotations

import numpy as np

from ..kinematics.strip import POINT_NAMES

_PANELS = (("A", "B'", "E'", "F"), ("B'", "B", "E", "E'"), ("B", "C", "D", "E"))
_IDX = {n: i for i, n in enumerate(POINT_NAMES)}
ARMS = 4


def arm_halves(half_strip_points: np.ndarray, arm: int) -> list[np.ndarray]:
    """Both mirror halves (8x3 each) of one square loop's strip on one arm, from that arm's
    half-strip points (in the arm's frame: arm k is turned by k x 90 deg about the central axis)."""
    c, s = np.cos(arm * np.pi / 2), np.sin(arm * np.pi / 2)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return [(half_strip_points * np.array([1.0, mirror, 1.0])) @ rot.T for mirror in (1.0, -1.0)]


def arm_panels(half_strip_points: np.ndarray, arm: int) -> list[np.ndarray]:
    """The panel polygons (4x3 arrays) of one square loop on one arm, both mirror halves."""
    return [half[[_IDX[n] for n in panel]] for half in arm_halves(half_strip_points, arm) for panel in _PANELS]


def draw_module(ax, module_points: np.ndarray, colors, limit: float) -> None:
    """Draw every square of a module state (N x 8 x 3), the same on every arm, on a 3-D axis."""
    draw_structure(ax, np.broadcast_to(module_points, (ARMS,) + module_points.shape), colors, limit)


def draw_fold_lines(ax, module_points: np.ndarray, squares, fold: tuple[str, str], **style) -> None:
    """Draw one fold line (e.g. ("B", "E")) of the given squares (0-based) on every arm and half."""
    ends = [_IDX[name] for name in fold]
    for k in squares:
        for arm in range(ARMS):
            for half in arm_halves(module_points[k], arm):
                ax.plot(*half[ends].T, **style)


def draw_structure(ax, structure_points: np.ndarray, colors, limit: float) -> None:
    """Draw every arm and square (arms x N x 8 x 3, each arm's own half-strip points) on a 3-D axis."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for k in range(structure_points.shape[1]):
        panels = [p for arm in range(structure_points.shape[0]) for p in arm_panels(structure_points[arm, k], arm)]
        ax.add_collection3d(Poly3DCollection(panels, facecolor=colors[k], edgecolor="k", linewidth=0.2, alpha=0.85))
    ax.set_xlim(-limit, limit)
    ax.set_ylim(-limit, limit)
    ax.set_zlim(-limit / 2, limit / 2)
    ax.set_box_aspect((2, 2, 1))
    ax.set_xlabel("x [m]", fontsize=7)
    ax.set_ylabel("y [m]", fontsize=7)
    ax.set_zlabel("z [m]", fontsize=7)
    ax.tick_params(labelsize=6)
