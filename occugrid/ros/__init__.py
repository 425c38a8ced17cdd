"""The ROS API surface that student code imports when ROS is absent.

`SITE_DIR` holds top-level modules under the names the labs import: the DD2410 course's
`grid_map` and `local.*`, and ROS's own (`rospy`, `tf2_ros`, message packages). A runner puts it
first on `sys.path` in the student's process only; occugrid itself never imports from it by
those names. Nothing here grades or knows a solution.
"""

from __future__ import annotations

from pathlib import Path

SITE_DIR = str(Path(__file__).resolve().parent / "site")
"""The directory to prepend to `sys.path` (a `str`, as `sys.path` wants)."""
SITE_DIR_ROS2 = str(Path(__file__).resolve().parent / "site_ros2")
"""The same for ROS 2 code (`rclpy`, the ROS 2 `tf2_ros` and messages); a run uses one of them."""
