"""The DD2410 course's `local` package: its ROS-free copies of the message packages.

`from local.geometry_msgs import PoseStamped, Quaternion` and the like resolve to the course's
plain classes (`occugrid.kth_msgs`): shared defaults, any attribute settable, the course's
printing. The runner still hands `update_map` the kit's rospy-style pose and scan, as the
course's node handed it rospy's.
"""
