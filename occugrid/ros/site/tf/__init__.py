"""tf (ROS1's older TF library) for code written for it: `tf.transformations`, tf's exceptions
(the same classes as tf2_ros's, as in Noetic), and the old TransformListener and
TransformBroadcaster APIs on top of tf2_ros."""

from __future__ import annotations

from typing import Any

import tf2_ros
from tf import transformations
from tf2_ros import ConnectivityException, ExtrapolationException, LookupException
from tf2_ros import TransformException as Exception

__all__ = [
    "ConnectivityException",
    "Exception",
    "ExtrapolationException",
    "LookupException",
    "TransformBroadcaster",
    "TransformListener",
    "transformations",
]


def _strip(frame: str) -> str:
    return frame.lstrip("/")


class TransformListener:
    """tf.TransformListener: lookupTransform returns ([x, y, z], [x, y, z, w])."""

    def __init__(self, interpolate: bool = True, cache_time: Any = None) -> None:
        self._buffer = tf2_ros.Buffer(cache_time)
        self._listener = tf2_ros.TransformListener(self._buffer)

    def lookupTransform(
        self, target_frame: str, source_frame: str, time: Any
    ) -> tuple[list[float], list[float]]:
        msg = self._buffer.lookup_transform(_strip(target_frame), _strip(source_frame), time)
        t, q = msg.transform.translation, msg.transform.rotation
        return [t.x, t.y, t.z], [q.x, q.y, q.z, q.w]

    def canTransform(self, target_frame: str, source_frame: str, time: Any) -> bool:
        return bool(self._buffer.can_transform(_strip(target_frame), _strip(source_frame), time))

    def waitForTransform(
        self,
        target_frame: str,
        source_frame: str,
        time: Any,
        timeout: Any,
        polling_sleep_duration: Any = None,
    ) -> None:
        """Wait (on the bag's clock, letting the replay go on) until the lookup can succeed."""
        ok, error = self._buffer.can_transform(
            _strip(target_frame), _strip(source_frame), time, timeout, return_debug_tuple=True
        )
        if not ok:
            raise Exception(error)

    def getLatestCommonTime(self, source_frame: str, target_frame: str) -> Any:
        return self._buffer.get_latest_common_time(_strip(target_frame), _strip(source_frame))

    def frameExists(self, frame_id: str) -> bool:
        return self._buffer._frameExists(_strip(frame_id))

    def getFrameStrings(self) -> list[str]:
        return self._buffer._getFrameStrings()

    def allFramesAsString(self) -> str:
        return self._buffer.all_frames_as_string()


class TransformBroadcaster:
    """tf.TransformBroadcaster: sendTransform(translation, rotation, time, child, parent)."""

    def __init__(self, queue_size: int = 100) -> None:
        self._broadcaster = tf2_ros.TransformBroadcaster(queue_size)

    def sendTransform(
        self,
        translation: Any,
        rotation: Any,
        time: Any,
        child: str,
        parent: str,
    ) -> None:
        t = tf2_ros.TransformStamped()
        t.header.stamp = time
        t.header.frame_id = parent
        t.child_frame_id = child
        v, q = t.transform.translation, t.transform.rotation
        v.x, v.y, v.z = (float(c) for c in translation[:3])
        q.x, q.y, q.z, q.w = (float(c) for c in rotation[:4])
        self._broadcaster.sendTransform(t)

    def sendTransformMessage(self, transform: Any) -> None:
        self._broadcaster.sendTransform(transform)
