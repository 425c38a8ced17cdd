"""The DD2410 course's `grid_map` module: `from grid_map import GridMap` in a student's file.

It re-exports occugrid's class, so the map a runner hands in is the class the student imports,
and the module function the course's file has beside it, `quaternion_from_euler(roll, pitch,
yaw)` (tf's, quaternion as [x, y, z, w]).
"""

from __future__ import annotations

from tf.transformations import quaternion_from_euler

from occugrid.grid import GridMap

__all__ = ["GridMap", "quaternion_from_euler"]
