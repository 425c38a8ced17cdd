"""The DD2410 grid API: `GridMap`, the course's `raytrace`, its vectorized twin, cell values.

Everything here mirrors the course's own files so that a `mapping.py` written for the course runs
unchanged (the top-level `grid_map` module students import is this `GridMap`). It holds no
mapping solution: tracing a ray is a helper the course gives to students.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from occugrid.kth_msgs import Header, MapMetaData, OccupancyGrid, Point, Pose, Quaternion


class CellValues(NamedTuple):
    """The four values a DD2410 map holds, in the order `Mapping.__init__` takes them."""

    unknown: int
    free: int
    c_space: int
    occupied: int


KTH_CELLS = CellValues(unknown=-1, free=0, c_space=-128, occupied=-2)
"""The course's cell values. It wrote c-space as int8(128) and occupied as int8(254), costmap
bytes that wrap to -128 and -2; numpy 2 refuses `np.int8(254)`, so the wrapped values are used."""

KTH_GEOMETRY: Mapping[str, Any] = MappingProxyType(
    {
        "frame_id": "odom",
        "resolution": 0.025,
        "width": 300,
        "height": 300,
        "map_origin_x": -3.75,
        "map_origin_y": -3.75,
        "map_origin_yaw": 0.0,
    }
)
"""The course's map, as keyword arguments of `GridMap`: 7.5 m x 7.5 m at 2.5 cm, centred on the
odometry origin. `GridMap(**KTH_GEOMETRY)` is the all-unknown map a run starts from."""

KTH_RADIUS = 5
"""The course's inflation radius, in cells."""


def get_yaw(q: Any) -> float:
    """The yaw of quaternion `q` (fields x, y, z, w), by the course's formula."""
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


class GridMap:
    """The course's map: an int8 array of shape (height, width), indexed `grid_map[x, y]`.

    `x` is the column and `y` the row, as in the course. Besides the course's integer indices,
    `grid_map[xs, ys]` takes numpy index arrays and slices, so a vectorized solution can use the
    public API: `grid_map[x0:x1, y0:y1]` is the (y1 - y0, x1 - x0) block (row = y). Reads return
    copies; negative indices wrap around like numpy's (the course's map did too), so check bounds.
    """

    def __init__(  # noqa: PLR0917  # the course's signature, positional arguments and all
        self,
        frame_id: str = "map",
        resolution: float = 0.05,
        width: int = 5,
        height: int = 5,
        map_origin_x: float = 0,
        map_origin_y: float = 0,
        map_origin_yaw: float = 0,
        default_value: int = -1,
    ) -> None:
        # Name-mangled like the course's, so students go through the API; the runner reads the
        # cells through `data` / `to_numpy()`.
        self.__frame_id = frame_id
        self.__resolution = resolution
        self.__width = int(width)
        self.__height = int(height)
        self.__origin = Pose(
            point=Point(x=float(map_origin_x), y=float(map_origin_y), z=0.0),
            quaternion=Quaternion(
                x=0.0, y=0.0, z=math.sin(map_origin_yaw * 0.5), w=math.cos(map_origin_yaw * 0.5)
            ),
        )
        self.__map = np.full((self.__height, self.__width), default_value, dtype=np.int8)

    def __getitem__(self, pos: tuple[Any, Any]) -> Any:
        x, y = pos
        value = self.__map[_index(y), _index(x)]
        return value.copy() if isinstance(value, np.ndarray) else value

    def __setitem__(self, pos: tuple[Any, Any], value: Any) -> None:
        x, y = pos
        self.__map[_index(y), _index(x)] = value
        if _write_observer is not None:
            _write_observer(self, x, y, value)

    def get_resolution(self) -> float:
        return self.__resolution

    def get_width(self) -> int:
        return self.__width

    def get_height(self) -> int:
        return self.__height

    def get_origin(self) -> Pose:
        """The world pose of cell (0, 0)'s corner, a course `local.geometry_msgs.Pose` (the
        course returned its own object too)."""
        return self.__origin

    def get_frame_id(self) -> str:
        return self.__frame_id

    @property
    def data(self) -> np.ndarray:
        """A read-only view of the cells, shape (height, width), row = y."""
        view = self.__map.view()
        view.flags.writeable = False
        return view

    def to_numpy(self) -> np.ndarray:
        """A copy of the cells, shape (height, width), row = y."""
        return self.__map.copy()

    def to_message(self) -> Any:
        """The map as the course's local OccupancyGrid with row-major data (index y * width + x).

        Every part is a new object: the course's classes share their defaults."""
        origin = self.__origin
        return OccupancyGrid(
            header=Header(frame_id=self.__frame_id),
            info=MapMetaData(
                resolution=self.__resolution,
                width=self.__width,
                height=self.__height,
                origin=Pose(
                    point=Point(x=origin.position.x, y=origin.position.y, z=origin.position.z),
                    quaternion=Quaternion(
                        x=origin.orientation.x,
                        y=origin.orientation.y,
                        z=origin.orientation.z,
                        w=origin.orientation.w,
                    ),
                ),
            ),
            data=self.__map.reshape(-1).tolist(),
        )

    def __repr__(self) -> str:
        return (
            f"GridMap(frame_id={self.__frame_id!r}, resolution={self.__resolution}, "
            f"width={self.__width}, height={self.__height})"
        )


WriteObserver = Callable[[GridMap, Any, Any, Any], None]
_write_observer: WriteObserver | None = None


@contextmanager
def observing_writes(observer: WriteObserver) -> Iterator[None]:
    """Call `observer(grid_map, x, y, value)` after every `grid_map[x, y] = value` of any GridMap
    while the block runs (the runner uses it to see which cells a scan set occupied, whatever
    the solution overwrites later)."""
    global _write_observer  # noqa: PLW0603  # one observer for the one solution a process runs
    previous, _write_observer = _write_observer, observer
    try:
        yield
    finally:
        _write_observer = previous


def written_cells(grid_map: GridMap, x: Any, y: Any, value: Any) -> tuple[np.ndarray, np.ndarray]:
    """The cells a completed `grid_map[x, y] = value` wrote, as flat indices `y * width + x`
    (negative indices wrapped, slices expanded, as numpy resolved them) and their values."""
    width, height = grid_map.get_width(), grid_map.get_height()
    cols, rows = _expanded(x, width), _expanded(y, height)
    if isinstance(x, slice) or isinstance(y, slice):
        rows, cols = rows.reshape(-1, 1), cols.reshape(1, -1)  # a block, as numpy indexes it
    rows, cols = np.broadcast_arrays(rows, cols)
    values = np.broadcast_to(np.asarray(value), rows.shape)
    cells = (rows % height) * width + cols % width
    return cells.reshape(-1), values.reshape(-1)


def _expanded(i: Any, size: int) -> np.ndarray:
    """One axis of a write's index as an integer array (a slice becomes its range)."""
    if isinstance(i, slice):
        return np.arange(*i.indices(size))
    return np.asarray(_index(i), dtype=np.int64)


def _index(i: Any) -> Any:
    """A numpy index for one axis: scalars through `int()` like the course's `__setitem__`,
    slices as they are, sequences as integer arrays (float ones truncated like `int()`)."""
    if isinstance(i, slice):
        return i
    if isinstance(i, np.ndarray | list | tuple):
        arr = np.asarray(i)
        return arr.astype(np.int64) if arr.dtype.kind == "f" else arr
    return int(i)


def raytrace(start: tuple[int, int], end: tuple[int, int]) -> list[tuple[int, int]]:
    """The cells the course's `raytrace` visits from `start` to `end`: a 4-connected walk that
    includes `start` and excludes `end`; `start == end` gives [].

    Each of the |dx| + |dy| steps records the current cell, then steps along x when the error
    term is positive, else along y; when the error is exactly zero (the line passes through a
    cell corner) the cell one step along x is recorded as well before stepping along y.
    """
    x, y = int(start[0]), int(start[1])
    end_x, end_y = int(end[0]), int(end[1])
    dx, dy = abs(end_x - x), abs(end_y - y)
    x_inc = 1 if end_x > x else -1
    y_inc = 1 if end_y > y else -1
    error = dx - dy
    dx *= 2
    dy *= 2
    traversed = []
    for _ in range(abs(end_x - x) + abs(end_y - y)):
        traversed.append((x, y))
        if error > 0:
            x += x_inc
            error -= dy
        else:
            if error == 0:
                traversed.append((x + x_inc, y))
            y += y_inc
            error += dx
    return traversed


class Rays(NamedTuple):
    """The cells of many rays, concatenated ray after ray, each ray's cells in `raytrace` order;
    `lengths[i]` is the number of cells of ray i."""

    x: np.ndarray
    y: np.ndarray
    lengths: np.ndarray


def raytrace_many(start: tuple[int, int], ends: Any) -> Rays:
    """`raytrace(start, end)` for every row of `ends` (shape (n, 2)) at once, cell for cell.

    Why it is the same walk: with a = x steps and b = y steps taken so far, the course's error
    term is dx(2b + 1) - dy(2a + 1). So the walk steps along x exactly when the line from cell
    centre to cell centre crosses the next vertical cell border, at t = (2a + 1) / 2dx, before
    the next horizontal one, at t = (2b + 1) / 2dy; on a tie (error 0) y goes first and the cell
    one step along x is recorded as an extra. Counting, in integers, how many borders of the
    other axis come before each border crossing gives every step's position in its ray.
    """
    ends = np.asarray(ends, dtype=np.int64).reshape(-1, 2)
    sx, sy = int(start[0]), int(start[1])
    dx = np.abs(ends[:, 0] - sx)
    dy = np.abs(ends[:, 1] - sy)
    x_inc = np.where(ends[:, 0] > sx, 1, -1)
    y_inc = np.where(ends[:, 1] > sy, 1, -1)
    steps = dx + dy
    first = np.cumsum(steps) - steps  # where each ray's steps start in the flat arrays
    total = int(steps.sum())

    # Crossing a of a vertical border (x step number a, 0-based). Horizontal borders crossed
    # before it (ties count as before: y goes first): #{b : (2b + 1) dx <= (2a + 1) dy}.
    ray_x = np.repeat(np.arange(len(ends)), dx)
    a = np.arange(ray_x.size) - np.repeat(np.cumsum(dx) - dx, dx)
    b_before = ((2 * a + 1) * dy[ray_x] + dx[ray_x]) // (2 * dx[ray_x])
    # Crossing b of a horizontal border. Vertical borders strictly before it:
    # #{a : (2a + 1) dy < (2b + 1) dx} = ceil(((2b + 1) dx - dy) / 2dy), at most dx.
    ray_y = np.repeat(np.arange(len(ends)), dy)
    b = np.arange(ray_y.size) - np.repeat(np.cumsum(dy) - dy, dy)
    a_before = np.minimum(((2 * b + 1) * dx[ray_y] + dy[ray_y] - 1) // (2 * dy[ray_y]), dx[ray_y])

    # Steps taken along x and along y after each crossing, at the crossing's place in its ray.
    after_x = np.empty(total, dtype=np.int64)
    after_y = np.empty(total, dtype=np.int64)
    slot = first[ray_x] + a + b_before
    after_x[slot], after_y[slot] = a + 1, b_before
    slot = first[ray_y] + b + a_before
    after_x[slot], after_y[slot] = a_before, b + 1

    # The walk records the cell before each step: the start, then the cell after each crossing
    # but the last one (the end).
    walk_x = np.empty(total, dtype=np.int64)
    walk_y = np.empty(total, dtype=np.int64)
    walk_x[1:], walk_y[1:] = after_x[:-1], after_y[:-1]
    starts = first[steps > 0]
    walk_x[starts] = 0
    walk_y[starts] = 0

    # The tie extras: a horizontal crossing at the same t as the next vertical one.
    tie = (a_before < dx[ray_y]) & ((2 * b + 1) * dx[ray_y] == (2 * a_before + 1) * dy[ray_y])
    extra_after = np.zeros(total, dtype=np.int64)
    extra_after[first[ray_y[tie]] + b[tie] + a_before[tie]] = 1
    place = np.arange(total) + np.cumsum(extra_after) - extra_after
    out_x = np.empty(total + int(extra_after.sum()), dtype=np.int64)
    out_y = np.empty_like(out_x)
    out_x[place], out_y[place] = walk_x, walk_y
    has_extra = extra_after == 1
    out_x[place[has_extra] + 1] = walk_x[has_extra] + 1
    out_y[place[has_extra] + 1] = walk_y[has_extra]

    # Steps to cells: every ray walks from the start with its own signs.
    lengths = steps + np.bincount(ray_y[tie], minlength=len(ends))
    ray_of_cell = np.repeat(np.arange(len(ends)), lengths)
    return Rays(
        x=sx + x_inc[ray_of_cell] * out_x,
        y=sy + y_inc[ray_of_cell] * out_y,
        lengths=lengths,
    )
