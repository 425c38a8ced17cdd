"""tf2_ros.transform_broadcaster as ROS 2 code imports it (the class is in tf2_ros)."""

from __future__ import annotations

from tf2_ros import TransformBroadcaster

__all__ = ["TransformBroadcaster"]
