"""visualization_msgs.msg for rospy code: every class of the package, from occugrid.msgs."""

from __future__ import annotations

from occugrid.msgs import package

_classes = vars(package("visualization_msgs"))
globals().update(_classes)
__all__ = list(_classes)
