"""Top-level modules for ROS 2 student code (see `occugrid.ros`): a `sys.path` entry, not imported
as `occugrid.ros.site_ros2` except by packaging, which needs this file to install the directory.
A run puts this folder or `site` (ROS 1) on `sys.path`, never both: each has its own `tf2_ros`."""
