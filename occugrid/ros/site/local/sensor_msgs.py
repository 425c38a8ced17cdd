"""The course's `local.sensor_msgs`: every sensor_msgs message class, rospy-style."""

from __future__ import annotations

from occugrid.msgs import package

_classes = vars(package("sensor_msgs"))
globals().update(_classes)
__all__ = list(_classes)
