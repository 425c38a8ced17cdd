"""tf2_ros.static_transform_broadcaster as ROS 2 code imports it (the class is in tf2_ros)."""

from __future__ import annotations

from tf2_ros import StaticTransformBroadcaster

__all__ = ["StaticTransformBroadcaster"]
