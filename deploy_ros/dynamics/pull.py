"""Whether the path the model assumes holds under the cord retractor's pull.

The rigid-panel path lets the folds hinge and nothing else give. The retractor pulls the
outermost square's outer connector with newtons (and a taut cord passes a pull on to the next
square in), while the folds carry millinewton-metres. Along a release, per released square (a
held square's pull ends on its hairpin), this checks
(a) the moment the connector forces put across the square's outer fold BE, about the middle of
BE: its component about the fold axis drives the fold, the rest (about the panel's normal: in-plane
bending; about the longerons' direction: twist of the fold region) the fold region must carry
without hinging, compared with the longerons' peak fold moment (above it a fold travels or a new
one forms); and (b) the bending the forces' components normal to the end panel put into the
diagonal batten, a clamped-clamped beam D-C loaded at the connectors: its larger end moment about
the longeron's folding axis (1/sqrt 2 of it: the batten crosses the fold line at 45 deg, as in
dynamics.batten) against the same peak moment, and its surface strain. A ratio of 1 or more
makes the path invalid: the release's latch time is then not a prediction.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.module import Module, cord_attachment, release_progress
from ..kinematics.strip import SQRT2
from .environment import Environment
from .loads import INDEX, INNER, OUTER, diagonal_cords, module_points, retractor
from .properties import PrototypeProperties

_B, _C, _D, _E = (INDEX[name] for name in "BCDE")
PULL_SAMPLES = 129
"""Configurations along a release's history the pull is checked at."""


@dataclass(frozen=True)
class SquarePull:
    """The worst along a release of one square's loads under the pull (per half-strip)."""

    square: int  # 1-based
    connector_force_n: float  # the largest connector force
    fold_moment_nm: float  # |moment across BE not about its axis|
    fold_inplane_nm: float  # its part about the end panel's normal
    fold_twist_nm: float  # its part about the longerons' direction
    fold_moment_ratio: float  # fold_moment_nm over the longerons' peak fold moment
    batten_moment_ratio: float  # joint moment about the folding axis over the peak fold moment
    batten_strain: float  # the batten's surface strain

    @property
    def valid(self) -> bool:
        return self.fold_moment_ratio < 1.0 and self.batten_moment_ratio < 1.0


@dataclass(frozen=True)
class PullCheck:
    """Every square's SquarePull over one release, and the peak fold moment they are compared with."""

    squares: tuple[SquarePull, ...]
    peak_moment_nm: float

    @property
    def valid(self) -> bool:
        return all(square.valid for square in self.squares)

    @property
    def worst_ratio(self) -> float:
        return max((max(s.fold_moment_ratio, s.batten_moment_ratio) for s in self.squares), default=0.0)


def _connector_forces(module: Module, points: np.ndarray, pull, cords) -> np.ndarray:
    """Forces (N, 2, 3) on every square's (inner, outer) connector from the retractor and the taut cords."""
    forces = np.zeros((module.n, 2, 3))
    forces[-1, 1] += pull.pull(points)
    origin = cord_attachment(module)
    for cord in cords:
        tension = cord.tension(points, origin)
        if cord.kind != "jd" or not tension:
            continue
        vector = cord.vector(points, origin)
        unit = vector / np.linalg.norm(vector)
        forces[cord.pair, 1] += tension * unit  # pulls square k's outer connector out
        forces[cord.pair + 1, 0] -= tension * unit  # and square k+1's inner connector in
    return forces


def _square_loads(points: np.ndarray, forces: np.ndarray, ei: float, thickness: float):
    """(fold moment not about BE, its in-plane and twist parts, batten end moment, strain) of one square."""
    b, c, d, e = points[_B], points[_C], points[_D], points[_E]
    axis = (e - b) / np.linalg.norm(e - b)
    normal = np.cross(c - b, e - b)
    normal /= np.linalg.norm(normal)
    middle = 0.5 * (b + e)
    moment = sum(np.cross(points[index] - middle, force) for index, force in zip((INNER, OUTER), forces))
    across = moment - (moment @ axis) * axis
    inplane = abs(float(across @ normal))
    twist = abs(float(across @ np.cross(normal, axis)))
    length = float(np.linalg.norm(c - d))
    end_moments = np.zeros(2)
    for index, force in zip((INNER, OUTER), forces):
        a = float(np.linalg.norm(points[index] - d))
        rest = length - a
        load = float(force @ normal)
        end_moments += load * np.array([a * rest * rest, a * a * rest]) / length ** 2
    end = float(np.max(np.abs(end_moments)))
    return float(np.linalg.norm(across)), inplane, twist, end, end / ei * thickness / 2


def pull_check(module: Module, scheme, step: int, properties: PrototypeProperties, environment: Environment,
               squares, progress, times) -> PullCheck | None:
    """The pull's check along release step `step` whose released `squares` (1-based, ascending)
    are at `progress(t)` (..., squares) over the history's `times`; None without a retractor."""
    if not environment.retractor:
        return None
    pull, cords = retractor(module, properties), diagonal_cords(module, properties)
    sample_times = np.linspace(float(times[0]), float(times[-1]), PULL_SAMPLES)
    released = np.clip(np.asarray(progress(sample_times), dtype=float), 0.0, 1.0)
    configurations = module_points(module, *release_progress(module, scheme, step, released))
    peak = properties.fold_law(module.section).peak_nm
    ei = properties.batten_bending_modulus_pa * properties.batten_width_m * properties.batten_thickness_m ** 3 / 12
    worst = np.zeros((module.n, 6))
    for points in configurations:
        forces = _connector_forces(module, points, pull, cords)
        for k in range(module.n):
            loads = (float(np.max(np.linalg.norm(forces[k], axis=-1))),
                     *_square_loads(points[k], forces[k], ei, properties.batten_thickness_m))
            worst[k] = np.maximum(worst[k], loads)
    rows = tuple(SquarePull(k + 1, w[0], w[1], w[2], w[3], w[1] / peak, w[4] / SQRT2 / peak, w[5])
                 for k, w in enumerate(worst) if k + 1 in squares)
    return PullCheck(rows, peak)
