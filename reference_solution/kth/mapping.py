#!/usr/bin/env python3
"""DD2410 "Mapping": the reference solution, C level (`Mapping`) and E level (`MappingE`).

It is a course-style `mapping.py`, imported by the same runner as a student's file and making
the same imports. Never shipped to students and never readable by their code.

The course's conventions, which make the maps pixel-exact:
- the laser sits at the odometry pose; beam i points at `angle_min + i * angle_increment + yaw`;
- a beam is used only when `range_min < r < range_max` (a reading equal to `range_max` is no
  return; inf and NaN drop out);
- a point becomes its cell by `int()`, which truncates toward zero (not `round`, not `floor`);
- C: all beams of a scan are traced free first, then all their endpoints are marked occupied;
- inflation: a cell within Euclidean distance <= radius of an occupied cell becomes c-space,
  unless it is occupied itself.
"""

from __future__ import annotations

import copy
from math import atan2, cos, fabs, sin

import numpy as np

# The course's import lines; the runner makes `grid_map` and `local.*` resolve to the kit's.
from grid_map import GridMap
from local.geometry_msgs import PoseStamped, Quaternion
from local.map_msgs import OccupancyGridUpdate
from local.sensor_msgs import LaserScan

from occugrid.grid import raytrace_many


class Mapping:
    def __init__(  # noqa: PLR0917  # the course's signature
        self, unknown_space, free_space, c_space, occupied_space, radius, optional=None
    ):
        self.unknown_space = unknown_space
        self.free_space = free_space
        self.c_space = c_space
        self.occupied_space = occupied_space
        self.allowed_values_in_map = {
            "self.unknown_space": self.unknown_space,
            "self.free_space": self.free_space,
            "self.c_space": self.c_space,
            "self.occupied_space": self.occupied_space,
        }
        self.radius = radius
        self.__optional = optional

    def get_yaw(self, q: Quaternion) -> float:
        """Returns the Euler yaw from a quaternion."""
        return atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))

    def raytrace(self, start, end):
        """Returns all cells in the grid map that has been traversed
        from start to end, including start and excluding end.
        start = (x, y) grid map index
        end = (x, y) grid map index
        """
        (start_x, start_y) = start
        (end_x, end_y) = end
        x = start_x
        y = start_y
        (dx, dy) = (fabs(end_x - start_x), fabs(end_y - start_y))
        n = dx + dy
        x_inc = 1
        if end_x <= start_x:
            x_inc = -1
        y_inc = 1
        if end_y <= start_y:
            y_inc = -1
        error = dx - dy
        dx *= 2
        dy *= 2

        traversed = []
        for _ in range(int(n)):
            traversed.append((int(x), int(y)))
            if error > 0:
                x += x_inc
                error -= dy
            else:
                if error == 0:
                    traversed.append((int(x + x_inc), int(y)))
                y += y_inc
                error += dx
        return traversed

    def add_to_map(self, grid_map, x, y, value):
        """Adds value to index (x, y) in grid_map if index is in bounds.
        Returns whether (x, y) is inside grid_map or not.
        """
        if value not in self.allowed_values_in_map.values():
            raise ValueError(
                f"{value} is not an allowed value to be added to the map. "
                f"Allowed values are: {list(self.allowed_values_in_map)}, "
                "which can be found in the '__init__' function."
            )
        if self.is_in_bounds(grid_map, x, y):
            grid_map[x, y] = value
            return True
        return False

    def is_in_bounds(self, grid_map, x, y):
        """Returns whether (x, y) is inside grid_map or not."""
        return 0 <= x < grid_map.get_width() and 0 <= y < grid_map.get_height()

    def scan_cells(self, grid_map: GridMap, pose: PoseStamped, scan: LaserScan):
        """The robot's cell and the endpoint cells of the scan's beams with a return.

        Computed in float64 in the same order as the course's per-beam Python, so each endpoint
        is the cell a per-beam `int((r * cos(angle) + x - origin_x) / resolution)` gives.
        """
        robot_yaw = self.get_yaw(pose.pose.orientation)
        origin = grid_map.get_origin()
        resolution = grid_map.get_resolution()
        x, y = pose.pose.position.x, pose.pose.position.y

        # A beam has a return only when range_min < r < range_max; NaN fails every comparison,
        # inf fails the second. The ranges are float32 values: upcast before any arithmetic.
        ranges = np.asarray(scan.ranges, dtype=np.float64)
        used = (ranges > float(scan.range_min)) & (ranges < float(scan.range_max))
        r = ranges[used]

        # Beam i points at angle_min + i * angle_increment + yaw in the map frame. cos and sin
        # come from math, like the course's: numpy's SIMD versions may differ in the last bit,
        # which can move a point across a cell border.
        angle = float(scan.angle_min) + np.flatnonzero(used) * float(scan.angle_increment)
        angle = angle + robot_yaw
        cos_a = np.array([cos(a) for a in angle.tolist()], dtype=np.float64)
        sin_a = np.array([sin(a) for a in angle.tolist()], dtype=np.float64)

        # World point -> cell: offset from the map's corner, in cells, truncated toward zero
        # (astype truncates like int(); floor would differ left of or below the origin).
        end_x = ((r * cos_a + x - origin.position.x) / resolution).astype(np.int64)
        end_y = ((r * sin_a + y - origin.position.y) / resolution).astype(np.int64)
        robot = (
            int((x - origin.position.x) / resolution),
            int((y - origin.position.y) / resolution),
        )
        return robot, end_x, end_y

    def update_map(self, grid_map: GridMap, pose: PoseStamped, scan: LaserScan):
        """C: free space along every beam, then every endpoint occupied; returns the map and the
        update of the rectangle the scan touched."""
        robot, end_x, end_y = self.scan_cells(grid_map, pose, scan)

        # Free space first, for all beams of the scan, so that one beam's free ray never clears
        # another beam's endpoint of the same scan. raytrace_many walks the course's raytrace
        # for every beam at once, cell for cell.
        rays = raytrace_many(robot, np.column_stack([end_x, end_y]))
        inside = _in_bounds(grid_map, rays.x, rays.y)
        grid_map[rays.x[inside], rays.y[inside]] = self.free_space

        # Then the endpoints: occupied.
        inside = _in_bounds(grid_map, end_x, end_y)
        grid_map[end_x[inside], end_y[inside]] = self.occupied_space

        # Every traced cell lies in the box spanned by the robot's cell and the endpoints, so
        # that box, clipped to the map, covers every cell the scan changed.
        update = OccupancyGridUpdate()
        if end_x.size == 0:
            return grid_map, update
        x0 = max(min(int(end_x.min()), robot[0]), 0)
        x1 = min(max(int(end_x.max()), robot[0]), grid_map.get_width() - 1)
        y0 = max(min(int(end_y.min()), robot[1]), 0)
        y1 = min(max(int(end_y.max()), robot[1]), grid_map.get_height() - 1)
        if x0 > x1 or y0 > y1:
            return grid_map, update
        update.x = x0
        update.y = y0
        update.width = x1 - x0 + 1
        update.height = y1 - y0 + 1
        # The rectangle's cells after all writes, row-major from (x0, y0): row = y.
        update.data = grid_map[x0 : x1 + 1, y0 : y1 + 1].flatten()  # a copy, int8
        return grid_map, update

    def inflate_map(self, grid_map: GridMap):
        """C: a copy of the map where every cell within distance <= radius (in cells) of an
        occupied cell is c-space, unless it is occupied itself."""
        inflated = copy.deepcopy(grid_map)
        width, height = inflated.get_width(), inflated.get_height()
        cells = inflated[0:width, 0:height]  # shape (height, width), row = y
        occupied = cells == self.occupied_space

        # near[y, x]: some occupied cell (x + dx, y + dy) with dx^2 + dy^2 <= radius^2. The disk
        # is symmetric, so OR-ing the occupied mask shifted by every disk offset gives it; the
        # padding keeps the shifted windows inside, and cells off the map never count.
        r = int(self.radius)
        padded = np.pad(occupied, r)
        near = np.zeros_like(occupied)
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                if dx * dx + dy * dy <= r * r:
                    near |= padded[r + dy : r + dy + height, r + dx : r + dx + width]

        cells[near & ~occupied] = self.c_space
        inflated[0:width, 0:height] = cells
        return inflated


class MappingE(Mapping):
    """E level: the endpoints occupied, no free space, no update data, no inflation."""

    def update_map(self, grid_map: GridMap, pose: PoseStamped, scan: LaserScan):
        _, end_x, end_y = self.scan_cells(grid_map, pose, scan)
        inside = _in_bounds(grid_map, end_x, end_y)
        grid_map[end_x[inside], end_y[inside]] = self.occupied_space
        return grid_map, OccupancyGridUpdate()

    def inflate_map(self, grid_map: GridMap):
        return grid_map


def _in_bounds(grid_map: GridMap, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """`is_in_bounds` for arrays of cells (a numpy index would wrap negative ones around)."""
    return (xs >= 0) & (xs < grid_map.get_width()) & (ys >= 0) & (ys < grid_map.get_height())
