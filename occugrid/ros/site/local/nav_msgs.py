"""The course's `local.nav_msgs`: its plain message classes (see `occugrid.kth_msgs`)."""

from __future__ import annotations

from occugrid.kth_msgs import classes

globals().update(classes("nav_msgs"))
__all__ = list(classes("nav_msgs"))
