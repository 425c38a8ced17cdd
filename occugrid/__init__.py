"""occugrid: a teaching and autograding kit for occupancy-grid mapping, with no ROS install.

The package `occugrid` is the runtime every part shares: messages, bags, replay, the grid API of
the labs, rendering and the simulator. It never grades and never holds a solution.
"""

from __future__ import annotations

__version__ = "0.1.0"
