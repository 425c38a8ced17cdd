"""The course's `local.std_msgs`: its plain message classes (see `occugrid.kth_msgs`)."""

from __future__ import annotations

from occugrid.kth_msgs import classes

globals().update(classes("std_msgs"))
__all__ = list(classes("std_msgs"))
