"""The ROS 2 package sensor_msgs; its message classes are in `sensor_msgs.msg`."""
