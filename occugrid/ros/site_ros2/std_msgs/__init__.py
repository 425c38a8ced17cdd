"""The ROS 2 package std_msgs; its message classes are in `std_msgs.msg`."""
