"""The ROS 2 package tf2_msgs; its message classes are in `tf2_msgs.msg`."""
