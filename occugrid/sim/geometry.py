"""Plane geometry of worlds: wall boxes as segments, and distances from points to obstacles.

Distances are signed for circles (negative inside) and unsigned for segments; all functions take
(P, 2) arrays of points and are vectorized, chunked so that memory stays small.
"""

from __future__ import annotations

import numpy as np

_CHUNK = 4096


def box_segments(
    start: tuple[float, float], end: tuple[float, float], thickness: float
) -> np.ndarray:
    """The four sides (4, 2, 2) of a wall of `thickness` whose centre line runs start->end."""
    a = np.asarray(start, dtype=float)
    b = np.asarray(end, dtype=float)
    along = b - a
    normal = np.array([-along[1], along[0]]) / np.hypot(*along) * (thickness / 2)
    corners = np.array([a + normal, b + normal, b - normal, a - normal])
    return np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)


def segment_distance(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance from each point (P, 2) to the nearest of the segments (N, 2, 2); inf if N == 0."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(segments) == 0:
        return np.full(len(points), np.inf)
    a = segments[:, 0]
    e = segments[:, 1] - a
    length2 = np.maximum(np.einsum("ij,ij->i", e, e), 1e-300)
    out = np.empty(len(points))
    for lo in range(0, len(points), _CHUNK):
        p = points[lo : lo + _CHUNK, None, :] - a[None]
        u = np.clip(np.einsum("pij,ij->pi", p, e) / length2, 0.0, 1.0)
        d = p - u[..., None] * e[None]
        out[lo : lo + _CHUNK] = np.sqrt(np.einsum("pij,pij->pi", d, d).min(axis=1))
    return out


def circle_distance(points: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Signed distance from each point (P, 2) to the nearest circle (M, 3) rim; inf if M == 0."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(circles) == 0:
        return np.full(len(points), np.inf)
    out = np.empty(len(points))
    for lo in range(0, len(points), _CHUNK):
        p = points[lo : lo + _CHUNK, None, :] - circles[None, :, :2]
        out[lo : lo + _CHUNK] = (np.hypot(p[..., 0], p[..., 1]) - circles[None, :, 2]).min(axis=1)
    return out


def polyline_segments(points: np.ndarray, closed: bool = True) -> np.ndarray:
    """The segments (N, 2, 2) joining consecutive points, and the last to the first if closed."""
    points = np.asarray(points, dtype=float)
    ends = np.roll(points, -1, axis=0) if closed else points[1:]
    starts = points if closed else points[:-1]
    return np.stack([starts, ends], axis=1)
