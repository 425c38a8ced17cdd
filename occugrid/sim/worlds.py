"""Worlds the simulated robots drive in: wall segments and round obstacles in a walled arena.

`kth_stage(n)` gives the four fixed stages of the kit's DD2410 bags (1 empty, 2-4 increasingly
cluttered); `random_world(seed)` a fresh arena for hidden bags, whose free space is one connected
region wide enough for the robot; `lab_room()` the furnished 8 m room of the kit's Berkeley bags.
A world never changes: moving obstacles are the recorder's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occugrid.errors import SimError
from occugrid.sim import geometry, planning

ARENA_HALF = 2.25  # inner faces of the arena walls at +-2.25 m: a 4.5 m square
WALL_THICKNESS = 0.15
INNER_WALL_THICKNESS = 0.12
# Centre clearance every passage of a random world keeps free (the robots plan with less).
PASSAGE_CLEARANCE = 0.3
OBSTACLE_GAP = 0.5  # the least gap between two inner obstacles of a random world
MIN_FREE = 0.4  # the least part of a random world's arena that stays roomy
_ATTEMPTS = 100

Wall = tuple[tuple[float, float], tuple[float, float], float]  # centre line start, end; thickness


@dataclass(frozen=True, eq=False)
class World:
    """Static geometry: `segments` (N, 2, 2) wall faces, `circles` (M, 3) as (x, y, radius),
    `walls` the boxes the segments came from, and `interior` (xmin, ymin, xmax, ymax), the
    rectangle robots stay in."""

    name: str
    segments: np.ndarray
    circles: np.ndarray
    walls: tuple[Wall, ...]
    interior: tuple[float, float, float, float]

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point (P, 2) to the nearest wall face or obstacle rim."""
        return np.minimum(
            geometry.segment_distance(points, self.segments),
            geometry.circle_distance(points, self.circles),
        )


def arena_walls() -> list[Wall]:
    """The four walls of the arena, overlapping at the corners."""
    c = ARENA_HALF + WALL_THICKNESS / 2
    e = ARENA_HALF + WALL_THICKNESS
    return [
        ((-e, -c), (e, -c), WALL_THICKNESS),
        ((-e, c), (e, c), WALL_THICKNESS),
        ((-c, -e), (-c, e), WALL_THICKNESS),
        ((c, -e), (c, e), WALL_THICKNESS),
    ]


def make_world(
    name: str,
    inner_walls: list[tuple[tuple[float, float], tuple[float, float]]],
    circles: list[tuple[float, float, float]],
) -> World:
    """The arena plus inner walls (centre lines start->end) and circles (x, y, radius)."""
    walls = arena_walls() + [(a, b, INNER_WALL_THICKNESS) for a, b in inner_walls]
    return World(
        name=name,
        segments=np.concatenate([geometry.box_segments(a, b, t) for a, b, t in walls]),
        circles=np.asarray(circles, dtype=float).reshape(-1, 3),
        walls=tuple(walls),
        interior=(-ARENA_HALF, -ARENA_HALF, ARENA_HALF, ARENA_HALF),
    )


# Inner walls reaching into the arena walls start 0.05 m inside them.
_STAGES: dict[int, tuple[list, list]] = {
    1: ([], []),
    2: (
        [((-0.7, 1.0), (0.7, 1.0))],
        [(-1.2, -1.0, 0.15), (1.2, -1.1, 0.15), (0.4, -0.3, 0.2), (-1.4, 0.4, 0.12)],
    ),
    3: (
        [((-0.9, -2.3), (-0.9, -1.0)), ((0.8, 0.7), (2.3, 0.7))],
        [
            (-1.5, 1.3, 0.15),
            (0.1, 1.5, 0.18),
            (0.2, -0.6, 0.2),
            (1.5, -1.3, 0.15),
            (-1.6, -0.1, 0.12),
            (-0.4, 0.5, 0.1),
        ],
    ),
    4: (
        [
            ((-2.3, 0.4), (-1.0, 0.4)),
            ((0.0, 2.3), (0.0, 1.1)),
            ((1.0, -0.2), (2.3, -0.2)),
            ((-0.3, -2.3), (-0.3, -1.2)),
            ((-0.5, 0.1), (0.3, -0.5)),
        ],
        [
            (-1.6, 1.4, 0.15),
            (1.2, 1.4, 0.2),
            (1.5, -1.3, 0.15),
            (-1.5, -1.3, 0.18),
            (0.7, 0.6, 0.12),
            (-1.0, -0.4, 0.1),
        ],
    ),
}


def kth_stage(n: int) -> World:
    """Stage `n` (1-4) of the kit's DD2410 bags."""
    if n not in _STAGES:
        msg = f"there is no stage {n}; the DD2410 stages are 1, 2, 3 and 4"
        raise SimError(msg)
    walls, circles = _STAGES[n]
    return make_world(f"stage_{n}", walls, circles)


def random_world(seed: int) -> World:
    """A fresh arena with 1-4 inner walls and 2-7 round obstacles (fewer when no more fit), all
    placed from `seed`.

    A candidate obstacle is kept only if it is OBSTACLE_GAP away from the others and the cells
    with clearance >= PASSAGE_CLEARANCE stay one connected region covering at least MIN_FREE of
    the arena, so every part of the world stays reachable.
    """
    rng = np.random.default_rng([seed, 0x301D])
    want_walls = int(rng.integers(1, 5))
    want_circles = int(rng.integers(2, 8))
    walls: list[tuple[tuple[float, float], tuple[float, float]]] = []
    circles: list[tuple[float, float, float]] = []
    grid = planning.Grid.over((-ARENA_HALF, -ARENA_HALF, ARENA_HALF, ARENA_HALF), 0.05)
    centers = grid.centers()
    clearance = make_world("arena", [], []).distance(centers)
    for _attempt in range(_ATTEMPTS):
        if len(walls) == want_walls and len(circles) == want_circles:
            break
        add_wall = len(walls) < want_walls and (len(circles) == want_circles or rng.random() < 0.5)
        if add_wall:
            wall = _random_wall(rng)
            f = np.linspace(0.0, 1.0, 80)[:, None]
            probe = np.asarray(wall[0]) + f * (np.asarray(wall[1]) - np.asarray(wall[0]))
            gap = _gap(probe, walls, circles) - INNER_WALL_THICKNESS / 2
            to_new = geometry.segment_distance(
                centers, geometry.box_segments(*wall, INNER_WALL_THICKNESS)
            )
        else:
            circle = _random_circle(rng)
            gap = _gap(np.array([circle[:2]]), walls, circles) - circle[2]
            to_new = geometry.circle_distance(centers, np.array([circle]))
        if gap < OBSTACLE_GAP:
            continue
        trial = np.minimum(clearance, to_new)
        if _traversable((trial >= PASSAGE_CLEARANCE).reshape(grid.shape)):
            clearance = trial
            if add_wall:
                walls.append(wall)
            else:
                circles.append(circle)
    return make_world(f"random_{seed}", walls, circles)


def _random_wall(rng: np.random.Generator) -> tuple[tuple[float, float], tuple[float, float]]:
    if rng.random() < 0.5:
        # From an arena wall into the room, perpendicular to it.
        side = int(rng.integers(4))
        along = float(rng.uniform(-ARENA_HALF + 0.6, ARENA_HALF - 0.6))
        length = float(rng.uniform(0.8, 1.6))
        root, tip = ARENA_HALF + 0.05, ARENA_HALF - length
        sign = 1.0 if side % 2 else -1.0
        if side < 2:
            return (along, sign * root), (along, sign * tip)
        return (sign * root, along), (sign * tip, along)
    length = float(rng.uniform(0.6, 1.5))
    angle = float(rng.choice([0.0, np.pi / 2, rng.uniform(0.0, np.pi)]))
    cx, cy = rng.uniform(-ARENA_HALF + 0.7, ARENA_HALF - 0.7, size=2)
    dx, dy = np.cos(angle) * length / 2, np.sin(angle) * length / 2
    return (float(cx - dx), float(cy - dy)), (float(cx + dx), float(cy + dy))


def _random_circle(rng: np.random.Generator) -> tuple[float, float, float]:
    x, y = rng.uniform(-ARENA_HALF + 0.4, ARENA_HALF - 0.4, size=2)
    return float(x), float(y), float(rng.uniform(0.08, 0.25))


def _gap(
    points: np.ndarray,
    walls: list[tuple[tuple[float, float], tuple[float, float]]],
    circles: list[tuple[float, float, float]],
) -> float:
    """The least distance from the points to the inner obstacles (inf when there are none)."""
    segments = [geometry.box_segments(a, b, INNER_WALL_THICKNESS) for a, b in walls]
    to_walls = geometry.segment_distance(points, np.concatenate(segments)) if segments else [np.inf]
    to_circles = geometry.circle_distance(points, np.asarray(circles).reshape(-1, 3))
    return float(min(np.min(to_walls), np.min(to_circles)))


def _traversable(free: np.ndarray) -> bool:
    return bool(free.mean() >= MIN_FREE) and int(planning.components(free).max()) == 1


# The Berkeley lab room, in the odom frame of its bags (the robot starts at the origin facing +x):
# an 8 m square with a doorway in the north wall onto a corridor that runs on past both ends of
# the room (out of the laser's reach), so the laser sees through the door but never a closed
# corridor. Furniture is what a lidar 0.18 m above the floor sees: benches and cabinets with
# closed fronts as boxes, bins, chair bases and a round table's pedestal as circles.
LAB_ROOM_INTERIOR = (-3.5, -4.0, 4.5, 4.0)
LAB_WALL_THICKNESS = 0.15
LAB_DOORWAY = (1.8, 2.8)  # x extent of the gap in the north wall
LAB_CORRIDOR_WIDTH = 1.5
LAB_DOOR_VIEW = (2.3, 3.0)  # where one looks out of the doorway into the corridor from
_LAB_FURNITURE: list[Wall] = [
    ((-3.3, 0.2), (-3.3, 3.4), 0.4),  # shelf along the west wall
    ((-1.6, -3.625), (1.6, -3.625), 0.75),  # lab bench along the south wall
    ((-0.6, 1.65), (1.0, 1.65), 0.9),  # table in the middle of the room
    ((4.1, 0.6), (4.1, 2.4), 0.8),  # desk against the east wall
    ((2.4, -1.8), (2.8, -1.8), 0.4),  # a square pillar
    ((3.5, -3.8), (4.5, -3.8), 0.4),  # low cabinet in the south-east corner
    ((-2.6, -1.5), (-2.0, -1.5), 0.5),  # a trolley
]
_LAB_CIRCLES = [
    (-0.2, 2.45, 0.24),  # chairs at the middle table
    (0.6, 2.5, 0.24),
    (0.2, 0.85, 0.24),
    (-2.2, 2.8, 0.45),  # round table
    (1.2, 3.65, 0.2),  # bins by the door
    (3.2, 3.7, 0.18),
    (2.0, 1.9, 0.2),  # two stools
    (2.45, 2.25, 0.2),
    (-3.0, -3.6, 0.22),  # bin in the south-west corner
]


def lab_room() -> World:
    """The furnished lab room of the kit's Berkeley bags (about 8 x 8 m, with a doorway)."""
    xmin, ymin, xmax, ymax = LAB_ROOM_INTERIOR
    h = LAB_WALL_THICKNESS / 2
    t = LAB_WALL_THICKNESS
    door_w, door_e = LAB_DOORWAY
    far = ymax + t + LAB_CORRIDOR_WIDTH + h
    walls: list[Wall] = [
        ((xmin - t, ymin - h), (xmax + t, ymin - h), t),
        ((xmin - h, ymin - t), (xmin - h, ymax + t), t),
        ((xmax + h, ymin - t), (xmax + h, ymax + t), t),
        ((xmin - t, ymax + h), (door_w, ymax + h), t),
        ((door_e, ymax + h), (xmax + t, ymax + h), t),
        ((xmin - t, far), (xmax + 2.0, far), t),  # the corridor's far wall
        *_LAB_FURNITURE,
    ]
    return World(
        name="lab_room",
        segments=np.concatenate([geometry.box_segments(a, b, w) for a, b, w in walls]),
        circles=np.asarray(_LAB_CIRCLES, dtype=float),
        walls=tuple(walls),
        interior=LAB_ROOM_INTERIOR,
    )
