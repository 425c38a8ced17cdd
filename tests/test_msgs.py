"""The message classes: ROS defaults, rospy construction rules, md5 sums, rosbags round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from occugrid import msgs
from occugrid.msgs import (
    ROS2_STORE,
    Duration,
    LaserScan,
    Marker,
    OccupancyGridUpdate,
    Odometry,
    Point,
    Time,
    from_rosbags,
    msg_class,
    to_rosbags,
)

# md5 sums of real ROS1 Noetic (rosmsg md5).
ROS_MD5 = {
    "std_msgs/msg/Header": "2176decaecbce78abc3b96ef049fabed",
    "std_msgs/msg/ColorRGBA": "a29a96539573343b1310c73607334b00",
    "geometry_msgs/msg/Point": "4a842b65f413084dc2b10fb484ea7f17",
    "geometry_msgs/msg/Vector3": "4a842b65f413084dc2b10fb484ea7f17",
    "geometry_msgs/msg/Quaternion": "a779879fadf0160734f906b8c19c7004",
    "geometry_msgs/msg/Pose": "e45d45a5a1ce597b249e23fb30fc871f",
    "geometry_msgs/msg/PoseStamped": "d3812c3cbc69362b77dc0b19b345f8f5",
    "geometry_msgs/msg/Transform": "ac9eff44abf714214112b05d54a3cf9b",
    "geometry_msgs/msg/TransformStamped": "b5764a33bfeb3588febc2682852579b0",
    "geometry_msgs/msg/Twist": "9f195f881246fdfa2798d1d3eebca84a",
    "sensor_msgs/msg/LaserScan": "90c7ef2dc6895d81024acba2ac42f369",
    "nav_msgs/msg/Odometry": "cd5e73d190d741a2f92e81eda573aca7",
    "nav_msgs/msg/OccupancyGrid": "3381f2d731d4076ec5c71b0759edbe4e",
    "nav_msgs/msg/MapMetaData": "10cfc8a2818024d3248802c00c95f11b",
    "map_msgs/msg/OccupancyGridUpdate": "b295be292b335c34718bd939deebe1c9",
    "tf2_msgs/msg/TFMessage": "94810edda583a504dfda3829e70d7eec",
    "visualization_msgs/msg/Marker": "4048c9de2a16f4ae8e0538085ebf1b97",
}


@pytest.mark.parametrize(("msgtype", "md5"), sorted(ROS_MD5.items()))
def test_md5_equals_real_ros(msgtype: str, md5: str) -> None:
    assert msg_class(msgtype)._md5sum == md5


def test_occupancy_grid_update_constructs_empty_and_assignable() -> None:
    update = OccupancyGridUpdate()
    assert (update.x, update.y, update.width, update.height, update.data) == (0, 0, 0, 0, [])
    update.x, update.width, update.data = 3, 2, [0, -2]
    assert (update.x, update.width, update.data) == (3, 2, [0, -2])
    assert update._type == "map_msgs/OccupancyGridUpdate"


def test_positional_construction_like_rospy() -> None:
    point = Point(1.0, 2.0, 3.0)
    assert (point.x, point.y, point.z) == (1.0, 2.0, 3.0)
    with pytest.raises(TypeError, match="either all by position or all by name"):
        Point(1.0, y=2.0)
    with pytest.raises(TypeError, match="has no field 'w'"):
        Point(w=1.0)


def test_defaults_are_ros_defaults() -> None:
    odom = Odometry()
    assert odom.pose.covariance == [0.0] * 36
    assert odom.pose.pose.orientation.w == 0.0
    assert odom.header.stamp == Time(0, 0)
    assert Marker.CUBE_LIST == 6
    assert Marker().points == []
    # nested defaults are fresh objects, not shared
    a, b = Odometry(), Odometry()
    a.pose.pose.position.x = 1.0
    assert b.pose.pose.position.x == 0.0


def test_time_and_duration_arithmetic() -> None:
    t = Time(1.5)
    assert (t.secs, t.nsecs) == (1, 500_000_000)
    assert (t + Duration(0, 600_000_000)).to_nsec() == 2_100_000_000
    assert (Time(3, 0) - Time(1, 250_000_000)) == Duration(1, 750_000_000)
    assert Time().is_zero()
    assert Time(2).to_sec() == 2.0
    assert (Duration(-1.25).secs, Duration(-1.25).nsecs) == (-2, 750_000_000)


def test_ros1_round_trip_is_lossless() -> None:
    scan = LaserScan(angle_increment=2 * math.pi / 89, range_max=3.5)
    scan.header.seq, scan.header.stamp, scan.header.frame_id = 7, Time(4, 5), "base_scan"
    scan.ranges = [0.5, math.inf, 3.5]
    obj = to_rosbags(scan)
    assert obj.ranges.dtype == np.float32
    back = from_rosbags(obj)
    assert back == scan
    assert back.ranges == [0.5, math.inf, 3.5]
    assert isinstance(back.ranges, list)


def test_ros2_conversion_drops_seq_and_keeps_the_rest() -> None:
    scan = LaserScan(range_min=0.12)
    scan.header.seq, scan.header.stamp = 9, Time(1, 2)
    obj = to_rosbags(scan, ROS2_STORE)
    assert not hasattr(obj.header, "seq")
    back = from_rosbags(obj)
    assert (back.header.seq, back.header.stamp, back.range_min) == (0, Time(1, 2), np.float32(0.12))


def test_uint8_arrays_are_bytes_like_rospy() -> None:
    image = msgs.msg_class("sensor_msgs/msg/Image")(data=b"\x01\x02")
    back = from_rosbags(to_rosbags(image))
    assert back.data == b"\x01\x02"


def test_unknown_type_is_a_clear_error() -> None:
    with pytest.raises(msgs.MessageError, match="unknown message type 'foo_msgs/msg/Bar'"):
        msg_class("foo_msgs/Bar")
