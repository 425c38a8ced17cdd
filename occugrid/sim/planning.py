"""Collision-free smooth closed loops through waypoints, for robots of a given clearance.

A loop is planned on a grid (A* preferring roomy cells), shortcut to a polyline whose every
point keeps `PLAN_SLACK` of room, and its corners rounded by corner cutting (Chaikin) within
distance `room(vertex)` of each vertex, so the smooth curve provably keeps room >= 0 everywhere.
`room(points)` is the caller's: metres a robot centre at each point has beyond what it needs
(it must be 1-Lipschitz, as distances minus constants are).
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from occugrid.errors import SimError

Room = Callable[[np.ndarray], np.ndarray]

PLAN_SLACK = 0.05  # room every grid cell on a planned path has, > half a diagonal step
CORNER_CUT = 0.35  # the most a corner is cut, metres from its vertex
PREFERRED_ROOM = 0.5  # A* pays extra for cells with less room than this
_CHAIKIN_ROUNDS = 5
_CHECK_STEP = 0.01


@dataclass(frozen=True)
class Grid:
    """Square cells of size `res` whose first cell's corner is (x0, y0); shape (ny, nx)."""

    x0: float
    y0: float
    res: float
    nx: int
    ny: int

    @classmethod
    def over(cls, bounds: tuple[float, float, float, float], res: float) -> Grid:
        """The cells covering the rectangle (xmin, ymin, xmax, ymax)."""
        xmin, ymin, xmax, ymax = bounds
        return cls(xmin, ymin, res, round((xmax - xmin) / res), round((ymax - ymin) / res))

    @property
    def shape(self) -> tuple[int, int]:
        return self.ny, self.nx

    def centers(self) -> np.ndarray:
        """Cell centres, shape (ny * nx, 2), row-major (index iy * nx + ix)."""
        xs = self.x0 + (np.arange(self.nx) + 0.5) * self.res
        ys = self.y0 + (np.arange(self.ny) + 0.5) * self.res
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx.ravel(), gy.ravel()], axis=1)


def components(free: np.ndarray) -> np.ndarray:
    """Labels of the 4-connected regions of a boolean (ny, nx) mask: 0 outside, 1 the largest,
    2 the next, and so on (ties by first cell in row-major order)."""
    ny, nx = free.shape
    flat = free.ravel()
    raw = np.zeros(flat.size, dtype=np.int64)
    sizes: list[int] = []
    for start in np.flatnonzero(flat):
        if raw[start]:
            continue
        label = len(sizes) + 1
        raw[start] = label
        queue, size = deque([int(start)]), 0
        while queue:
            cell = queue.popleft()
            size += 1
            y, x = divmod(cell, nx)
            for nb, ok in (
                (cell - 1, x > 0),
                (cell + 1, x < nx - 1),
                (cell - nx, y > 0),
                (cell + nx, y < ny - 1),
            ):
                if ok and flat[nb] and not raw[nb]:
                    raw[nb] = label
                    queue.append(nb)
        sizes.append(size)
    order = sorted(range(len(sizes)), key=lambda i: (-sizes[i], i))
    relabel = np.zeros(len(sizes) + 1, dtype=np.int64)
    relabel[[i + 1 for i in order]] = np.arange(1, len(sizes) + 1)
    return relabel[raw].reshape(ny, nx)


def _penalty(cell_room: np.ndarray) -> np.ndarray:
    return 1.0 + 3.0 * np.clip((PREFERRED_ROOM - cell_room) / PREFERRED_ROOM, 0.0, None)


def path_costs(grid: Grid, cell_room: np.ndarray, sources: list[int]) -> np.ndarray:
    """Cost (as `grid_path` counts it, in cells) of the cheapest path from each source cell to
    every cell, shape (len(sources), ny * nx); inf where no path leads."""
    ny, nx = grid.shape
    passable = (cell_room >= PLAN_SLACK).reshape(ny, nx)
    penalty = _penalty(cell_room).reshape(ny, nx)
    cost = np.full((len(sources), ny + 2, nx + 2), np.inf)
    for k, cell in enumerate(sources):
        cost[k, 1 + cell // nx, 1 + cell % nx] = 0.0
    inner = cost[:, 1:-1, 1:-1]
    steps = [(dx, dy, math.hypot(dx, dy)) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
    while True:
        before = inner.copy()
        for dx, dy, length in steps:
            came = cost[:, 1 - dy : 1 - dy + ny, 1 - dx : 1 - dx + nx] + length * penalty
            np.minimum(inner, np.where(passable, came, np.inf), out=inner)
        if np.array_equal(before, inner):
            return inner.reshape(len(sources), -1).copy()


def grid_path(grid: Grid, cell_room: np.ndarray, start: int, goal: int) -> list[int]:
    """Cells (flat indices) of the cheapest 8-connected path start -> goal through cells with
    room >= PLAN_SLACK; a step costs its length times a penalty for cells with little room."""
    nx = grid.nx
    passable = cell_room >= PLAN_SLACK
    penalty = _penalty(cell_room)
    gx, gy = goal % nx, goal // nx
    best = {start: 0.0}
    parent = {start: start}
    frontier = [(0.0, start)]
    steps = [(dx, dy, math.hypot(dx, dy)) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
    while frontier:
        _, cell = heapq.heappop(frontier)
        if cell == goal:
            break
        y, x = divmod(cell, nx)
        for dx, dy, length in steps:
            nxc, nyc = x + dx, y + dy
            if not (0 <= nxc < nx and 0 <= nyc < grid.ny):
                continue
            nb = nyc * nx + nxc
            if not passable[nb]:
                continue
            cost = best[cell] + length * penalty[nb]
            if cost < best.get(nb, math.inf):
                best[nb] = cost
                parent[nb] = cell
                heapq.heappush(frontier, (cost + math.hypot(nxc - gx, nyc - gy), nb))
    if goal not in parent:
        msg = "no collision-free path between two waypoints; the world has no room to drive"
        raise SimError(msg)
    path = [goal]
    while path[-1] != start:
        path.append(parent[path[-1]])
    return path[::-1]


def shortcut(points: np.ndarray, room: Room) -> np.ndarray:
    """The polyline from points[0] to points[-1] that jumps, from each kept vertex, to the farthest
    later point reachable in a straight line keeping room >= PLAN_SLACK - 0.01."""
    kept = [0]
    last = len(points) - 1
    while kept[-1] < last:
        i = kept[-1]
        candidates = np.arange(i + 1, last + 1)
        lengths = np.hypot(*(points[candidates] - points[i]).T)
        counts = np.maximum(np.ceil(lengths / _CHECK_STEP).astype(int), 1)
        owner = np.repeat(np.arange(len(candidates)), counts)
        frac = (
            np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        ) / np.repeat(counts, counts)
        probe = points[i] + frac[:, None] * (points[candidates[owner]] - points[i])
        worst = np.full(len(candidates), np.inf)
        np.minimum.at(worst, owner, room(probe))
        ok = np.flatnonzero(worst >= PLAN_SLACK - _CHECK_STEP)
        kept.append(int(candidates[ok[-1]]) if len(ok) else i + 1)
    return points[kept]


def round_corners(vertices: np.ndarray, room: Room) -> np.ndarray:
    """A smooth closed curve near the closed polygon `vertices`, never farther from vertex i than
    min(CORNER_CUT, room(vertex i)) where it cuts that corner."""
    nxt = np.roll(vertices, -1, axis=0)
    prv = np.roll(vertices, 1, axis=0)
    len_next = np.hypot(*(nxt - vertices).T)
    len_prev = np.hypot(*(vertices - prv).T)
    cut = np.minimum.reduce(
        [
            np.full(len(vertices), CORNER_CUT),
            np.maximum(room(vertices), 0.0),
            len_next / 2,
            len_prev / 2,
        ]
    )
    before = vertices + (prv - vertices) * (cut / np.maximum(len_prev, 1e-12))[:, None]
    after = vertices + (nxt - vertices) * (cut / np.maximum(len_next, 1e-12))[:, None]
    curve = np.stack([before, vertices, after], axis=1).reshape(-1, 2)
    for _ in range(_CHAIKIN_ROUNDS):
        ahead = np.roll(curve, -1, axis=0)
        curve = np.stack(
            [0.75 * curve + 0.25 * ahead, 0.25 * curve + 0.75 * ahead], axis=1
        ).reshape(-1, 2)
    return curve


def resample_closed(curve: np.ndarray, step: float) -> np.ndarray:
    """Points evenly spaced (about `step` apart) along the closed curve, starting at curve[0]."""
    closed = np.vstack([curve, curve[:1]])
    seg = np.hypot(*np.diff(closed, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-9])[:-1]
    closed = np.vstack([curve[keep], curve[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    n = max(round(arc[-1] / step), 3)
    s = np.arange(n) * (arc[-1] / n)
    return np.stack([np.interp(s, arc, closed[:, 0]), np.interp(s, arc, closed[:, 1])], axis=1)


def plan_loop(waypoints: np.ndarray, room: Room, grid: Grid, step: float = 0.01) -> np.ndarray:
    """A smooth closed loop (points `step` apart, starting near waypoints[0]) through the
    waypoints in order and back, with room >= 0 at every point."""
    centers = grid.centers()
    cell_room = room(centers)
    passable = np.flatnonzero(cell_room >= PLAN_SLACK)
    if len(passable) == 0:
        msg = "the world has no room to drive"
        raise SimError(msg)
    # A waypoint without room moves to the nearest cell that has some.
    cells = [int(passable[np.argmin(np.hypot(*(centers[passable] - w).T))]) for w in waypoints]
    legs = [
        shortcut(centers[grid_path(grid, cell_room, a, b)], room)[:-1]
        for a, b in zip(cells, cells[1:] + cells[:1], strict=True)
    ]
    vertices = np.concatenate(legs)
    if len(vertices) < 3:
        msg = "the waypoints of a loop are too close together to drive around"
        raise SimError(msg)
    loop = resample_closed(round_corners(vertices, room), step)
    if room(loop).min() < 0.0:
        msg = "the planned loop comes too close to an obstacle"
        raise SimError(msg)
    return loop
