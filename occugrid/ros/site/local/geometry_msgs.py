"""The course's `local.geometry_msgs`: its plain message classes (see `occugrid.kth_msgs`)."""

from __future__ import annotations

from occugrid.kth_msgs import classes

globals().update(classes("geometry_msgs"))
__all__ = list(classes("geometry_msgs"))
