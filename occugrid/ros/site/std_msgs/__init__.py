"""The ROS package std_msgs; its message classes are in `std_msgs.msg`."""
