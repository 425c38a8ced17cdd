"""The course's `local.*` message classes and `grid_map` behave as the course's own files do:
plain classes, defaults evaluated once and shared, any attribute settable, the course's
printing; a course file's import lines resolve to them."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from occugrid.grid import GridMap
from occugrid.kth_msgs import (
    Header,
    LaserScan,
    OccupancyGrid,
    OccupancyGridUpdate,
    Odometry,
    Point,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    Quaternion,
    TwistWithCovariance,
    Vector3,
)
from occugrid.ros import SITE_DIR


def test_update_defaults_are_the_courses():
    update = OccupancyGridUpdate()
    assert (update.x, update.y, update.width, update.height, update.data) == (0, 0, 0, 0, [])
    assert (update.header.seq, update.header.stamp, update.header.frame_id) == (0, 0, "")


def test_defaults_are_shared_between_instances():
    first, second = OccupancyGridUpdate(), OccupancyGridUpdate()
    assert first.data is second.data
    assert first.header is second.header
    assert Pose().position is Pose().position
    assert PoseStamped().pose is PoseStamped().pose
    assert LaserScan().ranges is LaserScan().ranges
    assert OccupancyGrid().info is OccupancyGrid().info


def test_appending_to_default_data_grows_it_for_every_later_update():
    appended = OccupancyGridUpdate()
    appended.data.append(-2)
    try:
        assert OccupancyGridUpdate().data == [-2]
    finally:
        appended.data.clear()  # the shared list outlives this test
    assert OccupancyGridUpdate().data == []


def test_any_attribute_can_be_set_and_width_stays_zero():
    update = OccupancyGridUpdate()
    update.w, update.h = 12, 7
    assert (update.w, update.h) == (12, 7)
    assert (update.width, update.height) == (0, 0)
    assert vars(update)["w"] == 12


def test_fields_take_any_type_without_checks():
    update = OccupancyGridUpdate(x=1.5, data=np.zeros((2, 2)))
    assert update.x == 1.5
    assert update.data.shape == (2, 2)


def test_pose_keywords_are_point_and_quaternion():
    pose = Pose(point=Point(1, 2, 3), quaternion=Quaternion(0, 0, 1, 0))
    assert (pose.position.x, pose.position.z, pose.orientation.z) == (1, 3, 1)
    assert (Quaternion().x, Quaternion().w) == (0, 0)
    assert PoseWithCovariance().covariance == [0] * 36


def test_odometry_twist_defaults_to_the_class_itself():
    assert Odometry().twist is TwistWithCovariance
    assert Odometry().child_frame_id == ""


def test_messages_print_their_fields_joined_by_commas():
    assert str(Point(1, 2.5, 3)) == "1, 2.5, 3"
    assert repr(Quaternion(0, 0, 0.5, 1)) == "0, 0, 0.5, 1"
    assert str(Header(4, 17, "odom")) == "4, 17, odom"
    assert str(Pose(Point(1, 2, 0), Quaternion(0, 0, 0, 1))) == "1, 2, 0, 0, 0, 0, 1"
    assert str(PoseStamped(Header(0, 0, "map"), Pose(Point(), Quaternion()))) == (
        "0, 0, map, 0, 0, 0, 0, 0, 0, 0"
    )


def test_laser_scan_prints_its_ranges_in_brackets():
    scan = LaserScan(Header(1, 2, "base_scan"), 0, 6.28, 0.07, 0, 0.1, 0.12, 3.5, [1.0, 2.5])
    assert str(scan) == "1, 2, base_scan, 0, 6.28, 0.07, 0, 0.1, 0.12, 3.5, [1.0 2.5], []"
    assert repr(scan) == str(scan)


def test_classes_without_printing_print_as_plain_objects_of_the_course_module():
    assert repr(Vector3()).startswith("<local.geometry_msgs.Vector3 object at 0x")
    assert repr(OccupancyGridUpdate()).startswith("<local.map_msgs.OccupancyGridUpdate object")


def test_grid_map_origin_and_message_are_course_classes_of_their_own():
    grid_map = GridMap("odom", 0.1, 4, 3, -1.5, 2.0, 0.0)
    assert isinstance(grid_map.get_origin(), Pose)
    assert str(grid_map.get_origin()) == "-1.5, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0"
    msg = grid_map.to_message()
    assert isinstance(msg, OccupancyGrid)
    assert msg.header is not Header.__init__.__defaults__[0]
    assert msg.info is not OccupancyGrid.__init__.__defaults__[1]
    assert OccupancyGrid().header.frame_id == ""  # the shared default was left alone


def test_a_course_files_imports_resolve_to_the_plain_classes():
    code = (
        "from local.geometry_msgs import PoseStamped, Quaternion\n"
        "from local.sensor_msgs import LaserScan\n"
        "from local.map_msgs import OccupancyGridUpdate\n"
        "from local.nav_msgs import OccupancyGrid, Odometry\n"
        "from local.std_msgs import Header\n"
        "from grid_map import GridMap, quaternion_from_euler\n"
        "import occugrid.kth_msgs as k\n"
        "assert OccupancyGridUpdate is k.OccupancyGridUpdate and Header is k.Header\n"
        "assert type(GridMap().get_origin().orientation) is Quaternion\n"
        "print(OccupancyGridUpdate.__module__, [round(float(v), 6) for v in "
        "quaternion_from_euler(0, 0, 1.0)])\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", f"import sys; sys.path.insert(0, {SITE_DIR!r})\n{code}"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert done.stdout == "local.map_msgs [0.0, 0.0, 0.479426, 0.877583]\n"
