"""The ROS 2 package nav_msgs; its message classes are in `nav_msgs.msg`."""
