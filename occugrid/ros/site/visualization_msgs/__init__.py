"""The ROS package visualization_msgs; its message classes are in `visualization_msgs.msg`."""
