"""The course's `local.geometry_msgs`: every geometry_msgs message class, rospy-style."""

from __future__ import annotations

from occugrid.msgs import package

_classes = vars(package("geometry_msgs"))
globals().update(_classes)
__all__ = list(_classes)
