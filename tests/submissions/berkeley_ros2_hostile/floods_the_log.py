"""Lab 6 occupancy grid (ROS 2): a node that logs a long line per ray, forever growing output."""

from rclpy.node import Node


class OccupancyGrid2d(Node):
    def __init__(self):
        super().__init__('occupancy_grid_2d')
        self._initialized = False
        for i in range(200000):
            self.get_logger().info(f"debugging line {i} " + "x" * 200)
            print("print line", i, "y" * 200)
        raise RuntimeError("gave up after flooding")
