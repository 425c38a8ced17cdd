"""Message classes of this ROS 2 package for rclpy code, in rosidl form (occugrid.msgs_ros2)."""

from __future__ import annotations

from occugrid.msgs_ros2 import package

_classes = vars(package("builtin_interfaces"))
globals().update(_classes)
__all__ = list(_classes)
