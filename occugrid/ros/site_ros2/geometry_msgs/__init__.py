"""The ROS 2 package geometry_msgs; its message classes are in `geometry_msgs.msg`."""
