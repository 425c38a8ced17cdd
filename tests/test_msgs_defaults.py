"""Message defaults: every type's default-constructed message holds the ROS defaults, and no two
messages ever share a list or a nested message (defaults are worked out once per class)."""

from __future__ import annotations

from typing import Any

from occugrid.msgs import ROS1_STORE, Marker, Message, Time, msg_class


def mutable_parts(msg: Any, where: str = "") -> list[tuple[str, Any]]:
    """Every list and nested message inside `msg`, with its path."""
    parts = []
    for name in msg.__slots__:
        value = getattr(msg, name)
        path = f"{where}.{name}"
        if isinstance(value, list | Message | Time):
            parts.append((path, value))
        if isinstance(value, Message):
            parts += mutable_parts(value, path)
        if isinstance(value, list):
            for k, item in enumerate(value):
                if isinstance(item, Message):
                    parts.append((f"{path}[{k}]", item))
                    parts += mutable_parts(item, f"{path}[{k}]")
    return parts


def test_no_two_default_messages_share_a_list_or_a_nested_message() -> None:
    checked = 0
    for msgtype in ROS1_STORE.fielddefs:
        cls = msg_class(msgtype)
        first, second = mutable_parts(cls()), mutable_parts(cls())
        assert [p for p, _ in first] == [p for p, _ in second]
        for (path, a), (_, b) in zip(first, second, strict=True):
            assert a is not b, f"{msgtype}{path}"
            checked += 1
    assert checked > 500


def test_marker_defaults_field_by_field() -> None:
    m = Marker()
    assert (m.header.seq, m.header.stamp, m.header.frame_id) == (0, Time(0, 0), "")
    assert (m.ns, m.id, m.type, m.action, m.frame_locked, m.text) == ("", 0, 0, 0, False, "")
    assert (m.pose.position.x, m.pose.orientation.w, m.scale.z, m.color.a) == (0.0,) * 4
    assert (m.lifetime.secs, m.lifetime.nsecs, m.points, m.colors) == (0, 0, [], [])
    assert (m.mesh_resource, m.mesh_use_embedded_materials) == ("", False)


def test_fixed_size_arrays_are_fresh_lists_of_defaults() -> None:
    a = msg_class("geometry_msgs/msg/PoseWithCovariance")()
    b = msg_class("geometry_msgs/msg/PoseWithCovariance")()
    a.covariance[0] = 1.0
    assert b.covariance == [0.0] * 36
    info = msg_class("sensor_msgs/msg/CameraInfo")()
    assert (info.D, info.K, info.R, info.P) == ([], [0.0] * 9, [0.0] * 9, [0.0] * 12)
