"""The DD2410 course's `local` package: its ROS-free copies of the message packages.

`from local.geometry_msgs import PoseStamped, Quaternion` and the like resolve to occugrid's
rospy-style classes, which are the ones a runner builds the messages with.
"""
