"""The ROS 2 package builtin_interfaces; its message classes are in `builtin_interfaces.msg`."""
