"""The course's `local.nav_msgs`: every nav_msgs message class, rospy-style."""

from __future__ import annotations

from occugrid.msgs import package

_classes = vars(package("nav_msgs"))
globals().update(_classes)
__all__ = list(_classes)
