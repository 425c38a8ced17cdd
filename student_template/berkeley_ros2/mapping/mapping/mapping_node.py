#!/usr/bin/env python3
"""ROS 2 node that runs the OccupancyGrid2d mapper (you do not need to change this file)."""

import rclpy

from mapping.occupancy_grid_2d import OccupancyGrid2d


def main(args=None):
    rclpy.init(args=args)
    node = OccupancyGrid2d()
    if not node._initialized:
        node.get_logger().error("Failed to initialize the mapping node.")
        return
    rclpy.spin(node)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
