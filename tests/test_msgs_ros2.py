"""ROS 2 messages in their rosidl form: keyword-only constructors, rosidl's type and range checks
and messages, array types, ROS 2 defaults; conversion from a ROS 2 bag."""

from __future__ import annotations

import array
from pathlib import Path

import numpy as np
import pytest

from occugrid import bags, msgs_ros2

ROOT = Path(__file__).resolve().parents[1]
Point = msgs_ros2.msg_class("geometry_msgs/msg/Point")
Quaternion = msgs_ros2.msg_class("geometry_msgs/msg/Quaternion")
Header = msgs_ros2.msg_class("std_msgs/msg/Header")
ColorRGBA = msgs_ros2.msg_class("std_msgs/msg/ColorRGBA")
LaserScan = msgs_ros2.msg_class("sensor_msgs/msg/LaserScan")
Marker = msgs_ros2.msg_class("visualization_msgs/msg/Marker")
Odometry = msgs_ros2.msg_class("nav_msgs/msg/Odometry")
Time = msgs_ros2.msg_class("builtin_interfaces/msg/Time")


def test_constructor_takes_field_keywords_only() -> None:
    with pytest.raises(TypeError):
        Point(1.0, 2.0, 0.0)
    with pytest.raises(AssertionError) as caught:
        Point(x=1.0, w=2.0, q=0.0)
    assert str(caught.value) == "Invalid arguments passed to constructor: q, w"


def test_an_int_where_a_float_is_declared_fails_as_on_the_robot() -> None:
    with pytest.raises(AssertionError) as caught:
        Point(x=1)
    assert str(caught.value) == "The 'x' field must be of type 'float'"
    p = Point()
    with pytest.raises(AssertionError, match=r"^The 'y' field must be of type 'float'$"):
        p.y = 2
    p.x = np.float64(1.5)  # a float subclass passes
    assert (p.x, p.y, p.z) == (1.5, 0.0, 0.0)


def test_ranges_are_checked_with_rosidls_messages() -> None:
    with pytest.raises(AssertionError) as caught:
        ColorRGBA(r=1e39)
    assert str(caught.value) == (
        "The 'r' field must be a float in [-3.402823466e+38, 3.402823466e+38]"
    )
    assert ColorRGBA(r=float("inf")).r == float("inf")
    with pytest.raises(AssertionError) as caught:
        Time(sec=0, nanosec=-1)
    assert str(caught.value) == "The 'nanosec' field must be an unsigned integer in [0, 4294967295]"
    with pytest.raises(AssertionError, match=r"must be a sub message of type 'Header'"):
        LaserScan(header=Point())


def test_ros2_defaults_quaternion_identity_header_without_seq() -> None:
    assert (Quaternion().x, Quaternion().w) == (0.0, 1.0)
    assert list(Header.get_fields_and_field_types()) == ["stamp", "frame_id"]
    stamp = Header().stamp
    assert (stamp.sec, stamp.nanosec) == (0, 0)
    assert Marker.CUBE_LIST == 6 and Marker.ADD == Marker.MODIFY == 0 and Marker.DELETEALL == 3
    assert Marker().points == [] and Marker().colors == []
    assert Odometry().pose.covariance.dtype == np.float64
    assert Odometry().pose.covariance.shape == (36,)


def test_float32_sequences_are_arrays_of_f() -> None:
    scan = LaserScan(ranges=[1, 2.5])  # the constructor converts, as rosidl's does
    assert scan.ranges == array.array("f", [1.0, 2.5])
    scan.ranges = [0.5, float("nan")]
    assert scan.ranges.typecode == "f"
    with pytest.raises(AssertionError, match=r"^The 'ranges' field must be a set or sequence"):
        scan.ranges = [1, 2]
    with pytest.raises(AssertionError, match=r"must be a set or sequence"):
        scan.ranges = np.zeros(3, dtype=np.float32)  # a numpy array is not a Sequence
    with pytest.raises(AssertionError, match=r"must have the type code of 'f'"):
        scan.ranges = array.array("d", [1.0])


def test_messages_compare_by_value_and_print_as_rosidl() -> None:
    assert Point(x=1.0) == Point(x=1.0)
    assert Point(x=1.0) != Point(x=2.0)
    assert repr(Point(x=1.0)) == "geometry_msgs.msg.Point(x=1.0, y=0.0, z=0.0)"


def test_a_ros2_bag_reads_into_ros2_messages() -> None:
    bag = ROOT / "bags" / "berkeley_ros2" / "lab_room_mcap"
    wanted = ("/scan", "/tf_static")
    first = {}
    for record in bags.read_messages(bag, wanted, convert=msgs_ros2.from_rosbags):
        first.setdefault(record.topic, record.msg)
        if len(first) == len(wanted):
            break
    scan = first["/scan"]
    assert type(scan) is LaserScan
    assert (scan.ranges.typecode, len(scan.ranges), scan.range_min, scan.range_max) == (
        "f", 360, pytest.approx(0.12), pytest.approx(3.5),
    )  # fmt: skip
    assert scan.header.frame_id == "base_scan"
    static = first["/tf_static"]
    assert sorted((t.header.frame_id, t.child_frame_id) for t in static.transforms) == [
        ("base_footprint", "base_link"),
        ("base_link", "base_scan"),
    ]
