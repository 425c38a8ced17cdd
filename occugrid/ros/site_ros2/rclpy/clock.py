"""rclpy.clock: ClockType and the clocks; every clock of a node reads the bag's time."""

from __future__ import annotations

from enum import IntEnum
from typing import Any

from occugrid.ros import graph_ros2


class ClockType(IntEnum):
    """rcl's clock types."""

    UNINITIALIZED = 0
    ROS_TIME = 1
    SYSTEM_TIME = 2
    STEADY_TIME = 3


class Clock:
    """rclpy.clock.Clock: `now()` is the replay clock (the node runs as with use_sim_time on a
    bag: wall time would make runs differ)."""

    def __init__(self, *, clock_type: ClockType = ClockType.SYSTEM_TIME) -> None:
        if not isinstance(clock_type, ClockType):
            msg = "Clock type must be a ClockType enum"
            raise TypeError(msg)
        self._clock_type = clock_type

    @property
    def clock_type(self) -> ClockType:
        return self._clock_type

    def now(self) -> Any:
        from rclpy.time import Time  # noqa: PLC0415  # rclpy.time imports this module

        return Time(nanoseconds=graph_ros2.current().now, clock_type=self._clock_type)

    def __repr__(self) -> str:
        return f"Clock(clock_type={self._clock_type.name})"


class ROSClock(Clock):
    """rclpy.clock.ROSClock: the node's clock (`node.get_clock()`)."""

    def __init__(self) -> None:
        super().__init__(clock_type=ClockType.ROS_TIME)

    @property
    def ros_time_is_active(self) -> bool:
        return True
