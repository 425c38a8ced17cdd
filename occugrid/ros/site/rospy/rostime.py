"""rospy.rostime: `Time` (with `Time.now()` on the replay clock), `Duration`, `get_rostime`."""

from __future__ import annotations

from occugrid import msgs
from occugrid.ros import node

Duration = msgs.Duration


class Time(msgs.Time):
    """rospy.Time: occugrid's message time, plus `Time.now()`, the replay clock's time."""

    __slots__ = ()

    @classmethod
    def now(cls) -> Time:
        return cls(0, node.current().now)


def get_rostime() -> Time:
    """The replay clock's time (0 until the first bag message)."""
    return Time.now()


def get_time() -> float:
    """The replay clock's time in seconds."""
    return node.current().now / 1e9


def is_wallclock() -> bool:
    """Always False: the node runs on the bag's clock, as with /use_sim_time."""
    return False


__all__ = ["Duration", "Time", "get_rostime", "get_time", "is_wallclock"]
