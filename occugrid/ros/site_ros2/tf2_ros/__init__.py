"""tf2_ros for ROS 2 code: Buffer, TransformListener, the broadcasters and tf2's exceptions.

The ROS 2 form (ros2/geometry2@humble, facts berkeley-lab6-ros2.md §3): `Buffer(cache_time,
node)`, `TransformListener(buffer, node, spin_thread=...)`, lookups at an rclpy `Time` or a
message `Time` (zero: the latest common time), results as ROS 2 `TransformStamped`. A thin layer
over occugrid.ros.tfbuffer (the math) and the node's subscriptions (the replayed /tf and
/tf_static). A lookup never waits: the single-threaded replay delivers no transform while a
callback runs, as rclpy's executor does not, so a timeout changes nothing there. A listener
with `spin_thread=True` has its own executor on the robot: while the node's code waits on such
a buffer outside a callback, the bag plays to the listener alone (graph_ros2.spin_threads), up
to the timeout in bag time, or one message per query without one (a polling loop).
"""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
from rclpy.clock import ClockType
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from rclpy.time import Time
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

from occugrid.ros import graph_ros2, node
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
from occugrid.ros.tfbuffer import Transform as _Transform

__all__ = [
    "Buffer",
    "BufferInterface",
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


def _stamp_ns(time: Any) -> int:
    """tf2_ros' rostime converter: a message Time (sec, nanosec) or an rclpy Time."""
    if hasattr(time, "sec") and hasattr(time, "nanosec"):
        return int(time.sec) * 1_000_000_000 + int(time.nanosec)
    if hasattr(time, "nanoseconds"):
        return int(time.nanoseconds)
    msg = "time must have sec and nanosec, or nanoseconds."
    raise TypeError(msg)


def _filled(cls: type, **values: Any) -> Any:
    """A message with every field set, without the setters' checks: they cost more than the
    lookup itself (one per scan), and the values are of the right types."""
    message = object.__new__(cls)
    for name, value in values.items():
        setattr(message, f"_{name}", value)
    return message


def _to_msg(target: str, source: str, value: _Transform) -> Any:
    x, y, z, qx, qy, qz, qw = value.parts
    secs, nsecs = divmod(value.stamp, 1_000_000_000)
    return _filled(
        TransformStamped,
        header=_filled(Header, stamp=_filled(TimeMsg, sec=secs, nanosec=nsecs), frame_id=target),
        child_frame_id=source,
        transform=_filled(
            Transform,
            translation=_filled(Vector3, x=x, y=y, z=z),
            rotation=_filled(Quaternion, x=qx, y=qy, z=qz, w=qw),
        ),
    )


class BufferInterface:
    """tf2_ros.BufferInterface: what every buffer offers (Buffer implements it)."""


class Buffer(BufferInterface):
    """tf2_ros.Buffer(cache_time=None, node=None): `cache_time` (an rclpy Duration) of
    transforms, 10 s by default."""

    def __init__(self, cache_time: Duration | None = None, node: Any = None) -> None:
        ns = DEFAULT_CACHE_TIME_NS if cache_time is None else int(cache_time.nanoseconds)
        self._core = TransformBuffer(ns)
        self._node = node
        self._served: list[Any] = []  # the subscriptions a spin-thread listener fills it from

    # -- feeding -------------------------------------------------------------------------------

    def _set(self, transform: Any, authority: str, static: bool) -> bool:
        t = transform.transform.translation
        q = transform.transform.rotation
        problem = self._core.set_transform(
            transform.header.frame_id,
            transform.child_frame_id,
            _stamp_ns(transform.header.stamp),
            (t.x, t.y, t.z),
            (q.x, q.y, q.z, q.w),
            static=static,
        )
        if problem is None:
            return True
        repeated = problem.startswith(("TF_REPEATED_DATA", "TF_OLD_DATA"))
        level = node.WARN if repeated else node.ERROR
        text = f"{problem} according to authority {authority}"
        graph_ros2.current().write_log(level, text, logger="tf2_buffer")
        return False

    def set_transform(self, transform: Any, authority: str) -> bool:
        return self._set(transform, authority, static=False)

    def set_transform_static(self, transform: Any, authority: str) -> bool:
        return self._set(transform, authority, static=True)

    def clear(self) -> None:
        self._core.clear()

    # -- queries -------------------------------------------------------------------------------

    def lookup_transform_core(self, target_frame: str, source_frame: str, time: Any) -> Any:
        value = self._core.lookup(target_frame, source_frame, _stamp_ns(time))
        return _to_msg(target_frame, source_frame, value)

    def can_transform_core(
        self, target_frame: str, source_frame: str, time: Any
    ) -> tuple[bool, str]:
        return self._core.can_transform(target_frame, source_frame, _stamp_ns(time))

    def _wait(self, target_frame: str, source_frame: str, time: Any, timeout: Any) -> None:
        """Let a spin-thread listener's subscriptions take the bag on until the transform is
        there or the next message is later than `timeout` of bag time (without a timeout, one
        message: the spin thread's progress while a loop polls)."""
        if not self._served or self.can_transform_core(target_frame, source_frame, time)[0]:
            return
        graph = graph_ros2.current()
        if timeout is None or timeout.nanoseconds == 0:
            graph.spin_threads(self._served)
            return
        deadline = graph.now + int(timeout.nanoseconds)
        while not self.can_transform_core(target_frame, source_frame, time)[0]:
            stamp = graph.next_stamp()
            if stamp is None or stamp > deadline or not graph.spin_threads(self._served):
                return

    def lookup_transform(
        self, target_frame: str, source_frame: str, time: Any, timeout: Duration | None = None
    ) -> Any:
        """target_frame <- source_frame at `time` (zero: the latest common time), as a
        TransformStamped stamped with the time used; tf2's exceptions on failure."""
        self._wait(target_frame, source_frame, time, timeout)
        return self.lookup_transform_core(target_frame, source_frame, time)

    def lookup_transform_full(  # noqa: PLR0917  # tf2_ros's signature
        self,
        target_frame: str,
        target_time: Any,
        source_frame: str,
        source_time: Any,
        fixed_frame: str,
        timeout: Duration | None = None,
    ) -> Any:
        """source at source_time -> fixed frame -> target at target_time."""
        stamped = self._core.lookup_full(
            target_frame, _stamp_ns(target_time), source_frame, _stamp_ns(source_time), fixed_frame
        )
        return _to_msg(target_frame, source_frame, stamped)

    def can_transform(
        self,
        target_frame: str,
        source_frame: str,
        time: Any,
        timeout: Duration | None = None,
        return_debug_tuple: bool = False,
    ) -> Any:
        self._wait(target_frame, source_frame, time, timeout)
        ok, error = self.can_transform_core(target_frame, source_frame, time)
        return (ok, error) if return_debug_tuple else ok

    def can_transform_full(  # noqa: PLR0917  # tf2_ros's signature
        self,
        target_frame: str,
        target_time: Any,
        source_frame: str,
        source_time: Any,
        fixed_frame: str,
        timeout: Duration | None = None,
        return_debug_tuple: bool = False,
    ) -> Any:
        ok_s, err_s = self.can_transform_core(fixed_frame, source_frame, source_time)
        ok_t, err_t = self.can_transform_core(fixed_frame, target_frame, target_time)
        ok, error = ok_s and ok_t, err_s or err_t
        return (ok, error) if return_debug_tuple else ok

    def get_latest_common_time(self, target_frame: str, source_frame: str) -> Time:
        stamp = self._core.latest_common_time(target_frame, source_frame)
        return Time(nanoseconds=stamp, clock_type=ClockType.ROS_TIME)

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
    """tf2_ros.TransformListener(buffer, node, *, spin_thread=False, qos=None, static_qos=None):
    subscribes `buffer` to /tf and /tf_static through `node`."""

    def __init__(
        self,
        buffer: Buffer,
        node: Any,
        *,
        spin_thread: bool = False,
        qos: QoSProfile | int | None = None,
        static_qos: QoSProfile | int | None = None,
    ) -> None:
        if qos is None:
            qos = QoSProfile(
                depth=100, durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST
            )
        if static_qos is None:
            static_qos = QoSProfile(
                depth=100,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
                history=HistoryPolicy.KEEP_LAST,
            )
        self.buffer = buffer
        self.node = node
        self.tf_sub = node.create_subscription(TFMessage, "/tf", self.callback, qos)
        self.tf_static_sub = node.create_subscription(
            TFMessage, "/tf_static", self.static_callback, static_qos
        )
        if spin_thread:
            buffer._served += [self.tf_sub._sub, self.tf_static_sub._sub]

    def __del__(self) -> None:
        """Nothing to stop: no thread was started."""

    def unregister(self) -> None:
        self.node.destroy_subscription(self.tf_sub)
        self.node.destroy_subscription(self.tf_static_sub)

    def callback(self, data: Any) -> None:
        for transform in data.transforms:
            self.buffer.set_transform(transform, "default_authority")

    def static_callback(self, data: Any) -> None:
        for transform in data.transforms:
            self.buffer.set_transform_static(transform, "default_authority")


class TransformBroadcaster:
    """tf2_ros.TransformBroadcaster(node, qos=None): TransformStamped messages on /tf."""

    def __init__(self, node: Any, qos: QoSProfile | int | None = None) -> None:
        self.pub_tf = node.create_publisher(TFMessage, "/tf", qos or QoSProfile(depth=100))

    def sendTransform(self, transform: Any) -> None:
        transforms = list(transform) if isinstance(transform, list | tuple) else [transform]
        self.pub_tf.publish(TFMessage(transforms=transforms))


class StaticTransformBroadcaster:
    """tf2_ros.StaticTransformBroadcaster(node, qos=None): transient local on /tf_static."""

    def __init__(self, node: Any, qos: QoSProfile | int | None = None) -> None:
        if qos is None:
            qos = QoSProfile(
                depth=1,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
                history=HistoryPolicy.KEEP_LAST,
            )
        self.pub_tf = node.create_publisher(TFMessage, "/tf_static", qos)

    def sendTransform(self, transform: Any) -> None:
        transforms = list(transform) if isinstance(transform, list | tuple) else [transform]
        self.pub_tf.publish(TFMessage(transforms=transforms))
