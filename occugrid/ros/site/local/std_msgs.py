"""The course's `local.std_msgs`: every std_msgs message class, rospy-style."""

from __future__ import annotations

from occugrid.msgs import package

_classes = vars(package("std_msgs"))
globals().update(_classes)
__all__ = list(_classes)
