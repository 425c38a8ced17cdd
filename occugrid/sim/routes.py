"""The loops the two robots of a DD2410-style recording drive, chosen from a seed.

The other robot (the moving obstacle) circles a roomy spot; the mapping robot tours waypoints
spread over the rest of the world, never coming within `SEPARATION` of the other robot's loop,
so the two can never collide whatever their timing.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from occugrid.errors import SimError
from occugrid.sim import geometry, planning
from occugrid.sim.worlds import World

ROBOT_RADIUS = 0.105  # TurtleBot3 Burger footprint
OTHER_RADIUS = 0.1
SAFETY = 0.08  # what each robot keeps clear of walls and obstacles beyond its radius
SEPARATION = ROBOT_RADIUS + OTHER_RADIUS + 0.15  # closest approach of the two robots' centres
_GRID_RES = 0.05


@dataclass(frozen=True)
class Routes:
    """Closed loops (points 1 cm apart) of the mapping robot and of the other robot."""

    robot: np.ndarray
    other: np.ndarray


def kth_routes(world: World, rng: np.random.Generator) -> Routes:
    """Both robots' loops in `world`, drawn with `rng`."""
    grid = planning.Grid.over(world.interior, _GRID_RES)
    centers = grid.centers()

    def room_other(p: np.ndarray) -> np.ndarray:
        return world.distance(p) - (OTHER_RADIUS + SAFETY)

    other = planning.plan_loop(_circle_waypoints(world, grid, rng), room_other, grid)
    keep_out = geometry.polyline_segments(other[::2])

    def room_robot(p: np.ndarray) -> np.ndarray:
        return np.minimum(
            world.distance(p) - (ROBOT_RADIUS + SAFETY),
            geometry.segment_distance(p, keep_out) - SEPARATION,
        )

    room = room_robot(centers)
    labels = planning.components((room >= planning.PLAN_SLACK).reshape(grid.shape)).ravel()
    region = labels == 1
    roomy = region & (room >= 0.3)
    candidates = np.flatnonzero(roomy if roomy.sum() >= 20 else region)
    if len(candidates) < 20:
        msg = f"{world.name}: no room for the mapping robot to drive around the other robot"
        raise SimError(msg)
    cells = candidates[_spread_points(centers[candidates], int(rng.integers(5, 8)), rng)]
    legs = planning.path_costs(grid, room, cells.tolist())[:, cells] * grid.res
    order = _tour(centers[cells], legs)
    if rng.random() < 0.5:
        order = [order[0], *order[:0:-1]]
    robot = planning.plan_loop(centers[cells[order]], room_robot, grid)
    return Routes(robot=robot, other=other)


def _circle_waypoints(world: World, grid: planning.Grid, rng: np.random.Generator) -> np.ndarray:
    """4-6 points around a roomy spot, in turning order, at an irregular radius."""
    centers = grid.centers()
    clearance = world.distance(centers)
    best = np.flatnonzero(clearance >= np.quantile(clearance, 0.9))
    pick = int(rng.choice(best))
    center = centers[pick]
    radius = float(np.clip((clearance[pick] - 0.25) / 1.15, 0.3, 0.8))
    count = int(rng.integers(4, 7))
    angles = (np.arange(count) + rng.uniform(-0.2, 0.2, count)) * (2 * np.pi / count)
    angles = angles * (1 if rng.random() < 0.5 else -1) + rng.uniform(0, 2 * np.pi)
    radii = radius * rng.uniform(0.75, 1.15, count)
    return center + np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)


def _spread_points(points: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of `count` points far from each other (farthest-point sampling from a random one)."""
    chosen = [int(rng.integers(len(points)))]
    dist = np.hypot(*(points - points[chosen[0]]).T)
    for _ in range(count - 1):
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.hypot(*(points - points[chosen[-1]]).T))
    return np.array(chosen)


def _tour(points: np.ndarray, legs: np.ndarray) -> list[int]:
    """The order of the points (starting with 0) of the cheapest closed tour, where going from
    point a to b costs legs[a, b] metres and each turn of `t` radians 0.5 * t^2 metres more
    (turning back on itself costs ~5 m)."""

    def cost(order: list[int]) -> float:
        loop = points[order]
        step = np.roll(loop, -1, axis=0) - loop
        heading = np.arctan2(step[:, 1], step[:, 0])
        turn = np.angle(np.exp(1j * (heading - np.roll(heading, 1))))
        return float(legs[order, np.roll(order, -1)].sum() + 0.5 * (turn**2).sum())

    orders = ([0, *rest] for rest in itertools.permutations(range(1, len(points))))
    return min(orders, key=cost)
