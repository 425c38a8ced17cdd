"""The DD2410 course's own message classes (its `scripts/local/*.py`), as plain Python classes.

The course's `local.std_msgs`, `local.geometry_msgs`, `local.sensor_msgs`, `local.nav_msgs` and
`local.map_msgs` are not rospy messages, and students' files rely on how they behave
(facts/kth-dd2410.md, last section):
- each class's keyword defaults are evaluated once, when the module is imported, so instances
  share them: `OccupancyGridUpdate().data` is the same list every time, and a file that appends
  to it without assigning a new list grows it across scans, in the course too;
- no `__slots__`, no type checks: any attribute can be set (`update.w = 3` runs, and the update
  keeps width 0), which is how a solution with that typo ran in the course;
- `Header`, `Point`, `Quaternion`, `Pose`, `PoseStamped` and `LaserScan` print their fields
  joined by ", " (a scan's ranges and intensities in brackets, separated by spaces); the others
  print as plain objects.
Each class reports the course's module (`local.geometry_msgs`, ...) as its own, so what a
student prints reads as in the course. The modules `local.*` of `occugrid.ros.site` re-export
these. Nothing here grades or knows a solution.
"""

from __future__ import annotations

from typing import Any

_MODULES = {
    "std_msgs": ("Header",),
    "geometry_msgs": (
        "Point",
        "Quaternion",
        "Vector3",
        "Pose",
        "PoseStamped",
        "PoseWithCovariance",
        "PoseWithCovarianceStamped",
        "Twist",
        "TwistWithCovariance",
    ),
    "sensor_msgs": ("LaserScan",),
    "nav_msgs": ("Odometry", "MapMetaData", "OccupancyGrid"),
    "map_msgs": ("OccupancyGridUpdate",),
}


def _joined(*values: Any) -> str:
    """The course's printing: each value's str, joined by ", "."""
    return ", ".join(str(v) for v in values)


def _bracketed(values: Any) -> str:
    """A sequence as the course's LaserScan prints it: "[a b c]"."""
    return "[" + " ".join(str(v) for v in values) + "]"


class Header:
    def __init__(self, seq: Any = 0, stamp: Any = 0, frame_id: Any = "") -> None:
        self.seq = seq
        self.stamp = stamp
        self.frame_id = frame_id

    def __repr__(self) -> str:
        return _joined(self.seq, self.stamp, self.frame_id)

    __str__ = __repr__


class Point:
    def __init__(self, x: Any = 0, y: Any = 0, z: Any = 0) -> None:
        self.x = x
        self.y = y
        self.z = z

    def __repr__(self) -> str:
        return _joined(self.x, self.y, self.z)

    __str__ = __repr__


class Quaternion:
    # w defaults to 0, as in the course (not rospy's identity rotation)
    def __init__(self, x: Any = 0, y: Any = 0, z: Any = 0, w: Any = 0) -> None:
        self.x = x
        self.y = y
        self.z = z
        self.w = w

    def __repr__(self) -> str:
        return _joined(self.x, self.y, self.z, self.w)

    __str__ = __repr__


class Vector3:
    def __init__(self, x: Any = 0, y: Any = 0, z: Any = 0) -> None:
        self.x = x
        self.y = y
        self.z = z


class Pose:
    # the course's keywords are `point` and `quaternion`, kept as .position and .orientation
    def __init__(self, point: Any = Point(), quaternion: Any = Quaternion()) -> None:  # noqa: B008  # shared defaults, as in the course
        self.position = point
        self.orientation = quaternion

    def __repr__(self) -> str:
        return _joined(self.position, self.orientation)

    __str__ = __repr__


class PoseStamped:
    def __init__(self, header: Any = Header(), pose: Any = Pose()) -> None:  # noqa: B008
        self.header = header
        self.pose = pose

    def __repr__(self) -> str:
        return _joined(self.header, self.pose)

    __str__ = __repr__


class PoseWithCovariance:
    def __init__(self, pose: Any = Pose(), covariance: Any = [0] * 36) -> None:  # noqa: B008
        self.pose = pose
        self.covariance = covariance


class PoseWithCovarianceStamped:
    def __init__(self, header: Any = Header(), pose: Any = PoseWithCovariance()) -> None:  # noqa: B008
        self.header = header
        self.pose = pose


class Twist:
    def __init__(self, linear: Any = Vector3(), angular: Any = Vector3()) -> None:  # noqa: B008
        self.linear = linear
        self.angular = angular


class TwistWithCovariance:
    def __init__(self, twist: Any = Twist(), covariance: Any = [0] * 36) -> None:  # noqa: B008
        self.twist = twist
        self.covariance = covariance


class LaserScan:
    def __init__(  # noqa: PLR0917  # the course's signature
        self,
        header: Any = Header(),  # noqa: B008
        angle_min: Any = 0,
        angle_max: Any = 0,
        angle_increment: Any = 0,
        time_increment: Any = 0,
        scan_time: Any = 0,
        range_min: Any = 0,
        range_max: Any = 0,
        ranges: Any = [],  # noqa: B006
        intensities: Any = [],  # noqa: B006
    ) -> None:
        self.header = header
        self.angle_min = angle_min
        self.angle_max = angle_max
        self.angle_increment = angle_increment
        self.time_increment = time_increment
        self.scan_time = scan_time
        self.range_min = range_min
        self.range_max = range_max
        self.ranges = ranges
        self.intensities = intensities

    def __repr__(self) -> str:
        return _joined(
            self.header,
            self.angle_min,
            self.angle_max,
            self.angle_increment,
            self.time_increment,
            self.scan_time,
            self.range_min,
            self.range_max,
            _bracketed(self.ranges),
            _bracketed(self.intensities),
        )

    __str__ = __repr__


class Odometry:
    # The course's default twist is the class TwistWithCovariance itself, not an instance.
    def __init__(
        self,
        header: Any = Header(),  # noqa: B008
        child_frame_id: Any = "",
        pose: Any = PoseWithCovariance(),  # noqa: B008
        twist: Any = TwistWithCovariance,
    ) -> None:
        self.header = header
        self.child_frame_id = child_frame_id
        self.pose = pose
        self.twist = twist


class MapMetaData:
    def __init__(
        self,
        map_load_time: Any = 0,
        resolution: Any = 0,
        width: Any = 0,
        height: Any = 0,
        origin: Any = Pose(),  # noqa: B008
    ) -> None:
        self.map_load_time = map_load_time
        self.resolution = resolution
        self.width = width
        self.height = height
        self.origin = origin


class OccupancyGrid:
    def __init__(self, header: Any = Header(), info: Any = MapMetaData(), data: Any = []) -> None:  # noqa: B006, B008
        self.header = header
        self.info = info
        self.data = data


class OccupancyGridUpdate:
    def __init__(  # noqa: PLR0917  # the course's signature
        self,
        header: Any = Header(),  # noqa: B008
        x: Any = 0,
        y: Any = 0,
        width: Any = 0,
        height: Any = 0,
        data: Any = [],  # noqa: B006
    ) -> None:
        self.header = header
        self.x = x
        self.y = y
        self.width = width
        self.height = height
        self.data = data


def classes(module: str) -> dict[str, type]:
    """The classes of the course's `local.<module>`, by name."""
    return {name: globals()[name] for name in _MODULES[module]}


for _module, _names in _MODULES.items():
    for _name in _names:
        globals()[_name].__module__ = f"local.{_module}"
