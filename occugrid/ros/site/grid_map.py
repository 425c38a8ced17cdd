"""The DD2410 course's `grid_map` module: `from grid_map import GridMap` in a student's file.

It re-exports occugrid's class, so the map a runner hands in is the class the student imports.
"""

from __future__ import annotations

from occugrid.grid import GridMap

__all__ = ["GridMap"]
