"""Message classes of this ROS 2 package for rclpy code, in rosidl form (occugrid.msgs_ros2)."""

from __future__ import annotations

from occugrid.msgs_ros2 import lazy_package

__all__, __getattr__ = lazy_package(__name__)
