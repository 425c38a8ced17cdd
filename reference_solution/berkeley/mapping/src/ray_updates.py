"""The Berkeley references' vectorized core: a scan's rays traced through the grid, their
log-odds updates applied in ray order, and the cube list's points and colours kept up to date.

`RayUpdates` is a mixin of the lab's `OccupancyGrid2d` in both of its forms: the ROS 1 node
(`src/occupancy_grid_2d.py` beside this file, rospy) and the ROS 2 node
(`reference_solution/berkeley_ros2/mapping/occupancy_grid_2d.py`, rclpy, which reaches
this file as `mapping.ray_updates`, a symbolic link to it). It reads the attributes the lab's
`load_parameters` sets, under the lab's names in both forms (`_x_num`, `_x_min`, `_x_res`, ...,
`_occupied_update`, `_free_threshold`, `_random_downsample`) and the map `_map`, and imports
nothing of ROS, so one copy serves both. Like the references it is never shipped to students.

What `update_map` computes for each scan (the lab's loop over `(idx, r)` of the ranges, in that
order):

- one `np.random.rand()` per ray; the ray is dropped when it is `> random_downsample` (drawn for
  NaN rays too, as the lab's loop draws before its NaN check, so a seed keeps the same rays);
- NaN rays are skipped; so are `r > range_max` and `r < range_min` (the LDS-01's no-return 0.0);
  `r == range_max` is used;
- the ray leaves the sensor at `(sensor_x, sensor_y)` with the angle
  `yaw + angle_min + idx * angle_increment`;
- the voxel of the scan point, `point_to_voxel(x + r cos, y + r sin)`, gets
  `min(occupied_threshold, l + occupied_update)`; every other voxel the ray passes on its way
  from the sensor gets `max(free_threshold, l + free_update)`; each voxel at most once per ray;
- voxels outside the grid are skipped, never wrapped (inside the grid, the lab's truncating
  `int()` and `floor` agree; the strip within one voxel below `x_min` / `y_min` that `int()`
  folds into row 0 counts as outside here).

"The voxels the ray passes" are all those the segment from the sensor to the scan point goes
through (the exact traversal: the limit of the handout's `numpy.arange` walk as its step goes to
zero). A walk with a step of a fraction of the resolution visits a subset of them: it can miss a
voxel the ray only clips at a corner, for a length shorter than the step. Such differences are
legitimate; the grader's tolerance admits them and a wrong update rule does not hide in them.

It is vectorized across all rays of a scan but keeps the per-ray semantics exactly: the updates a
voxel gets are applied in ray order, each clamped, with the same float operations as the lab's
sequential loop (see `apply_updates`), so given the same voxels per ray the two maps are equal bit
for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


class RayUpdates:
    """The map's updates from laser scans, for a class that has the lab's grid attributes."""

    def prepare_rays(self) -> None:
        """Set up what the updates reuse from scan to scan; call once the parameters are loaded
        and `_map` is made."""
        # The grid as columns (rows u = x, v = y) for trace_rays, which works on both at once.
        self._origin = np.array([[self._x_min], [self._y_min]])
        self._res = np.array([[self._x_res], [self._y_res]])
        self._shape = np.array([[self._x_num], [self._y_num]], dtype=np.uint64)
        # (value, hit, count) -> value after `count` such updates, filled by apply_updates.
        self._run_ends: dict[tuple[float, int, int], float] = {}
        # The cubes the cube list last showed, kept so that only changed voxels get new colours.
        self._cube_points: list[Any] | None = None
        self._cube_colors: list[Any] = []
        self._shown = np.empty(0)
        self._colour_of: dict[float, Any] = {}

    def update_map(self, sensor_x: float, sensor_y: float, yaw: float, msg: Any) -> tuple[int, int]:
        """Update `_map` with the rays of the LaserScan `msg` seen from the sensor's pose; return
        how many kept rays were skipped as too far and as too near (for the caller's warning)."""
        # The lab's loop draws one random number per ray, in order, before anything else.
        # A NaN range fails every comparison, so the rays below are never NaN.
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        kept = np.random.rand(ranges.size) <= self._random_downsample
        too_far = np.count_nonzero(kept & (ranges > msg.range_max))
        too_near = np.count_nonzero(kept & (ranges < msg.range_min))
        used = np.flatnonzero(kept & (ranges >= msg.range_min) & (ranges <= msg.range_max))

        # Get angle of each ray in fixed frame, in the lab's order of operations.
        angles = yaw + msg.angle_min + used * msg.angle_increment

        # Walk along each ray from the scan point to the sensor; update every voxel it passes
        # once: the scan point's voxel as occupied, the others as free.
        # trace_rays' updates come by voxel, then ray: the order apply_updates sorts them into,
        # so they go to its second half directly, as trace_rays' keys with the ray bits cleared.
        key, bits = self._trace_keys(sensor_x, sensor_y, angles, ranges[used])
        ray_bits = ((1 << bits) - 1) << 1
        self._apply_runs(key & ~ray_bits, bits + 1)
        return int(too_far), int(too_near)

    def trace_rays(
        self, sensor_x: float, sensor_y: float, angles: np.ndarray, ranges: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The voxel updates of rays from (sensor_x, sensor_y): flat arrays `(ray, cell, hit)`
        with `cell = ii * y_num + jj` inside the grid, each (ray, cell) once, `hit` True for the
        voxel of the scan point and False for the voxels the ray passes before it; sorted by
        cell, then ray.

        In voxel units (u, v) = ((x - x_min) / x_res, (y - y_min) / y_res) the voxel (ii, jj)
        is the unit square [ii, ii + 1) x [jj, jj + 1) and the ray is (u0, v0) + t (du, dv) for
        t in [0, 1]. It passes the voxel it starts in, and one more wherever u or v crosses an
        integer: the voxel just past that crossing, both coordinates taken just past it (so a
        ray through a voxel corner goes on diagonally, not through the voxels beside the corner).
        """
        key, bits = self._trace_keys(sensor_x, sensor_y, angles, ranges)
        return (key >> 1) & ((1 << bits) - 1), key >> (bits + 1), (key & 1).astype(bool)

    def _trace_keys(
        self, sensor_x: float, sensor_y: float, angles: np.ndarray, ranges: np.ndarray
    ) -> tuple[np.ndarray, int]:
        """trace_rays' updates packed as sorted keys `cell << (bits + 1) | ray << 1 | hit`, and
        `bits`."""
        n = ranges.size
        # rows: u, v; columns: rays. a0 is the sensor, a1 the scan points.
        origin, res = self._origin, self._res
        sensor = np.array([[sensor_x], [sensor_y]])
        a0 = (sensor - origin) / res
        # a1 = (sensor + ranges * (cos, sin) - origin) / res, the same operations in place.
        a1 = np.empty((2, n))
        np.cos(angles, out=a1[0])
        np.sin(angles, out=a1[1])
        a1 *= ranges
        a1 += sensor
        a1 -= origin
        a1 /= res
        d = a1 - a0
        first, last = np.floor(a0), np.floor(a1)  # the sensor's cell, the scan points' cells

        # The integers a ray crosses on an axis are low + 1, ..., low + count. List them all:
        # the u crossings ray by ray, then the v crossings, and where on the ray they lie.
        count = np.abs(last - first).astype(np.int64).ravel()
        total = count.cumsum()
        index = np.arange(2 * n).repeat(count)  # axis * n + ray
        u_count = int(total[n - 1]) if n else 0
        line = (np.minimum(first, last).ravel() + 1.0 - (total - count))[index]
        line += np.arange(index.size)
        t = (line - a0.ravel().repeat((u_count, index.size - u_count))) / d.ravel()[index]
        ray = index
        ray[u_count:] -= n

        # Each crossing's point, taken exactly on the integer it crosses, and the voxel past it.
        step = d.take(ray, axis=1)
        point = a0 + t * step
        point[0, :u_count] = line[:u_count]
        point[1, u_count:] = line[u_count:]

        # Every voxel a ray passes (the one it starts in, then one past each crossing), then
        # the one it ends in: the scan point's voxel, as point_to_voxel gives it. A tag per
        # voxel: ray << 1 | hit.
        start = np.where(d < 0, np.ceil(a0) - 1.0, first)  # _voxel_past(a0, d)
        voxels = np.concatenate([start, _voxel_past(point, step), last], axis=1)
        voxels = voxels.astype(np.int64)
        twice = np.arange(0, 2 * n, 2)
        tags = np.concatenate([twice, ray << 1, twice + 1])
        # Inside the grid: 0 <= voxel < shape on both axes. Read as unsigned, a negative voxel
        # is huge, so one comparison does both bounds.
        ok = voxels.view(np.uint64) < self._shape
        inside = ok[0] & ok[1]

        # Sorted by (cell, ray, hit), the entries of one ray in one voxel are next to each
        # other: keep only the last. That is the hit where the ray ends in the voxel (so it is
        # not also passed there), and one of the two entries where the ray passes a corner
        # (both of its crossings there give the voxel past it).
        bits = max(n, 1).bit_length()
        key = ((voxels[0] * self._y_num + voxels[1]) << (bits + 1) | tags)[inside]
        if (self._x_num * self._y_num) << (bits + 1) <= 1 << 31:
            key = key.astype(np.int32)  # every key fits, and 32-bit keys sort twice as fast
        key.sort()
        voxel_ray = key >> 1
        return np.concatenate((key[:-1][voxel_ray[1:] != voxel_ray[:-1]], key[-1:])), bits

    def apply_updates(self, rays: np.ndarray, cells: np.ndarray, hits: np.ndarray) -> None:
        """Apply the updates as the lab's loop does: ray after ray, each clamped at once.

        Updates of different voxels commute, so only each voxel's own sequence matters, in ray
        order. That sequence is a few runs of equal updates (free while rays pass the voxel,
        occupied while they end in it), and m equal updates from the value l always end at the
        same value: `_run_end` computes it with the lab's float operations, one update after the
        other, and it is remembered. The map takes few distinct values (sums of the updates,
        clamped), so after a few scans nearly every run is one dictionary look-up.
        """
        if cells.size == 0:
            return
        order = (cells * (int(rays.max()) + 1) + rays).argsort(kind="stable")
        self._apply_runs(cells[order].astype(np.int64) << 1 | hits[order], 1)

    def _apply_runs(self, codes: np.ndarray, shift: int) -> None:
        """apply_updates of the updates `cell << shift | hit`, sorted by voxel and by ray within
        a voxel."""
        if codes.size == 0:
            return
        # A run starts at each new voxel and wherever the kind of update changes: wherever the
        # code changes.
        edges = np.concatenate(([True], codes[1:] != codes[:-1], [True])).nonzero()[0]
        starts = edges[:-1]
        run_codes = codes[starts]
        run_cells = run_codes >> shift
        new_voxel = np.ones(starts.size, bool)
        new_voxel[1:] = run_cells[1:] != run_cells[:-1]
        voxels = run_cells[new_voxel]

        # Each voxel's value, taken from the map once and put back once.
        values = self._map.reshape(-1)[voxels].tolist()
        ends = self._run_ends
        if len(ends) > 65536:  # only with parameters that make the map take many values
            ends.clear()
        runs = zip(
            (new_voxel.cumsum() - 1).tolist(),
            (run_codes & 1).tolist(),
            (edges[1:] - starts).tolist(),
            strict=True,
        )
        for k, h, m in runs:
            end = ends.get((values[k], h, m))
            if end is None:
                end = ends[values[k], h, m] = self._run_end(values[k], h, m)
            values[k] = end
        self._map.reshape(-1)[voxels] = values

    def _run_end(self, value: float, hit: int, count: int) -> float:
        """The value after `count` occupied (`hit`) or free updates from `value`, each clamped:
        min(occupied_threshold, l + occupied_update) or max(free_threshold, l + free_update), as
        the lab writes them. Once an update leaves the value as it is, so do all the others."""
        if hit:
            clamp, bound, update = min, self._occupied_threshold, self._occupied_update
        else:
            clamp, bound, update = max, self._free_threshold, self._free_update
        bound, update = float(bound), float(update)
        for _ in range(count):
            new = clamp(bound, value + update)
            if new == value:
                break
            value = new
        return value

    def cubes(
        self,
        voxel_center: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
        point: Callable[[float, float], Any],
        colour: Callable[[float], Any],
    ) -> tuple[list[Any], list[Any]]:
        """The lab's cube list as (points, colours): one cube per voxel at its centre, ii outer
        and jj inner, `point(x, y)` at `voxel_center(ii, jj)` coloured `colour(l)` with l the
        voxel's log-odds. The centres never move and few voxels change from one scan to the
        next: the points are built once (and shared by every marker: never changed), and a
        colour only for a voxel whose value moved. A map takes few distinct values (sums of the
        updates, clamped), so colours are shared between voxels of equal value. Both lists are
        the mixin's own: a marker takes copies of them (extending its own lists, which copies
        the references and skips a message setter's check of every element)."""
        values = self._map.ravel()
        if self._cube_points is None:
            ii, jj = np.divmod(np.arange(values.size), self._y_num)
            xs, ys = voxel_center(ii, jj)
            self._cube_points = [point(x, y) for x, y in zip(xs.tolist(), ys.tolist(), strict=True)]
            self._cube_colors = [None] * values.size
            self._shown = np.full(values.size, np.nan)
            self._colour_of = {}
        changed = (values != self._shown).nonzero()[0]
        new = values[changed]
        self._shown[changed] = new
        if len(self._colour_of) > 4096:
            self._colour_of.clear()
        for k, value in zip(changed.tolist(), new.tolist(), strict=True):
            shade = self._colour_of.get(value)
            if shade is None:
                shade = self._colour_of[value] = colour(value)
            self._cube_colors[k] = shade
        return self._cube_points, self._cube_colors


def _voxel_past(a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The integer cell of coordinate `a` just past it when moving by `d`: floor when growing
    (or still), ceil - 1 when shrinking, so a point on a cell boundary counts where it goes."""
    return np.where(d < 0, np.ceil(a) - 1.0, np.floor(a))
