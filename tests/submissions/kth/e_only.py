#!/usr/bin/env python3

"""
    An E-level solution written the way students write it: only the endpoints of the beams,
    marked occupied one at a time; no free space, an empty update, no inflation.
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
        robot_yaw = self.get_yaw(pose.pose.orientation)
        origin = grid_map.get_origin()
        resolution = grid_map.get_resolution()

        for i in range(len(scan.ranges)):
            r = scan.ranges[i]
            if r <= scan.range_min or r >= scan.range_max or r != r:
                continue
            angle = scan.angle_min + i * scan.angle_increment + robot_yaw
            x = int((r * cos(angle) + pose.pose.position.x - origin.position.x) / resolution)
            y = int((r * sin(angle) + pose.pose.position.y - origin.position.y) / resolution)
            self.add_to_map(grid_map, x, y, self.occupied_space)

        update = OccupancyGridUpdate()
        return grid_map, update

    def inflate_map(self, grid_map):
        return grid_map
