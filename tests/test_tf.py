"""TF: the buffer's composition, interpolation and tf2 errors; tf2_ros fed through the master;
tf.transformations against the values ROS's transformations.py documents."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from occugrid.ros import SITE_DIR, node
from occugrid.ros.tfbuffer import (
    ConnectivityException,
    ExtrapolationException,
    InvalidArgumentException,
    LookupException,
    TransformBuffer,
)

if SITE_DIR not in sys.path:
    sys.path.insert(0, SITE_DIR)

import rospy
import tf
import tf2_ros
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

SEC = 1_000_000_000
R2 = math.sqrt(0.5)


def yaw_q(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


@pytest.fixture
def burger() -> TransformBuffer:
    """The TurtleBot3 Burger tree: odom -> base_footprint (odometry at 1 s and 2 s),
    base_footprint -> base_link (z 0.010), base_link -> base_scan (-0.032, 0, 0.172)."""
    buf = TransformBuffer()
    buf.set_transform("odom", "base_footprint", 1 * SEC, (1.0, 2.0, 0.0), yaw_q(math.pi / 2))
    buf.set_transform("odom", "base_footprint", 2 * SEC, (3.0, 2.0, 0.0), yaw_q(math.pi))
    buf.set_transform("base_footprint", "base_link", 0, (0.0, 0.0, 0.01), yaw_q(0), static=True)
    buf.set_transform("base_link", "base_scan", 0, (-0.032, 0.0, 0.172), yaw_q(0), static=True)
    return buf


# -- composition -----------------------------------------------------------------------------------


def test_lookup_composes_three_links(burger: TransformBuffer) -> None:
    t = burger.lookup("odom", "base_scan", 1 * SEC)
    assert t.translation == pytest.approx([1.0, 1.968, 0.182], abs=1e-12)
    assert t.rotation == pytest.approx([0.0, 0.0, R2, R2], abs=1e-12)
    assert t.stamp == 1 * SEC


def test_inverse_lookup_walks_down_the_tree(burger: TransformBuffer) -> None:
    t = burger.lookup("base_scan", "odom", 1 * SEC)
    assert t.translation == pytest.approx([-1.968, 1.0, -0.182], abs=1e-12)
    assert t.rotation == pytest.approx([0.0, 0.0, -R2, R2], abs=1e-12)
    point = burger.lookup("odom", "base_scan", 1 * SEC).apply(t.apply([0.5, 0.25, 0.0]))
    assert point == pytest.approx([0.5, 0.25, 0.0], abs=1e-12)


def test_lookup_through_the_common_ancestor() -> None:
    buf = TransformBuffer()
    buf.set_transform("base", "left", 0, (0.0, 1.0, 0.0), yaw_q(0), static=True)
    buf.set_transform("base", "right", 0, (0.0, -1.0, 0.0), yaw_q(math.pi), static=True)
    t = buf.lookup("right", "left", 0)
    # left's origin is 2 m along base's +y from right, and right is turned half a turn
    assert t.translation == pytest.approx([0.0, -2.0, 0.0], abs=1e-12)
    assert t.rotation == pytest.approx([0.0, 0.0, -1.0, 0.0], abs=1e-12)


def test_same_frame_is_identity(burger: TransformBuffer) -> None:
    t = burger.lookup("base_link", "base_link", 5 * SEC)
    assert t.translation.tolist() == [0.0, 0.0, 0.0]
    assert t.rotation.tolist() == [0.0, 0.0, 0.0, 1.0]
    assert t.stamp == 5 * SEC


# -- time ------------------------------------------------------------------------------------------


def test_time_zero_is_the_latest_common_time(burger: TransformBuffer) -> None:
    t = burger.lookup("odom", "base_link", 0)
    assert t.stamp == 2 * SEC
    assert t.translation == pytest.approx([3.0, 2.0, 0.01], abs=1e-12)


def test_latest_common_time_is_the_oldest_newest_link(burger: TransformBuffer) -> None:
    burger.set_transform("base_link", "wheel", 1 * SEC, (0.0, 0.1, 0.0), yaw_q(0))
    burger.set_transform("base_link", "wheel", SEC + SEC // 2, (0.0, 0.2, 0.0), yaw_q(0))
    assert burger.latest_common_time("odom", "wheel") == SEC + SEC // 2
    t = burger.lookup("odom", "wheel", 0)
    assert t.stamp == SEC + SEC // 2
    # odom -> base_footprint interpolated at 1.5 s: (2, 2), yaw 3/4 pi; wheel 0.2 m to the left
    c, s = math.cos(0.75 * math.pi), math.sin(0.75 * math.pi)
    assert t.translation == pytest.approx([2.0 - 0.2 * s, 2.0 + 0.2 * c, 0.01], abs=1e-12)


def test_static_only_path_has_time_zero(burger: TransformBuffer) -> None:
    assert burger.lookup("base_footprint", "base_scan", 0).stamp == 0
    t = burger.lookup("base_footprint", "base_scan", 100 * SEC)
    assert t.stamp == 100 * SEC
    assert t.translation == pytest.approx([-0.032, 0.0, 0.182], abs=1e-12)


def test_stamped_lookup_interpolates_linearly_and_by_slerp(burger: TransformBuffer) -> None:
    t = burger.lookup("odom", "base_footprint", SEC + SEC // 2)
    assert t.translation.tolist() == [2.0, 2.0, 0.0]
    assert t.rotation == pytest.approx(
        [0.0, 0.0, math.sin(0.375 * math.pi), math.cos(0.375 * math.pi)], abs=1e-12
    )
    quarter = burger.lookup("odom", "base_footprint", SEC + SEC // 4)
    assert quarter.translation.tolist() == [1.5, 2.0, 0.0]
    assert tf.transformations.euler_from_quaternion(quarter.rotation)[2] == pytest.approx(
        0.625 * math.pi, abs=1e-12
    )


def test_slerp_takes_the_short_way_round() -> None:
    buf = TransformBuffer()
    buf.set_transform("odom", "base", 0, (0.0, 0.0, 0.0), yaw_q(math.radians(170)))
    buf.set_transform("odom", "base", 2, (0.0, 0.0, 0.0), yaw_q(math.radians(-170)))
    yaw = tf.transformations.euler_from_quaternion(buf.lookup("odom", "base", 1).rotation)[2]
    assert abs(yaw) == pytest.approx(math.pi, abs=1e-12)


# -- errors ----------------------------------------------------------------------------------------


def test_unknown_frame_is_a_lookup_exception(burger: TransformBuffer) -> None:
    with pytest.raises(LookupException) as err:
        burger.lookup("map", "base_link", 0)
    assert (
        str(err.value) == '"map" passed to lookupTransform argument target_frame does not exist. '
    )
    with pytest.raises(LookupException, match='"laser" passed to lookupTransform argument source'):
        burger.lookup("odom", "laser", 0)


def test_disconnected_trees_are_a_connectivity_exception(burger: TransformBuffer) -> None:
    burger.set_transform("map", "marker", 0, (0.0, 0.0, 0.0), yaw_q(0), static=True)
    with pytest.raises(ConnectivityException) as err:
        burger.lookup("odom", "marker", 0)
    assert str(err.value) == (
        "Could not find a connection between 'odom' and 'marker' because they are not part of "
        "the same tree.Tf has two or more unconnected trees."
    )


def test_future_time_is_an_extrapolation_exception(burger: TransformBuffer) -> None:
    with pytest.raises(ExtrapolationException) as err:
        burger.lookup("odom", "base_link", 2 * SEC + 5)
    assert str(err.value) == (
        "Lookup would require extrapolation into the future.  Requested time 2.000000005 but "
        "the latest data is at time 2.000000000, when looking up transform from frame "
        "[base_link] to frame [odom]"
    )


def test_past_time_is_an_extrapolation_exception(burger: TransformBuffer) -> None:
    with pytest.raises(ExtrapolationException) as err:
        burger.lookup("base_scan", "odom", SEC // 2)
    assert str(err.value) == (
        "Lookup would require extrapolation into the past.  Requested time 0.500000000 but the "
        "earliest data is at time 1.000000000, when looking up transform from frame [odom] to "
        "frame [base_scan]"
    )


def test_single_entry_only_matches_its_own_time() -> None:
    buf = TransformBuffer()
    buf.set_transform("odom", "base", 3 * SEC, (1.0, 0.0, 0.0), yaw_q(0))
    assert buf.lookup("odom", "base", 3 * SEC).translation.tolist() == [1.0, 0.0, 0.0]
    with pytest.raises(
        ExtrapolationException,
        match=r"^Lookup would require extrapolation at "
        r"time 4\.000000000, but only time 3\.000000000 is in the buffer, when",
    ):
        buf.lookup("odom", "base", 4 * SEC)


def test_frame_ids_must_not_start_with_a_slash(burger: TransformBuffer) -> None:
    with pytest.raises(InvalidArgumentException, match="cannot start with a '/'"):
        burger.lookup("/odom", "base_link", 0)
    with pytest.raises(InvalidArgumentException, match="cannot be empty"):
        burger.lookup("odom", "", 0)


def test_old_entries_fall_out_of_the_cache() -> None:
    buf = TransformBuffer(cache_time_ns=10 * SEC)
    for stamp in (1, 2, 12):
        buf.set_transform("odom", "base", stamp * SEC, (float(stamp), 0.0, 0.0), yaw_q(0))
    with pytest.raises(ExtrapolationException, match=r"earliest data is at time 2\.000000000"):
        buf.lookup("odom", "base", SEC + SEC // 2)
    assert buf.set_transform("odom", "base", SEC, (0.0, 0.0, 0.0), yaw_q(0)) == (
        "TF_OLD_DATA ignoring data from the past for frame base"
    )


def test_bad_transforms_are_refused_with_tf2s_codes() -> None:
    buf = TransformBuffer()
    assert buf.set_transform("a", "b", 1, (0, 0, 0), yaw_q(0)) is None
    problems = [
        buf.set_transform("a", "b", 1, (5, 0, 0), yaw_q(0)),
        buf.set_transform("a", "a", 2, (0, 0, 0), yaw_q(0)),
        buf.set_transform("a", "b", 3, (math.nan, 0, 0), yaw_q(0)),
        buf.set_transform("a", "b", 4, (0, 0, 0), (0, 0, 0, 2)),
    ]
    assert [p.split(" ")[0].rstrip(":") for p in problems if p] == [
        "TF_REPEATED_DATA",
        "TF_SELF_TRANSFORM",
        "TF_NAN_INPUT",
        "TF_DENORMALIZED_QUATERNION",
    ]
    assert buf.lookup("a", "b", 1).translation.tolist() == [0.0, 0.0, 0.0]


# -- tf2_ros on the master -------------------------------------------------------------------------


def _stamped(
    parent: str, child: str, stamp: int, xyz: tuple[float, float, float], yaw: float
) -> TransformStamped:
    t = TransformStamped()
    t.header.stamp = rospy.Time(0, stamp)
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = xyz
    q = t.transform.rotation
    q.x, q.y, q.z, q.w = yaw_q(yaw)
    return t


@pytest.fixture
def master() -> node.Master:
    master = node.reset()
    rospy.init_node("tf_test", argv=[])
    return master


def test_listener_fills_the_buffer_from_tf_and_tf_static(master: node.Master) -> None:
    buffer = tf2_ros.Buffer()
    tf2_ros.TransformListener(buffer)
    master.deliver(
        "/tf_static", TFMessage([_stamped("base_footprint", "base_link", 0, (0, 0, 0.01), 0)]), SEC
    )
    master.deliver(
        "/tf", TFMessage([_stamped("odom", "base_footprint", SEC, (1, 2, 0), math.pi / 2)]), SEC
    )
    out = buffer.lookup_transform("odom", "base_link", rospy.Time())
    assert (out.header.frame_id, out.child_frame_id, out.header.stamp) == (
        "odom",
        "base_link",
        rospy.Time(1),
    )
    v, q = out.transform.translation, out.transform.rotation
    assert [v.x, v.y, v.z] == pytest.approx([1.0, 2.0, 0.01], abs=1e-12)
    assert [q.x, q.y, q.z, q.w] == pytest.approx([0.0, 0.0, R2, R2], abs=1e-12)
    assert buffer.can_transform("odom", "base_link", rospy.Time(1))
    assert buffer.can_transform("odom", "base_link", rospy.Time(2), return_debug_tuple=True)[
        1
    ].startswith("Lookup would require extrapolation at time 2.000000000, but only time 1.0")


def test_tf2_ros_buffer_keeps_stamps_as_tf2_py_hands_them_over(master: node.Master) -> None:
    # Debian's tf2_py (tests/test_conformance_ros1.py) passes times to tf2 as to_sec() doubles,
    # rounded back to the nanosecond: at today's epoch a stamp keeps about 240 ns of precision,
    # and interpolation goes between the rounded stamps
    buffer = tf2_ros.Buffer()
    first, second = 1697036426 * SEC + 686128655, 1697036427 * SEC
    buffer.set_transform(_stamped("odom", "base", first, (0, 0, 0), 0), "bag")
    buffer.set_transform(_stamped("odom", "base", second, (1, 0, 0), 0), "bag")
    latest = buffer.lookup_transform("odom", "base", rospy.Time())
    assert latest.header.stamp.to_nsec() == second
    earliest = buffer.lookup_transform("odom", "base", rospy.Time(0, first))
    assert earliest.header.stamp.to_nsec() == 1697036426 * SEC + 686128616
    between = buffer.lookup_transform("odom", "base", rospy.Time(1697036426, 800000001))
    assert between.header.stamp.to_nsec() == 1697036426 * SEC + 799999952
    # what real tf2 answered for the same three transforms and look-up
    assert between.transform.translation.x == pytest.approx(0.3627961700388717, abs=1e-15)
    # tf2_py's answer is an int, not a bool: a student printing it sees 1
    ok, why = buffer.can_transform_core("odom", "base", rospy.Time(1697036428))
    assert (type(ok), ok) == (int, 0) and why.startswith("Lookup would require extrapolation")
    assert repr(buffer.can_transform("odom", "base", rospy.Time(1697036427))) == "1"


def test_tf2_ros_exceptions_are_tf2s_and_tfs(master: node.Master) -> None:
    buffer = tf2_ros.Buffer()
    with pytest.raises(tf2_ros.LookupException):
        buffer.lookup_transform("odom", "base_link", rospy.Time())
    assert issubclass(tf2_ros.ConnectivityException, tf2_ros.TransformException)
    assert issubclass(tf2_ros.ExtrapolationException, tf2_ros.TransformException)
    assert tf.LookupException is tf2_ros.LookupException
    assert tf.Exception is tf2_ros.TransformException


def test_lookup_with_timeout_lets_the_replay_bring_the_transform(master: node.Master) -> None:
    buffer = tf2_ros.Buffer()
    tf2_ros.TransformListener(buffer)
    master.replay(
        [
            ("/tf", SEC, TFMessage([_stamped("odom", "base", SEC, (1, 0, 0), 0)])),
            ("/tf", 2 * SEC, TFMessage([_stamped("odom", "base", 2 * SEC, (2, 0, 0), 0)])),
        ]
    )
    out = buffer.lookup_transform("odom", "base", rospy.Time(2), rospy.Duration(5))
    assert out.transform.translation.x == 2.0
    assert rospy.Time.now() == rospy.Time(2)


def test_jump_back_in_time_clears_the_buffer(master: node.Master) -> None:
    buffer = tf2_ros.Buffer()
    tf2_ros.TransformListener(buffer)
    master.deliver("/tf", TFMessage([_stamped("odom", "base", 5 * SEC, (1, 0, 0), 0)]), 5 * SEC)
    master.deliver("/tf", TFMessage([_stamped("odom", "base", SEC, (2, 0, 0), 0)]), SEC)
    assert buffer.lookup_transform("odom", "base", rospy.Time()).header.stamp == rospy.Time(1)
    assert [r.text for r in master.log if r.level == "WARN"] == [
        "Detected jump back in time of 4.000000s. Clearing TF buffer."
    ]


def test_broadcaster_publishes_on_tf_and_the_listener_hears_it(master: node.Master) -> None:
    buffer = tf2_ros.Buffer()
    tf2_ros.TransformListener(buffer)
    master.set_time(3 * SEC)
    tf2_ros.TransformBroadcaster().sendTransform(_stamped("odom", "base", 3 * SEC, (4, 0, 0), 0))
    assert [p.topic for p in master.published] == ["/tf"]
    assert buffer.lookup_transform("odom", "base", rospy.Time()).transform.translation.x == 4.0


def test_old_tf_listener_returns_lists(master: node.Master) -> None:
    listener = tf.TransformListener()
    master.deliver("/tf", TFMessage([_stamped("odom", "base", SEC, (1, 2, 3), math.pi)]), SEC)
    trans, rot = listener.lookupTransform("/odom", "base", rospy.Time(0))
    assert trans == [1.0, 2.0, 3.0]
    assert rot == pytest.approx([0.0, 0.0, 1.0, 0.0], abs=1e-12)


# -- tf.transformations ----------------------------------------------------------------------------


def test_quaternion_from_euler_known_values() -> None:
    T = tf.transformations
    assert T.quaternion_from_euler(0, 0, math.pi / 2) == pytest.approx([0, 0, R2, R2], abs=1e-15)
    assert T.quaternion_from_euler(1, 2, 3, "ryxz") == pytest.approx(
        [0.310622, -0.718287, 0.444435, 0.435953], abs=1e-6
    )


def test_euler_from_quaternion_known_values() -> None:
    T = tf.transformations
    assert T.euler_from_quaternion([0.06146124, 0, 0, 0.99810947]) == pytest.approx(
        (0.123, 0.0, 0.0), abs=1e-7
    )
    assert T.euler_from_quaternion([0, 0, R2, R2]) == pytest.approx((0, 0, math.pi / 2), abs=1e-15)


def test_euler_quaternion_round_trip() -> None:
    T = tf.transformations
    rng = np.random.default_rng(0)
    for roll, pitch, yaw in rng.uniform([-3.1, -1.5, -3.1], [3.1, 1.5, 3.1], size=(50, 3)):
        q = T.quaternion_from_euler(roll, pitch, yaw)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
        assert T.euler_from_quaternion(q) == pytest.approx((roll, pitch, yaw), abs=1e-12)
        back = T.quaternion_from_matrix(T.quaternion_matrix(q))
        assert abs(float(np.dot(back, q))) == pytest.approx(1.0, abs=1e-12)  # q or -q


def test_matrices_and_products_match_transformations_py() -> None:
    T = tf.transformations
    assert np.sum(T.euler_matrix(1, 2, 3, "syxz")[0]) == pytest.approx(-1.34786452, abs=1e-8)
    assert np.sum(T.euler_matrix(1, 2, 3, (0, 1, 0, 1))[0]) == pytest.approx(-0.383436184, abs=1e-8)
    assert T.quaternion_multiply([1, -2, 3, 4], [-5, 6, 7, 8]).tolist() == [-44, -14, 48, 28]
    q = T.quaternion_from_euler(0.3, -0.2, 1.1)
    assert T.quaternion_matrix(q)[:3, :3] == pytest.approx(
        T.euler_matrix(0.3, -0.2, 1.1)[:3, :3], abs=1e-15
    )


def test_unknown_axes_are_refused_clearly() -> None:
    with pytest.raises(ValueError, match=r"unknown axes 'xyz': use a string such as 'sxyz'"):
        tf.transformations.euler_from_quaternion([0, 0, 0, 1], axes="xyz")
