"""The ROS package map_msgs; its message classes are in `map_msgs.msg`."""
