"""The course's `local.map_msgs`: every map_msgs message class, rospy-style."""

from __future__ import annotations

from occugrid.msgs import package

_classes = vars(package("map_msgs"))
globals().update(_classes)
__all__ = list(_classes)
