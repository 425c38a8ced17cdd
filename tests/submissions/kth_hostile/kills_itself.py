"""Hostile submission: a student who stopped the program at the third scan to look at it, with
the hammer (`os.kill(os.getpid(), 9)`), and handed it in so. Killed by SIGKILL on every try:
expected F with that reason after the retries, never "not gradable"."""

import os

from local.map_msgs import OccupancyGridUpdate


class Mapping:
    def __init__(self, unknown_space, free_space, c_space, occupied_space, radius, optional=None):
        self.occupied_space = occupied_space
        self.scans = 0

    def update_map(self, grid_map, pose, scan):
        self.scans += 1
        if self.scans == 3:
            os.kill(os.getpid(), 9)  # stop here and look at the map
        return grid_map, OccupancyGridUpdate()

    def inflate_map(self, grid_map):
        return grid_map
