"""tf2_ros in its ROS 2 form on the replayed bag: Buffer(cache_time, node), TransformListener
(buffer, node), lookups at an rclpy or a message Time, zero = the latest common time, tf2's
exceptions and messages, the broadcasters."""

from __future__ import annotations

import math
from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any

import pytest
from ros2_site import ros2_modules

from occugrid import msgs_ros2
from occugrid.ros import graph_ros2

SEC = 1_000_000_000
TransformStamped = msgs_ros2.msg_class("geometry_msgs/msg/TransformStamped")
TFMessage = msgs_ros2.msg_class("tf2_msgs/msg/TFMessage")


@pytest.fixture(scope="module")
def ros2() -> Iterator[SimpleNamespace]:
    with ros2_modules() as modules:
        yield modules


def transform(parent: str, child: str, stamp_ns: int, x: float, yaw: float = 0.0) -> Any:
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = parent, child
    t.header.stamp.sec, t.header.stamp.nanosec = divmod(stamp_ns, SEC)
    t.transform.translation.x = x
    t.transform.rotation.z, t.transform.rotation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return t


@pytest.fixture
def buffer(ros2: SimpleNamespace) -> Any:
    """A buffer a listener filled from /tf (odom -> base_footprint at 1 s and 2 s) and
    /tf_static (base_footprint -> base_link, and a frame of another tree)."""
    graph = graph_ros2.reset()
    ros2.rclpy.init(args=[])
    node = ros2.rclpy.create_node("mapper")
    buffer = ros2.tf2_ros.Buffer()
    ros2.tf2_ros.TransformListener(buffer, node)
    graph.replay([
        ("/tf_static", SEC, TFMessage(transforms=[
            transform("base_footprint", "base_link", 0, 0.01),
            transform("world", "landmark", 0, 5.0),
        ])),
        ("/tf", SEC, TFMessage(transforms=[transform("odom", "base_footprint", SEC, 1.0)])),
        ("/tf", 2 * SEC, TFMessage(transforms=[
            transform("odom", "base_footprint", 2 * SEC, 2.0, yaw=0.5),
        ])),
    ])  # fmt: skip
    ros2.rclpy.spin(node)
    return buffer


def test_time_zero_is_the_latest_common_time(ros2: SimpleNamespace, buffer: Any) -> None:
    pose = buffer.lookup_transform("odom", "base_link", ros2.rclpy_time.Time())
    assert type(pose) is TransformStamped
    assert (pose.header.frame_id, pose.child_frame_id) == ("odom", "base_link")
    assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == (2, 0)
    assert pose.transform.translation.x == pytest.approx(2.0 + 0.01 * math.cos(0.5))
    assert pose.transform.rotation.z == pytest.approx(math.sin(0.25))


def test_lookup_interpolates_at_an_rclpy_or_a_message_time(
    ros2: SimpleNamespace, buffer: Any
) -> None:
    halfway = ros2.rclpy_time.Time(seconds=1.5)
    by_rclpy = buffer.lookup_transform("odom", "base_footprint", halfway)
    by_msg = buffer.lookup_transform("odom", "base_footprint", halfway.to_msg())
    assert by_rclpy.transform.translation.x == pytest.approx(1.5)
    assert by_msg == by_rclpy
    assert buffer.can_transform("odom", "base_link", halfway) is True


def test_lookup_failures_raise_tf2s_exceptions(ros2: SimpleNamespace, buffer: Any) -> None:
    tf2 = ros2.tf2_ros
    later = ros2.rclpy_time.Time(seconds=5)
    with pytest.raises(tf2.ExtrapolationException) as caught:
        buffer.lookup_transform("odom", "base_link", later)
    assert str(caught.value) == (
        "Lookup would require extrapolation into the future.  Requested time 5.000000000 but "
        "the latest data is at time 2.000000000, when looking up transform from frame "
        "[base_link] to frame [odom]"
    )
    with pytest.raises(tf2.LookupException) as caught:
        buffer.lookup_transform("map", "base_link", ros2.rclpy_time.Time())
    assert (
        str(caught.value)
        == '"map" passed to lookupTransform argument target_frame does not exist. '
    )
    with pytest.raises(tf2.ConnectivityException, match="not part of the same tree"):
        buffer.lookup_transform("odom", "landmark", ros2.rclpy_time.Time())
    with pytest.raises(tf2.InvalidArgumentException, match="frame_ids cannot start with a '/'"):
        buffer.lookup_transform("/odom", "base_link", ros2.rclpy_time.Time())
    with pytest.raises(TypeError, match=r"^time must have sec and nanosec, or nanoseconds\.$"):
        buffer.lookup_transform("odom", "base_link", 0.0)
    assert buffer.can_transform("odom", "base_link", later) is False
    for exc in ("LookupException", "ConnectivityException", "ExtrapolationException",
                "InvalidArgumentException", "TimeoutException"):  # fmt: skip
        assert issubclass(getattr(tf2, exc), tf2.TransformException)


def test_static_only_chain_is_stamped_zero(ros2: SimpleNamespace, buffer: Any) -> None:
    pose = buffer.lookup_transform("base_footprint", "base_link", ros2.rclpy_time.Time())
    assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == (0, 0)
    assert pose.transform.translation.x == pytest.approx(0.01)


def test_cache_keeps_cache_time_behind_the_newest(ros2: SimpleNamespace) -> None:
    graph_ros2.reset()
    buffer = ros2.tf2_ros.Buffer(cache_time=ros2.rclpy_duration.Duration(seconds=5))
    for second in range(10):
        buffer.set_transform(transform("odom", "base_link", second * SEC, float(second)), "test")
    buffer.lookup_transform("odom", "base_link", ros2.rclpy_time.Time(seconds=4))
    with pytest.raises(ros2.tf2_ros.ExtrapolationException, match="into the past"):
        buffer.lookup_transform("odom", "base_link", ros2.rclpy_time.Time(seconds=3))


def test_static_broadcast_reaches_a_later_listener(ros2: SimpleNamespace) -> None:
    graph_ros2.reset()
    ros2.rclpy.init(args=[])
    node = ros2.rclpy.create_node("broadcaster")
    ros2.tf2_ros.StaticTransformBroadcaster(node).sendTransform(
        transform("base_link", "laser", 0, 0.2)
    )
    buffer = ros2.tf2_ros.Buffer()
    ros2.tf2_ros.TransformListener(buffer, node)
    ros2.rclpy.spin_once(node, timeout_sec=0.0)
    pose = buffer.lookup_transform("base_link", "laser", ros2.rclpy_time.Time())
    assert pose.transform.translation.x == pytest.approx(0.2)


def test_a_spin_thread_listener_fills_its_buffer_while_the_node_polls(
    ros2: SimpleNamespace,
) -> None:
    graph = graph_ros2.reset()
    ros2.rclpy.init(args=[])
    node = ros2.rclpy.create_node("tf_waiter")
    heard: list[str] = []
    node.create_subscription(
        ros2.std_msgs_msg.String, "/chatter", lambda m: heard.append(m.data), 10
    )
    buffer = ros2.tf2_ros.Buffer()
    ros2.tf2_ros.TransformListener(buffer, node, spin_thread=True)
    string = msgs_ros2.msg_class("std_msgs/msg/String")
    graph.replay([
        ("/chatter", SEC, string(data="not spun")),
        ("/tf", 2 * SEC, TFMessage(transforms=[transform("odom", "base_link", 2 * SEC, 1.0)])),
        ("/tf", 3 * SEC, TFMessage(transforms=[transform("odom", "base_link", 3 * SEC, 2.0)])),
    ])  # fmt: skip
    latest = ros2.rclpy_time.Time()
    polls = 0
    while not buffer.can_transform("odom", "base_link", latest):
        polls += 1
    assert (polls, heard, graph.now) == (1, [], 2 * SEC)  # /chatter went by unspun
    short = ros2.rclpy_duration.Duration(seconds=0.5)
    assert buffer.can_transform("odom", "map", latest, timeout=short) is False
    assert graph.now == 2 * SEC  # the next message is 1 s away: not within the timeout
    pose = buffer.lookup_transform("odom", "base_link", ros2.rclpy_time.Time(seconds=3),
                                   timeout=ros2.rclpy_duration.Duration(seconds=2))  # fmt: skip
    assert pose.transform.translation.x == pytest.approx(2.0)


def test_frames_listing_and_the_fixed_frame_lookup(buffer: Any, ros2: SimpleNamespace) -> None:
    """allFramesAsString / YAML name each frame with its parent; lookup_transform_full goes
    source at its time -> fixed frame -> target at its time, stamped with the target's time."""
    assert buffer.all_frames_as_string() == (
        "Frame base_footprint exists with parent odom.\n"
        "Frame base_link exists with parent base_footprint.\n"
        "Frame landmark exists with parent world.\n"
    )
    assert buffer.all_frames_as_yaml() == (
        "base_footprint: \n  parent: 'odom'\nbase_link: \n  parent: 'base_footprint'\n"
        "landmark: \n  parent: 'world'"
    )
    one, two = ros2.rclpy.time.Time(seconds=1), ros2.rclpy.time.Time(seconds=2)
    moved = buffer.lookup_transform_full("base_link", one, "base_link", two, "odom")
    t = moved.transform
    assert (moved.header.frame_id, moved.child_frame_id) == ("base_link", "base_link")
    assert (moved.header.stamp.sec, moved.header.stamp.nanosec) == (1, 0)
    assert t.translation.x == pytest.approx(2.0 + 0.01 * math.cos(0.5) - 1.01)
    assert t.translation.y == pytest.approx(0.01 * math.sin(0.5))
    assert (t.rotation.z, t.rotation.w) == pytest.approx((math.sin(0.25), math.cos(0.25)))
