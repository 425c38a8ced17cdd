"""rclpy.utilities: the command line without its ROS arguments, and the context functions."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from occugrid.ros import graph_ros2


def remove_ros_args(args: Sequence[str] | None = None) -> list[str]:
    """`args` (default sys.argv) without their `--ros-args ... [--]` sections."""
    return graph_ros2.parse_ros_args(list(sys.argv if args is None else args)).other


def ok() -> bool:
    return graph_ros2.current().ok()


def try_shutdown() -> None:
    graph_ros2.current().shutdown_context(strict=False)
