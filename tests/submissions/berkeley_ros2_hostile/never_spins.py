"""Lab 6 occupancy grid (ROS 2): a node whose load_parameters waits forever for TF."""

import time

from rclpy.node import Node


class OccupancyGrid2d(Node):
    def __init__(self):
        super().__init__('occupancy_grid_2d')
        self._initialized = False
        self.load_parameters()

    def load_parameters(self):
        while True:  # "wait until the transform arrives", without spinning
            time.sleep(1.0)
