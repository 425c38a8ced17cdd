"""tf2_ros for code written for ROS1: Buffer, TransformListener, broadcasters, tf2's exceptions.

A thin layer over occugrid.ros.tfbuffer (the math) and the in-process master (the topics): a
TransformListener subscribes its Buffer to /tf and /tf_static, so the replayed bag fills it.
"""

from __future__ import annotations

import math
from typing import Any

import rospy

from occugrid.msgs import msg_class
from occugrid.ros.tfbuffer import (
    DEFAULT_CACHE_TIME_NS,
    ConnectivityException,
    ExtrapolationException,
    InvalidArgumentException,
    LookupException,
    TimeoutException,
    TransformBuffer,
    TransformException,
)
from occugrid.ros.tfbuffer import (
    Transform as _Transform,
)

TransformStamped = msg_class("geometry_msgs/msg/TransformStamped")
_Header = msg_class("std_msgs/msg/Header")
_TransformMsg = msg_class("geometry_msgs/msg/Transform")
_Vector3 = msg_class("geometry_msgs/msg/Vector3")
_Quaternion = msg_class("geometry_msgs/msg/Quaternion")
TFMessage = msg_class("tf2_msgs/msg/TFMessage")

__all__ = [
    "Buffer",
    "ConnectivityException",
    "ExtrapolationException",
    "InvalidArgumentException",
    "LookupException",
    "StaticTransformBroadcaster",
    "TimeoutException",
    "TransformBroadcaster",
    "TransformException",
    "TransformListener",
]

_ZERO = rospy.Duration(0)


def _stamp_ns(time: Any) -> int:
    if not hasattr(time, "to_nsec"):
        msg = f"time must be a rospy.Time, got {type(time).__name__} (use rospy.Time() for latest)"
        raise TypeError(msg)
    return int(time.to_nsec())


def _tf2_time_ns(time: Any) -> int:
    """A time as tf2 gets it from Python: tf2_py hands it over as `to_sec()`, a double, which
    tf2 makes a ros::Time again with `fromSec` (rounded to the nearest nanosecond). Stamps of
    today's epoch keep about 240 ns of their precision: real ROS 1 stores a transform stamped
    ...686128655 as ...686128616, looks up and returns times rounded alike, and interpolates
    between the rounded stamps (tests/test_conformance_ros1.py, Debian's tf2_py 0.7)."""
    secs, nsecs = divmod(_stamp_ns(time), 1_000_000_000)
    seconds = float(secs) + float(nsecs) / 1e9  # genpy's to_sec
    whole = math.floor(seconds)
    return whole * 1_000_000_000 + math.floor((seconds - whole) * 1e9 + 0.5)


def _filled(cls: type, *values: Any) -> Any:
    """`cls(*values)` with a value for every field, in field order, built without the
    constructor's argument checks: they cost more than the lookup itself (one per scan)."""
    message = object.__new__(cls)
    for name, value in zip(cls.__slots__, values, strict=True):
        setattr(message, name, value)
    return message


def _to_msg(target: str, source: str, value: _Transform) -> Any:
    x, y, z, qx, qy, qz, qw = value.parts
    return _filled(
        TransformStamped,
        _filled(_Header, 0, rospy.Time(0, value.stamp), target),
        source,
        _filled(_TransformMsg, _filled(_Vector3, x, y, z), _filled(_Quaternion, qx, qy, qz, qw)),
    )


class Buffer:
    """tf2_ros.Buffer: keeps `cache_time` (a rospy.Duration, default 10 s) of transforms."""

    def __init__(self, cache_time: Any = None, debug: bool = True) -> None:
        ns = DEFAULT_CACHE_TIME_NS if cache_time is None else _stamp_ns(cache_time)
        self._core = TransformBuffer(ns)

    # -- feeding -----------------------------------------------------------------------------

    def _set(self, transform: Any, authority: str, static: bool) -> bool:
        t = transform.transform.translation
        q = transform.transform.rotation
        problem = self._core.set_transform(
            transform.header.frame_id,
            transform.child_frame_id,
            _tf2_time_ns(transform.header.stamp),
            (t.x, t.y, t.z),
            (q.x, q.y, q.z, q.w),
            static=static,
        )
        if problem is None:
            return True
        text = f"{problem} according to authority {authority}"
        if problem.startswith(("TF_REPEATED_DATA", "TF_OLD_DATA")):
            rospy.logwarn(text)
        else:
            rospy.logerr(text)
        return False

    def set_transform(self, transform: Any, authority: str) -> bool:
        """Add a geometry_msgs/TransformStamped (a dynamic link)."""
        return self._set(transform, authority, static=False)

    def set_transform_static(self, transform: Any, authority: str) -> bool:
        """Add a geometry_msgs/TransformStamped valid at every time."""
        return self._set(transform, authority, static=True)

    def clear(self) -> None:
        self._core.clear()

    # -- queries -----------------------------------------------------------------------------

    def lookup_transform_core(self, target_frame: str, source_frame: str, time: Any) -> Any:
        value = self._core.lookup(target_frame, source_frame, _tf2_time_ns(time))
        return _to_msg(target_frame, source_frame, value)

    def can_transform_core(
        self, target_frame: str, source_frame: str, time: Any
    ) -> tuple[int, str]:
        # tf2_py answers (1, "") or (0, why): an int, which can_transform passes on
        ok, error = self._core.can_transform(target_frame, source_frame, _tf2_time_ns(time))
        return int(ok), error

    def _wait(self, ready: Any, timeout: Any) -> None:
        """tf2_ros's wait: sleep 1/20 s of bag time (letting the replay go on) until `ready()`
        or `timeout` has passed."""
        if timeout is None or timeout == _ZERO:
            return
        start = rospy.Time.now()
        rate = rospy.Rate(20)
        while rospy.Time.now() < start + timeout and not ready():
            rate.sleep()

    def lookup_transform(
        self, target_frame: str, source_frame: str, time: Any, timeout: Any = None
    ) -> Any:
        """target_frame <- source_frame at `time` (rospy.Time() = latest common time), as a
        TransformStamped stamped with the time used; tf2's exceptions on failure."""
        self._wait(lambda: self.can_transform_core(target_frame, source_frame, time)[0], timeout)
        return self.lookup_transform_core(target_frame, source_frame, time)

    def lookup_transform_full(  # noqa: PLR0917  # tf2_ros's signature
        self,
        target_frame: str,
        target_time: Any,
        source_frame: str,
        source_time: Any,
        fixed_frame: str,
        timeout: Any = None,
    ) -> Any:
        """source at source_time -> fixed frame -> target at target_time."""
        self._wait(
            lambda: self.can_transform_full(
                target_frame, target_time, source_frame, source_time, fixed_frame
            ),
            timeout,
        )
        stamped = self._core.lookup_full(
            target_frame,
            _tf2_time_ns(target_time),
            source_frame,
            _tf2_time_ns(source_time),
            fixed_frame,
        )
        return _to_msg(target_frame, source_frame, stamped)

    def can_transform(
        self,
        target_frame: str,
        source_frame: str,
        time: Any,
        timeout: Any = None,
        return_debug_tuple: bool = False,
    ) -> Any:
        self._wait(lambda: self.can_transform_core(target_frame, source_frame, time)[0], timeout)
        ok, error = self.can_transform_core(target_frame, source_frame, time)
        return (ok, error) if return_debug_tuple else ok

    def can_transform_full(  # noqa: PLR0917  # tf2_ros's signature
        self,
        target_frame: str,
        target_time: Any,
        source_frame: str,
        source_time: Any,
        fixed_frame: str,
        timeout: Any = None,
        return_debug_tuple: bool = False,
    ) -> Any:
        ok_s, err_s = self.can_transform_core(fixed_frame, source_frame, source_time)
        ok_t, err_t = self.can_transform_core(fixed_frame, target_frame, target_time)
        ok, error = ok_s and ok_t, err_s or err_t
        return (ok, error) if return_debug_tuple else ok

    def get_latest_common_time(self, target_frame: str, source_frame: str) -> Any:
        return rospy.Time(0, self._core.latest_common_time(target_frame, source_frame))

    def _frameExists(self, frame_id: str) -> bool:
        return frame_id in self._core.frames()

    def _getFrameStrings(self) -> list[str]:
        return self._core.frames()

    def all_frames_as_string(self) -> str:
        return self._core.frames_as_string()

    def all_frames_as_yaml(self) -> str:
        return self._core.frames_as_yaml()

    def transform(self, object_stamped: Any, target_frame: str, timeout: Any = None) -> Any:
        msg = (
            "Buffer.transform needs tf2_geometry_msgs, which occugrid does not provide: "
            "look up the transform and apply it yourself"
        )
        raise NotImplementedError(msg)


class TransformListener:
    """tf2_ros.TransformListener: subscribes `buffer` to /tf and /tf_static."""

    def __init__(
        self,
        buffer: Buffer,
        queue_size: int | None = None,
        buff_size: int = 65536,
        tcp_nodelay: bool = False,
    ) -> None:
        self.buffer = buffer
        self.last_update = rospy.Time.now()
        self.tf_sub = rospy.Subscriber("/tf", TFMessage, self.callback, queue_size=queue_size)
        self.tf_static_sub = rospy.Subscriber(
            "/tf_static", TFMessage, self.static_callback, queue_size=queue_size
        )

    def unregister(self) -> None:
        self.tf_sub.unregister()
        self.tf_static_sub.unregister()

    def check_for_reset(self) -> None:
        now = rospy.Time.now()
        if now < self.last_update:
            jump = (self.last_update - now).to_sec()
            rospy.logwarn(f"Detected jump back in time of {jump:f}s. Clearing TF buffer.")
            self.buffer.clear()
        self.last_update = now

    def callback(self, data: Any) -> None:
        self.check_for_reset()
        for transform in data.transforms:
            self.buffer.set_transform(transform, "default_authority")

    def static_callback(self, data: Any) -> None:
        self.check_for_reset()
        for transform in data.transforms:
            self.buffer.set_transform_static(transform, "default_authority")


class TransformBroadcaster:
    """tf2_ros.TransformBroadcaster: publishes TransformStamped messages on /tf."""

    def __init__(self, queue_size: int = 100) -> None:
        self.pub_tf = rospy.Publisher("/tf", TFMessage, queue_size=queue_size)

    def sendTransform(self, transform: Any) -> None:
        transforms = list(transform) if isinstance(transform, list | tuple) else [transform]
        self.pub_tf.publish(TFMessage(transforms))


class StaticTransformBroadcaster:
    """tf2_ros.StaticTransformBroadcaster: publishes latched on /tf_static."""

    def __init__(self, queue_size: int = 100) -> None:
        self.pub_tf = rospy.Publisher("/tf_static", TFMessage, queue_size=queue_size, latch=True)

    def sendTransform(self, transform: Any) -> None:
        transforms = list(transform) if isinstance(transform, list | tuple) else [transform]
        self.pub_tf.publish(TFMessage(transforms))
