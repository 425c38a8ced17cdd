"""Lab 6 occupancy grid (ROS 2): a node whose __init__ raises before it declares anything."""

from rclpy.node import Node


class OccupancyGrid2d(Node):
    def __init__(self):
        super().__init__('occupancy_grid_2d')
        self._initialized = False
        raise RuntimeError("forgot to finish __init__")
