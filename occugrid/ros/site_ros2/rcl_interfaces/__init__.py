"""The ROS 2 package rcl_interfaces; its message classes are in `rcl_interfaces.msg`."""
