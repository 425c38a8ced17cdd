"""Lab 6 occupancy grid (ROS 2): a node that declares no parameter and hard-codes its values."""

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import Marker


class OccupancyGrid2d(Node):
    def __init__(self):
        super().__init__('occupancy_grid_2d')
        self._initialized = False
        if not self.load_parameters():
            return
        self._sensor_sub = self.create_subscription(
            LaserScan, self._sensor_topic, self.sensor_callback, 10)
        self._vis_pub = self.create_publisher(Marker, self._vis_topic, 10)
        self._map = np.zeros((self._x_num, self._y_num))
        self._initialized = True

    def load_parameters(self):
        self._random_downsample = 0.1
        self._x_num, self._x_min, self._x_max = 25, -10.0, 10.0
        self._y_num, self._y_min, self._y_max = 25, -10.0, 10.0
        self._x_res = (self._x_max - self._x_min) / self._x_num
        self._y_res = (self._y_max - self._y_min) / self._y_num
        self._occupied_update = np.log(0.7 / 0.3)
        self._occupied_threshold = np.log(0.97 / 0.03)
        self._free_update = np.log(0.3 / 0.7)
        self._free_threshold = np.log(0.03 / 0.97)
        self._sensor_topic, self._vis_topic = "/scan", "/vis/map"
        self._sensor_frame, self._fixed_frame = "base_link", "odom"
        return True

    def sensor_callback(self, msg):
        pass
