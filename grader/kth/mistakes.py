"""Common DD2410 mistakes, each made on purpose in a copy of the reference, for the grader's hints.

The grader runs these like solutions (inside the sandbox, next to the reference's `mapping.py`,
which this file imports the way a course file would); when a submission's output equals one of
them, its report names the mistake (`grader.kth.grade.MISTAKES` holds the hints).
"""

from __future__ import annotations

import copy
from math import cos, sin

import numpy as np
from local.map_msgs import OccupancyGridUpdate
from mapping import Mapping, _in_bounds  # the reference, bound beside this file

from occugrid.grid import raytrace


class RoundInsteadOfInt(Mapping):
    def scan_cells(self, grid_map, pose, scan):
        robot, _, _ = super().scan_cells(grid_map, pose, scan)
        yaw = self.get_yaw(pose.pose.orientation)
        origin, res = grid_map.get_origin(), grid_map.get_resolution()
        ranges = np.asarray(scan.ranges, dtype=np.float64)
        used = (ranges > float(scan.range_min)) & (ranges < float(scan.range_max))
        angle = float(scan.angle_min) + np.flatnonzero(used) * float(scan.angle_increment) + yaw
        x, y = pose.pose.position.x, pose.pose.position.y
        cos_a = np.array([cos(a) for a in angle.tolist()])
        sin_a = np.array([sin(a) for a in angle.tolist()])
        end_x = np.round((ranges[used] * cos_a + x - origin.position.x) / res)
        end_y = np.round((ranges[used] * sin_a + y - origin.position.y) / res)
        return robot, end_x.astype(np.int64), end_y.astype(np.int64)


class YawIgnored(Mapping):
    def get_yaw(self, q):
        return 0.0


class RangeMaxInclusive(Mapping):
    def scan_cells(self, grid_map, pose, scan):
        # r < the next float32 above range_max is r <= range_max for float32 readings
        scan.range_max = float(np.nextafter(np.float32(scan.range_max), np.float32(np.inf)))
        return super().scan_cells(grid_map, pose, scan)


class Interleaved(Mapping):
    def update_map(self, grid_map, pose, scan):
        robot, end_x, end_y = self.scan_cells(grid_map, pose, scan)
        for ex, ey in zip(end_x.tolist(), end_y.tolist(), strict=True):
            cells = raytrace(robot, (ex, ey))
            if cells:
                xs, ys = np.array(cells).T
                inside = _in_bounds(grid_map, xs, ys)
                grid_map[xs[inside], ys[inside]] = self.free_space
            if self.is_in_bounds(grid_map, ex, ey):
                grid_map[ex, ey] = self.occupied_space
        full = grid_map[0 : grid_map.get_width(), 0 : grid_map.get_height()]
        return grid_map, _whole_map_update(full)


def _inflated(mapping, grid_map, within, over_occupied=False):
    """`grid_map` inflated with the disc of offsets `within(dx, dy, r)` says, c-space written
    over the occupied cells too when `over_occupied`."""
    inflated = copy.deepcopy(grid_map)
    width, height = inflated.get_width(), inflated.get_height()
    cells = inflated[0:width, 0:height]
    occupied = cells == mapping.occupied_space
    r = int(mapping.radius) + 1  # room for the one-cell-too-large disc
    padded = np.pad(occupied, r)
    near = np.zeros_like(occupied)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            if within(dx, dy, int(mapping.radius)):
                near |= padded[r + dy : r + dy + height, r + dx : r + dx + width]
    cells[near if over_occupied else near & ~occupied] = mapping.c_space
    inflated[0:width, 0:height] = cells
    return inflated


class StrictInflation(Mapping):
    def inflate_map(self, grid_map):
        # the mistake: < where the course has <=
        return _inflated(self, grid_map, lambda dx, dy, r: dx * dx + dy * dy < r * r)


class SquareInflation(Mapping):
    def inflate_map(self, grid_map):
        return _inflated(self, grid_map, lambda dx, dy, r: abs(dx) <= r and abs(dy) <= r)


class DiscTooSmall(Mapping):
    def inflate_map(self, grid_map):
        return _inflated(self, grid_map, lambda dx, dy, r: dx * dx + dy * dy <= (r - 1) ** 2)


class DiscTooLarge(Mapping):
    def inflate_map(self, grid_map):
        return _inflated(self, grid_map, lambda dx, dy, r: dx * dx + dy * dy <= (r + 1) ** 2)


class CSpaceOverOccupied(Mapping):
    def inflate_map(self, grid_map):
        disc = lambda dx, dy, r: dx * dx + dy * dy <= r * r  # noqa: E731
        return _inflated(self, grid_map, disc, over_occupied=True)


def _whole_map_update(cells):
    update = OccupancyGridUpdate()
    update.width, update.height = cells.shape[1], cells.shape[0]
    update.data = cells.reshape(-1).copy()
    return update
