"""The ROS 2 package map_msgs; its message classes are in `map_msgs.msg`."""
