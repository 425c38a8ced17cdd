"""tf2_ros.buffer_interface as ROS 2 code imports it (the class is in tf2_ros)."""

from __future__ import annotations

from tf2_ros import BufferInterface

__all__ = ["BufferInterface"]
