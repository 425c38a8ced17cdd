"""The course's `local.map_msgs`: its plain message classes (see `occugrid.kth_msgs`)."""

from __future__ import annotations

from occugrid.kth_msgs import classes

globals().update(classes("map_msgs"))
__all__ = list(classes("map_msgs"))
