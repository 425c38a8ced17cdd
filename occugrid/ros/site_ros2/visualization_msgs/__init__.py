"""The ROS 2 package visualization_msgs; its message classes are in `visualization_msgs.msg`."""
