"""The ROS 2 stand-ins as a test imports them: inside `ros2_process`, so the ROS 1 `tf2_ros` and
message packages other test modules import stay apart from the ROS 2 ones."""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from contextlib import contextmanager
from types import SimpleNamespace

from occugrid.assignments.berkeley_ros2 import ros2_process

MODULES = (
    "rclpy",
    "rclpy.node",
    "rclpy.qos",
    "rclpy.time",
    "rclpy.duration",
    "rclpy.clock",
    "rclpy.exceptions",
    "rclpy.parameter",
    "rclpy.logging",
    "tf2_ros",
    "builtin_interfaces.msg",
    "std_msgs.msg",
    "geometry_msgs.msg",
    "sensor_msgs.msg",
    "visualization_msgs.msg",
    "tf2_msgs.msg",
    "rcl_interfaces.msg",
)


@contextmanager
def ros2_modules() -> Iterator[SimpleNamespace]:
    """The ROS 2 modules by dotted name with '_' for '.': `ros2.rclpy_node.Node`."""
    with ros2_process([], ["test"]):
        modules = {name.replace(".", "_"): importlib.import_module(name) for name in MODULES}
        yield SimpleNamespace(**modules)
