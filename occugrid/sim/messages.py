"""ROS messages of one simulated instant: a laser scan, an odometry reading, TF transforms.

Stamps are integer nanoseconds of simulated time. Frames follow the TurtleBot3 conventions:
odom -> base_footprint (odometry), base_footprint -> base_link -> base_scan (static).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from occugrid.msgs import LaserScan, Odometry, Quaternion, TFMessage, Time, TransformStamped
from occugrid.sim.laser import LaserModel
from occugrid.sim.lds02 import Frame

ODOM_FRAME = "odom"
BASE_FRAME = "base_footprint"
# (parent, child, translation) of the Burger's fixed frames, as robot_state_publisher sends them.
BURGER_STATIC = (
    ("base_footprint", "base_link", (0.0, 0.0, 0.010)),
    ("base_link", "base_scan", (-0.032, 0.0, 0.172)),
)
# Gazebo's diff-drive plugin reports these variances (x, y, z, roll, pitch, yaw) for pose and twist.
_COVARIANCE = [0.0] * 36
for _i, _var in enumerate((1e-5, 1e-5, 1e12, 1e12, 1e12, 1e-3)):
    _COVARIANCE[7 * _i] = _var


def stamp(ns: int) -> Time:
    return Time(0, int(ns))


def yaw_quaternion(yaw: float) -> Quaternion:
    """The rotation by `yaw` about +z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def laser_scan(
    seq: int,
    stamp_ns: int,
    model: LaserModel | Frame,
    ranges: np.ndarray,
    intensities: np.ndarray | None = None,
) -> LaserScan:
    """A LaserScan of `model` (a fixed-beam laser, or one LDS-02 revolution) with float32
    `ranges` and `intensities` (default all 0, as Gazebo's)."""
    msg = LaserScan(
        angle_min=model.angle_min,
        angle_max=model.angle_max,
        angle_increment=model.angle_increment,
        time_increment=model.time_increment,
        scan_time=model.scan_time,
        range_min=model.range_min,
        range_max=model.range_max,
        ranges=np.asarray(ranges, dtype=np.float32).tolist(),
        intensities=(
            [0.0] * len(ranges)
            if intensities is None
            else np.asarray(intensities, dtype=np.float32).tolist()
        ),
    )
    _header(msg, seq, stamp_ns, model.frame_id)
    return msg


# The TurtleBot3's own firmware (turtlebot3_core) leaves the covariances of its /odom at zero.
NO_COVARIANCE = (0.0,) * 36


def odometry(
    seq: int,
    stamp_ns: int,
    pose: tuple[float, float, float],
    twist: tuple[float, float],
    covariance: Sequence[float] | None = None,
) -> Odometry:
    """Odometry of base_footprint in odom: pose (x, y, yaw), body twist (v forward, w about z);
    the same `covariance` for pose and twist (default: Gazebo's diff-drive plugin's)."""
    (x, y, yaw), (v, w) = pose, twist
    covariance = _COVARIANCE if covariance is None else covariance
    msg = Odometry(child_frame_id=BASE_FRAME)
    _header(msg, seq, stamp_ns, ODOM_FRAME)
    msg.pose.pose.position.x = float(x)
    msg.pose.pose.position.y = float(y)
    msg.pose.pose.orientation = yaw_quaternion(float(yaw))
    msg.pose.covariance = list(covariance)
    msg.twist.twist.linear.x = float(v)
    msg.twist.twist.angular.z = float(w)
    msg.twist.covariance = list(covariance)
    return msg


def transform(
    seq: int,
    stamp_ns: int,
    parent: str,
    child: str,
    *,
    translation: Sequence[float],
    yaw: float = 0.0,
) -> TransformStamped:
    """parent -> child: a translation and a rotation about z."""
    msg = TransformStamped(child_frame_id=child)
    _header(msg, seq, stamp_ns, parent)
    tr = msg.transform.translation
    tr.x, tr.y, tr.z = (float(v) for v in translation)
    msg.transform.rotation = yaw_quaternion(float(yaw))
    return msg


def odom_tf(seq: int, stamp_ns: int, pose: tuple[float, float, float]) -> TFMessage:
    """The /tf message of odom -> base_footprint at pose (x, y, yaw)."""
    x, y, yaw = pose
    odom = transform(seq, stamp_ns, ODOM_FRAME, BASE_FRAME, translation=(x, y, 0.0), yaw=yaw)
    return TFMessage(transforms=[odom])


def static_tf(
    stamp_ns: int, frames: Sequence[tuple[str, str, Sequence[float]]] = BURGER_STATIC
) -> TFMessage:
    """The latched /tf_static message holding all fixed transforms at once."""
    return TFMessage(
        transforms=[transform(0, stamp_ns, p, c, translation=xyz) for p, c, xyz in frames]
    )


def _header(msg: object, seq: int, stamp_ns: int, frame_id: str) -> None:
    header = msg.header  # type: ignore[attr-defined]
    header.seq = int(seq)
    header.stamp = stamp(stamp_ns)
    header.frame_id = frame_id
