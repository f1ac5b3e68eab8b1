"""Non-penetration of the strips: how close each longeron of one square comes to another square.

The rigid-panel model puts each TRAC longeron on one line; its flanges reach up to c (the
section's chord, deploy_ros.kinematics.section) from that line, pointing to whichever side. So a
configuration is free of interference when every longeron of one square keeps 2c from every
longeron of another (both flanges) and c from every panel of another (a sheet of negligible
thickness, bounded by longerons and battens). The margin is the least of those distances less
what they need; it bottoms out at -2c when longerons touch or cross (distance cannot measure depth).

Only the half-strips of one arm's frame are compared (the wedge 0 <= y <= x). Their mirror
images across y = 0 (the other half of the strip) and y = x (the neighbouring quadrant's strip)
lie on the far side of a mirror plane from every point of the wedge, so they are never closer
than the image's original; a square's own mirror across y = x is the strip it is pinned to by
its hairpin, a joint and not an interference.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .module import Module, module_state
from .strip import POINT_NAMES, gather, strip_members

_EPS = 1e-15


def _dot(u, v):
    """u . v over the last axis (3), component by component: broadcast operands are not expanded."""
    return u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1] + u[..., 2] * v[..., 2]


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


def _triangle_frames(a, b, c):
    """What the tests against triangles abc need, computed once per triangle: the normal
    n = (b - a) x (c - a) with n . a, and per edge uv its in-plane normal m = n x (v - u) with
    m . u. The foot of p lies inside when p . m >= m . u for every edge (the triple product
    ((v - u) x (p - u)) . n), at height (p . n - n . a) / |n| over the plane."""
    n = np.cross(b - a, c - a)
    edges = []
    for u, v in ((a, b), (b, c), (c, a)):
        inward = np.cross(n, v - u)
        edges.append((inward, _dot(inward, u)))
    return n, _dot(n, a), edges


def _over_triangle(p, n, edges) -> np.ndarray:
    """Whether the foot of p on the plane of a triangle (its _triangle_frames) lies inside it."""
    inside = _dot(n, n) > _EPS
    for inward, offset in edges:
        inside = inside & (_dot(p, inward) >= offset)
    return inside


def _face_distance(p, frames) -> np.ndarray:
    """Distance from p to the plane of a triangle (its _triangle_frames) where p's foot lies inside it, else inf."""
    n, offset, edges = frames
    height = np.abs(_dot(p, n) - offset) / np.sqrt(np.maximum(_dot(n, n), _EPS))
    return np.where(_over_triangle(p, n, edges), height, np.inf)


def _pierced(p0, p1, frames) -> np.ndarray:
    """Whether segments p0-p1 cross the plane of a triangle (its _triangle_frames) inside it."""
    n, offset, edges = frames
    h0, h1 = _dot(p0, n) - offset, _dot(p1, n) - offset
    crossing = h0 * h1 < 0
    weight = np.where(crossing, h0 / np.where(crossing, h0 - h1, 1.0), 0.0)
    inside = crossing & (_dot(n, n) > _EPS)
    for inward, along in edges:  # the crossing point's foot, p0 + (p1 - p0) weight, by linearity
        inside = inside & ((1 - weight) * _dot(p0, inward) + weight * _dot(p1, inward) >= along)
    return inside


def _edge_distance(p0, p1, a, b, c) -> np.ndarray:
    return np.minimum.reduce([segment_segment_distance(p0, p1, u, v) for u, v in ((a, b), (b, c), (c, a))])


def point_triangle_distance(p, a, b, c) -> np.ndarray:
    """Least distance from points p to triangles abc (arrays (..., 3)); degenerate triangles
    fall back to their edges."""
    return np.minimum(_face_distance(p, _triangle_frames(a, b, c)), _edge_distance(p, p, a, b, c))


def segment_triangle_distance(p0, p1, a, b, c) -> np.ndarray:
    """Least distance between segments p0-p1 and triangles abc; zero where the segment pierces one.
    Otherwise the closest pair has an end of the segment over the face or an edge of the triangle."""
    frames = _triangle_frames(a, b, c)
    least = np.minimum.reduce([_face_distance(p0, frames), _face_distance(p1, frames), _edge_distance(p0, p1, a, b, c)])
    return np.where(_pierced(p0, p1, frames), 0.0, least)


_SINGLE_FOLD_POINTS = {"B'": "B", "E'": "E"}
"""Without an inner fold (d1 = d2) B' is B and E' is E, point for point."""


def _distinct(members) -> list[tuple[str, ...]]:
    """Members that span something (no point repeated: a repeated point pads a member that does
    not exist, or is one made a point by a missing inner fold), each once."""
    seen, kept = set(), []
    for member in members:
        key = frozenset(member)
        if len(key) == len(member) and key not in seen:
            seen.add(key)
            kept.append(member)
    return kept


def _square_members(square) -> tuple[list, list, list]:
    """(longeron segments, panel triangles, free edges) of a square's layout by point name. Free
    edges: the panels' boundary edges that are not longerons (folds, battens, the centre edge)."""
    layout = strip_members(square.geometry)
    names = _SINGLE_FOLD_POINTS if square.geometry.single_fold else {}
    renamed = [[tuple(names.get(name, name) for name in member) for member in members]
               for members in (layout.longerons, layout.triangles,
                               [edge for poly in layout.panels for edge in zip(poly, poly[1:] + poly[:1])])]
    longerons, triangles, edges = (_distinct(members) for members in renamed)
    along = {frozenset(segment) for segment in longerons}
    return longerons, triangles, [edge for edge in edges if frozenset(edge) not in along]


def _members(module: Module):
    """Of every square: longeron segments (N, S, 2), panel triangles (N, T, 3) and free edges
    (N, E, 2) as key-point indices, each padded to the most any square has by repeating its last,
    and which key points end a longeron (N, 8)."""
    per_square = list(zip(*(_square_members(sq) for sq in module.squares)))
    index = []
    for kind in per_square:
        width = max(len(members) for members in kind)
        index.append(np.array([[[POINT_NAMES.index(name) for name in member]
                                for member in members + members[-1:] * (width - len(members))] for members in kind]))
    segments, triangles, free = index
    ends = np.zeros((module.n, len(POINT_NAMES)), dtype=bool)
    ends[np.arange(module.n)[:, None], segments.reshape(module.n, -1)] = True
    return segments, triangles, free, ends


def _longerons_to_panels(seg, points, ends, tri, free) -> np.ndarray:
    """Least distance from the longerons (segments seg (..., Q, S, 2, 3), key points (..., Q, 8, 3)
    of which `ends` (Q, 8) end one) to the panels (triangles tri (..., Q, T, 3, 3), free edges
    free (..., Q, E, 2, 3)) of another square: 0 where a longeron pierces a panel, else the least
    of a longeron end over a face and a longeron to a free edge, (..., Q). The panels' other edges
    are longerons, which the longeron-longeron distance covers with the larger allowance, or
    diagonals inside a flat convex panel, where the face or a boundary edge is as close; the
    members a missing inner fold makes points lie on the others."""
    frames = _triangle_frames(*(tri[..., None, :, k, :] for k in range(3)))  # each (..., Q, 1, T, ...)
    faces = np.where(ends[..., None], _face_distance(points[..., :, None, :], frames), np.inf)
    p0, p1 = seg[..., :, None, 0, :], seg[..., :, None, 1, :]  # (..., Q, S, 1, 3)
    pierced = _pierced(p0, p1, frames).any(axis=(-1, -2))
    to_edges = segment_segment_distance(p0, p1, free[..., None, :, 0, :], free[..., None, :, 1, :])
    least = np.minimum(faces.min(axis=(-1, -2)), to_edges.min(axis=(-1, -2)))
    return np.where(pierced, 0.0, least)


def square_pair_margins(module: Module, points: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Least clearance margin between every two squares of module points (..., N, 8, 3): the
    longeron-longeron distance less 2c and the longeron-panel distance less c, whichever is
    least, both ways round: (margins (..., pairs), the pairs (i, j) of 1-based squares, i < j)."""
    n = points.shape[-3]
    reach = module.section.reach_m
    segments, triangles, free, on_longeron = _members(module)
    seg, tri, edge = gather(points, segments), gather(points, triangles), gather(points, free)
    rows, cols = np.triu_indices(n, k=1)
    movers, targets = np.concatenate([rows, cols]), np.concatenate([cols, rows])  # both ways round
    ends = [seg[..., k, :] for k in range(2)]  # each (..., N, S, 3)
    p0, p1 = (end[..., rows, :, None, :] for end in ends)  # (..., pairs, S, 1, 3)
    q0, q1 = (end[..., cols, None, :, :] for end in ends)  # (..., pairs, 1, S, 3)
    to_longerons = segment_segment_distance(p0, p1, q0, q1).min(axis=(-1, -2)) - 2 * reach  # symmetric: once a pair
    to_panels = _longerons_to_panels(seg[..., movers, :, :, :], points[..., movers, :, :], on_longeron[movers],
                                     tri[..., targets, :, :, :], edge[..., targets, :, :, :]) - reach
    margins = np.minimum(to_longerons, np.minimum(to_panels[..., :rows.size], to_panels[..., rows.size:]))
    return margins, [(int(i) + 1, int(j) + 1) for i, j in zip(rows, cols)]


def wedge_violation(points: np.ndarray) -> float:
    """How far any key point leaves the arm's wedge 0 <= y <= x (m); the mirror argument above
    needs it to be ~0."""
    x, y = points[..., 0], points[..., 1]
    return float(max(np.max(-y), np.max(y - x), 0.0))


@dataclass(frozen=True)
class SequenceClearance:
    """Margin (m) of every pair of squares along a release scheme: progress runs 0..len(scheme),
    step j covering [j, j+1] (the star at 0, flat at the end). Negative: the squares interfere."""

    progress: np.ndarray
    margin: np.ndarray  # (samples, pairs)
    pairs: tuple[tuple[int, int], ...]
    reach_m: float

    @property
    def least(self) -> float:
        return float(self.margin.min())

    def step_least(self, step: int) -> float:
        """Least margin over release step `step` (0-based), its start and end included."""
        return float(self.step_pair_least(step).min())

    def step_pair_least(self, step: int) -> np.ndarray:
        """Least margin of each pair over release step `step` (0-based), (pairs,)."""
        inside = (self.progress >= step) & (self.progress <= step + 1)
        return self.margin[inside].min(axis=0)

    def worst(self) -> tuple[float, tuple[int, int]]:
        """(progress, pair) where the margin is least."""
        sample, pair = np.unravel_index(int(np.argmin(self.margin)), self.margin.shape)
        return float(self.progress[sample]), self.pairs[pair]


@lru_cache(maxsize=64)
def _step_margins(module: Module, scheme: tuple, step: int, samples: int) -> tuple[np.ndarray, tuple]:
    """Margins (samples, pairs) along release step `step` at `samples` evenly spaced progress values,
    and the pairs. Memoized (read-only): a study of drawn structures asks for a step's margins, and
    the dynamics it runs ask for the same step's contact."""
    tau = np.linspace(0.0, 1.0, samples)
    margins, pairs = square_pair_margins(module, module_state(module, scheme, step, tau).points)
    margins.flags.writeable = False
    return margins, tuple(pairs)


def sequence_clearance(module: Module, scheme, samples_per_step: int = 65) -> SequenceClearance:
    """Clearance margins of every configuration along every step's nominal path."""
    tau = np.linspace(0.0, 1.0, samples_per_step)
    steps = [_step_margins(module, tuple(scheme), step, samples_per_step) for step in range(len(scheme))]
    return SequenceClearance(np.concatenate([step + tau for step in range(len(scheme))]),
                             np.concatenate([margins for margins, _ in steps]), steps[-1][1], module.section.reach_m)


CONTACT_SAMPLES = 129
"""Configurations per release step the contact search scans before refining a crossing."""
CONTACT_TOLERANCE = 1e-9
"""Progress to which the contact is bisected."""


def contact_progress(module: Module, scheme, step: int, samples: int = CONTACT_SAMPLES) -> float | None:
    """Where release step `step` (0-based) jams: the first progress at which two squares, one of
    them released in the step, close to zero clearance, or None if the step's path stays clear.
    A pair already interfering at the step's start that the step draws apart does not jam it."""
    released = scheme[step].squares
    tau = np.linspace(0.0, 1.0, samples)
    margins, pairs = _step_margins(module, tuple(scheme), step, samples)
    moving = [p for p, (i, j) in enumerate(pairs) if i in released or j in released]
    if not moving:
        return None
    margin = margins[:, moving]
    closing = np.diff(margin, axis=0, prepend=2 * margin[:1] - margin[1:2]) < 0  # falling into the sample
    hits = np.argwhere((margin < 0) & closing)
    if not hits.size:
        return None
    first = int(hits[:, 0].min())
    if first == 0:
        return 0.0
    pair = moving[int(hits[hits[:, 0] == first][0, 1])]
    low, high = float(tau[first - 1]), float(tau[first])
    while high - low > CONTACT_TOLERANCE:
        middle = (low + high) / 2
        value = square_pair_margins(module, module_state(module, scheme, step, middle).points)[0][pair]
        low, high = (middle, high) if value >= 0 else (low, middle)
    return low
