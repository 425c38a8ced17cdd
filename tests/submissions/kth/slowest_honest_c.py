#!/usr/bin/env python3

"""
    The slowest honest C-level solution we could think of a student handing in: per_cell_c's
    beams and cells, and an update found by copying the whole map cell by cell before each scan
    and comparing every cell after it (300 x 300 cells twice per scan, through grid_map[x, y]).
    It earns C; its time on a bag is what the per-bag time limits must leave room for.
"""

# Python standard library
from math import cos, sin, atan2, fabs

# Numpy
import numpy as np

# "Local version" of ROS messages
from local.geometry_msgs import PoseStamped, Quaternion
from local.sensor_msgs import LaserScan
from local.map_msgs import OccupancyGridUpdate

from grid_map import GridMap


class Mapping:
    def __init__(self, unknown_space, free_space, c_space, occupied_space,
                 radius, optional=None):
        self.unknown_space = unknown_space
        self.free_space = free_space
        self.c_space = c_space
        self.occupied_space = occupied_space
        self.allowed_values_in_map = {"self.unknown_space": self.unknown_space,
                                      "self.free_space": self.free_space,
                                      "self.c_space": self.c_space,
                                      "self.occupied_space": self.occupied_space}
        self.radius = radius
        self.__optional = optional

    def get_yaw(self, q):
        """Returns the Euler yaw from a quaternion.
        :type q: Quaternion
        """
        return atan2(2 * (q.w * q.z + q.x * q.y),
                     1 - 2 * (q.y * q.y + q.z * q.z))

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
        for i in range(0, int(n)):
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
        Returns weather (x, y) is inside grid_map or not.
        """
        if value not in self.allowed_values_in_map.values():
            raise Exception("{0} is not an allowed value to be added to the map. "
                            .format(value) + "Allowed values are: {0}. "
                            .format(self.allowed_values_in_map.keys()) +
                            "Which can be found in the '__init__' function.")

        if self.is_in_bounds(grid_map, x, y):
            grid_map[x, y] = value
            return True
        return False

    def is_in_bounds(self, grid_map, x, y):
        """Returns weather (x, y) is inside grid_map or not."""
        if x >= 0 and x < grid_map.get_width():
            if y >= 0 and y < grid_map.get_height():
                return True
        return False

    def update_map(self, grid_map, pose, scan):
        # Current yaw of the robot
        robot_yaw = self.get_yaw(pose.pose.orientation)
        # The origin of the map [m, m, rad]. This is the real-world pose of the
        # cell (0,0) in the map.
        origin = grid_map.get_origin()
        # The map resolution [m/cell]
        resolution = grid_map.get_resolution()

        px = pose.pose.position.x
        py = pose.pose.position.y
        robot_x = int((px - origin.position.x) / resolution)
        robot_y = int((py - origin.position.y) / resolution)

        # What the map was before this scan, cell by cell, to find what the scan changed
        before = []
        for y in range(grid_map.get_height()):
            row = []
            for x in range(grid_map.get_width()):
                row.append(grid_map[x, y])
            before.append(row)

        endpoints = []
        for i, r in enumerate(scan.ranges):
            if not (scan.range_min < r < scan.range_max):
                continue
            angle = scan.angle_min + i * scan.angle_increment + robot_yaw
            x = int((r * cos(angle) + px - origin.position.x) / resolution)
            y = int((r * sin(angle) + py - origin.position.y) / resolution)
            endpoints.append((x, y))

        # Free space first for every beam, then the occupied endpoints
        for end in endpoints:
            for (x, y) in self.raytrace((robot_x, robot_y), end):
                self.add_to_map(grid_map, x, y, self.free_space)
        for (x, y) in endpoints:
            self.add_to_map(grid_map, x, y, self.occupied_space)

        # The update is every cell that changed: compare the whole map with its state before
        changed = []
        for x in range(grid_map.get_width()):
            for y in range(grid_map.get_height()):
                if grid_map[x, y] != before[y][x]:
                    changed.append((x, y))
        update = OccupancyGridUpdate()
        if len(changed) == 0:
            return grid_map, update
        min_x = min([x for x, y in changed])
        max_x = max([x for x, y in changed])
        min_y = min([y for x, y in changed])
        max_y = max([y for x, y in changed])
        update.x = min_x
        update.y = min_y
        update.width = max_x - min_x + 1
        update.height = max_y - min_y + 1
        update.data = []
        for y in range(min_y, max_y + 1):
            for x in range(min_x, max_x + 1):
                update.data.append(grid_map[x, y])

        return grid_map, update

    def inflate_map(self, grid_map):
        occupied = []
        for x in range(grid_map.get_width()):
            for y in range(grid_map.get_height()):
                if grid_map[x, y] == self.occupied_space:
                    occupied.append((x, y))

        for (x, y) in occupied:
            for i in range(x - self.radius, x + self.radius + 1):
                for j in range(y - self.radius, y + self.radius + 1):
                    if not self.is_in_bounds(grid_map, i, j):
                        continue
                    if (i - x) ** 2 + (j - y) ** 2 > self.radius ** 2:
                        continue
                    if grid_map[i, j] != self.occupied_space:
                        self.add_to_map(grid_map, i, j, self.c_space)

        # Return the inflated map
        return grid_map
