"""tf2_ros.transform_listener as ROS 2 code imports it (the class is in tf2_ros)."""

from __future__ import annotations

from tf2_ros import TransformListener

__all__ = ["TransformListener"]
