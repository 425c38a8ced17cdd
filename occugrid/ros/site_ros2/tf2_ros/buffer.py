"""tf2_ros.buffer as ROS 2 code imports it (the class is in tf2_ros)."""

from __future__ import annotations

from tf2_ros import Buffer

__all__ = ["Buffer"]
