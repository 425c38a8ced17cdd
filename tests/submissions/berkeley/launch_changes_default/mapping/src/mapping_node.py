#!/usr/bin/env python
"""
Starts the mapping node: builds an OccupancyGrid2d, initializes it from the
launch file's parameters, then spins while laser scans come in.
"""

import sys

import rospy

from occupancy_grid_2d import OccupancyGrid2d

if __name__ == "__main__":
    rospy.init_node("mapping_node")

    og = OccupancyGrid2d()
    if not og.Initialize():
        rospy.logerr("Failed to initialize the mapping node.")
        sys.exit(1)

    rospy.spin()
