"""Non-penetration of the strips: how close each longeron of one square comes to another square's strip.

The rigid-panel model treats the shells as surfaces; a TRAC longeron's flanges stand out of them
by up to their width w, pointing to whichever side. So a configuration is free of interference
when every longeron segment of one square keeps at least w from every panel of every other
square (the panel's edges are longerons and battens): the margin is that distance less w.

Only the half-strips of one arm's frame are compared (the wedge 0 <= y <= x). Their mirror
images across y = 0 (the other half of the strip) and y = x (the neighbouring quadrant's strip)
lie on the far side of a mirror plane from every point of the wedge, so they are never closer
than the image's original; a square's own mirror across y = x is the strip it is pinned to by
its hairpin, a joint and not an interference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .module import Module, module_state
from .strip import POINT_NAMES

_IDX = {name: i for i, name in enumerate(POINT_NAMES)}
LONGERON_SEGMENTS = (("A", "B'"), ("B'", "B"), ("B", "C"), ("F", "E'"), ("E'", "E"), ("E", "D"))
"""The L1 longeron A-B'-B-C and the L2 longeron F-E'-E-D, segment by segment."""
PANEL_TRIANGLES = (("A", "B'", "E'"), ("A", "E'", "F"), ("B'", "B", "E"), ("B'", "E", "E'"),
                   ("B", "C", "D"), ("B", "D", "E"))
"""The three flat panels of a half-strip (ABEF's two parts and the end panel), two triangles each."""
_EPS = 1e-15


def _dot(u, v):
    return np.einsum("...i,...i->...", u, v)


def segment_segment_distance(p0, p1, q0, q1) -> np.ndarray:
    """Least distance between segments p0-p1 and q0-q1 (arrays (..., 3)), zero-length and
    parallel segments included: the closest-point parameters, each clamped to its segment."""
    u, v, r = p1 - p0, q1 - q0, p0 - q0
    a, e, b = _dot(u, u), _dot(v, v), _dot(u, v)
    c, f = _dot(u, r), _dot(v, r)
    a_pos, e_pos = a > _EPS, e > _EPS
    a_safe, e_safe = np.where(a_pos, a, 1.0), np.where(e_pos, e, 1.0)
    denom = a * e - b * b
    general = np.where(denom > _EPS * a_safe * e_safe, np.clip((b * f - c * e) / np.where(denom > 0, denom, 1.0), 0, 1), 0.0)
    t_free = (b * general + f) / e_safe
    s = np.where(t_free < 0, np.clip(-c / a_safe, 0, 1), np.where(t_free > 1, np.clip((b - c) / a_safe, 0, 1), general))
    t = np.clip(t_free, 0, 1)
    s = np.where(e_pos, s, np.clip(-c / a_safe, 0, 1))  # q is a point
    t = np.where(e_pos, t, 0.0)
    t = np.where(a_pos, t, np.where(e_pos, np.clip(f / e_safe, 0, 1), 0.0))  # p is a point
    s = np.where(a_pos, s, 0.0)
    return np.linalg.norm(r + u * s[..., None] - v * t[..., None], axis=-1)


def _over_triangle(p, a, b, c, n) -> np.ndarray:
    """Whether the foot of p on the plane of triangle abc (normal n) lies inside it."""
    inside = _dot(n, n) > _EPS
    for u, v in ((a, b), (b, c), (c, a)):
        inside = inside & (_dot(np.cross(v - u, p - u), n) >= 0)
    return inside


def _face_distance(p, a, b, c, n) -> np.ndarray:
    """Distance from p to the plane of triangle abc (normal n) where p's foot lies inside it, else inf."""
    height = np.abs(_dot(p - a, n)) / np.sqrt(np.maximum(_dot(n, n), _EPS))
    return np.where(_over_triangle(p, a, b, c, n), height, np.inf)


def _edge_distance(p0, p1, a, b, c) -> np.ndarray:
    return np.minimum.reduce([segment_segment_distance(p0, p1, u, v) for u, v in ((a, b), (b, c), (c, a))])


def point_triangle_distance(p, a, b, c) -> np.ndarray:
    """Least distance from points p to triangles abc (arrays (..., 3)); degenerate triangles
    fall back to their edges."""
    return np.minimum(_face_distance(p, a, b, c, np.cross(b - a, c - a)), _edge_distance(p, p, a, b, c))


def segment_triangle_distance(p0, p1, a, b, c) -> np.ndarray:
    """Least distance between segments p0-p1 and triangles abc; zero where the segment pierces one.
    Otherwise the closest pair has an end of the segment over the face or an edge of the triangle."""
    n = np.cross(b - a, c - a)
    h0, h1 = _dot(p0 - a, n), _dot(p1 - a, n)
    crossing = h0 * h1 < 0
    weight = np.where(crossing, h0 / np.where(crossing, h0 - h1, 1.0), 0.0)
    pierced = crossing & _over_triangle(p0 + (p1 - p0) * weight[..., None], a, b, c, n)
    least = np.minimum.reduce([_face_distance(p0, a, b, c, n), _face_distance(p1, a, b, c, n),
                               _edge_distance(p0, p1, a, b, c)])
    return np.where(pierced, 0.0, least)


def _pick(points: np.ndarray, names) -> list[np.ndarray]:
    """The named key points of every square: one array (..., N, items, 3) per column of `names`."""
    return [points[..., [_IDX[row[k]] for row in names], :] for k in range(len(names[0]))]


def square_pair_distances(points: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Least longeron-to-strip distance between every two squares of module points (..., N, 8, 3):
    (distances (..., pairs), the pairs (i, j) of 1-based squares, i < j)."""
    n = points.shape[-3]
    rows, cols = np.triu_indices(n, k=1)
    movers, targets = np.concatenate([rows, cols]), np.concatenate([cols, rows])  # both ways round
    p0, p1 = (s[..., movers, :, None, :] for s in _pick(points, LONGERON_SEGMENTS))
    a, b, c = (t[..., targets, None, :, :] for t in _pick(points, PANEL_TRIANGLES))
    least = segment_triangle_distance(p0, p1, a, b, c).min(axis=(-1, -2))  # (..., 2 pairs)
    distances = np.minimum(least[..., :rows.size], least[..., rows.size:])
    return distances, [(int(i) + 1, int(j) + 1) for i, j in zip(rows, cols)]


def wedge_violation(points: np.ndarray) -> float:
    """How far any key point leaves the arm's wedge 0 <= y <= x (m); the mirror argument above
    needs it to be ~0."""
    x, y = points[..., 0], points[..., 1]
    return float(max(np.max(-y), np.max(y - x), 0.0))


@dataclass(frozen=True)
class SequenceClearance:
    """Margin (distance less flange width, m) of every pair of squares along a release scheme:
    progress runs 0..len(scheme), step j covering [j, j+1] (the star at 0, flat at the end).
    A margin of -w means touching or penetrating: distance cannot measure depth."""

    progress: np.ndarray
    margin: np.ndarray  # (samples, pairs)
    pairs: tuple[tuple[int, int], ...]
    flange_width_m: float

    @property
    def least(self) -> float:
        return float(self.margin.min())

    def step_least(self, step: int) -> float:
        """Least margin over release step `step` (0-based), its start and end included."""
        inside = (self.progress >= step) & (self.progress <= step + 1)
        return float(self.margin[inside].min())

    def worst(self) -> tuple[float, tuple[int, int]]:
        """(progress, pair) where the margin is least."""
        sample, pair = np.unravel_index(int(np.argmin(self.margin)), self.margin.shape)
        return float(self.progress[sample]), self.pairs[pair]


def sequence_clearance(module: Module, scheme, flange_width_m: float, samples_per_step: int = 65) -> SequenceClearance:
    """Non-penetration margins of every configuration along every step's nominal path."""
    tau = np.linspace(0.0, 1.0, samples_per_step)
    progress, margins, pairs = [], [], ()
    for step in range(len(scheme)):
        distances, pairs = square_pair_distances(module_state(module, scheme, step, tau).points)
        progress.append(step + tau)
        margins.append(distances - flange_width_m)
    return SequenceClearance(np.concatenate(progress), np.concatenate(margins), tuple(pairs), float(flange_width_m))
