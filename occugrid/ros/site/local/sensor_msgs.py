"""The course's `local.sensor_msgs`: its plain message classes (see `occugrid.kth_msgs`)."""

from __future__ import annotations

from occugrid.kth_msgs import classes

globals().update(classes("sensor_msgs"))
__all__ = list(classes("sensor_msgs"))
