"""A tf2-style transform buffer in pure numpy: frame tree, time caches, lookup, interpolation.

It behaves like tf2's `BufferCore` as the labs meet it: each child frame has a cache of stamped
transforms to its parent (pruned to `cache_time` behind the newest entry) or one static transform
valid at every time; `lookup(target, source, t)` composes the transforms on the path through the
frames' lowest common ancestor, interpolating each dynamic link at `t` (linear translation, slerp
rotation); `t = 0` means the latest time every dynamic link on the path has data for. Failures raise
tf2's exceptions with tf2's messages. Times are integer nanoseconds; quaternions are [x, y, z, w].

The path between two frames is worked out once and remembered until the tree changes (a new
child frame, a frame given another parent, `clear`); a lookup then only composes its links.

It never imports rospy or message classes: `tf2_ros` wraps it for student code.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

DEFAULT_CACHE_TIME_NS = 10_000_000_000
_MAX_GRAPH_DEPTH = 1000
_QUATERNION_TOLERANCE = 10e-3

# A transform as plain floats (tx, ty, tz, qx, qy, qz, qw). A lookup composes several transforms
# and runs once per scan: float arithmetic on tuples costs a fraction of building small arrays.
_Parts = tuple[float, float, float, float, float, float, float]
_IDENTITY: _Parts = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


class TransformException(Exception):  # noqa: N818  # tf2's names
    """tf2.TransformException: base of every lookup failure."""


class LookupException(TransformException):
    """A frame the lookup names has never been seen."""


class ConnectivityException(TransformException):
    """Both frames exist but lie in trees that are not connected."""


class ExtrapolationException(TransformException):
    """The time asked for lies outside the buffered data of a dynamic link."""


class InvalidArgumentException(TransformException):
    """A frame id is empty or starts with '/'."""


class TimeoutException(TransformException):
    """The transform did not become available within the timeout."""


@dataclass(frozen=True)
class Transform:
    """A rigid transform: `translation` (3,) and unit `rotation` (4,) [x, y, z, w], at `stamp`."""

    translation: np.ndarray
    rotation: np.ndarray
    stamp: int = 0

    @staticmethod
    def identity(stamp: int = 0) -> Transform:
        return Transform(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), stamp)

    @staticmethod
    def from_parts(parts: _Parts, stamp: int = 0) -> Transform:
        return Transform(np.array(parts[:3]), np.array(parts[3:]), stamp)

    @cached_property
    def parts(self) -> _Parts:
        """The transform as seven floats: translation, then rotation."""
        return (*self.translation.tolist(), *self.rotation.tolist())  # type: ignore[return-value]

    def __mul__(self, other: Transform) -> Transform:
        """`self * other` applies `other` first: (a_T_b * b_T_c) = a_T_c."""
        return Transform.from_parts(_compose(self.parts, other.parts), self.stamp)

    def inverse(self) -> Transform:
        return Transform.from_parts(_invert(self.parts), self.stamp)

    def apply(self, point: np.ndarray) -> np.ndarray:
        return self.translation + rotate(self.rotation, np.asarray(point, dtype=np.float64))


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a*b of [x, y, z, w] quaternions (rotate by b, then by a)."""
    return np.array(_product(_floats(a), _floats(b)))


def quaternion_conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]])


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The vector v rotated by the unit quaternion q."""
    return np.array(_rotate(_floats(q), _floats(v)))


def _floats(values: Any) -> tuple[float, ...]:
    return tuple(float(c) for c in values)


def _product(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _rotate(q: tuple[float, ...], v: tuple[float, ...]) -> tuple[float, float, float]:
    ux, uy, uz, w = q
    vx, vy, vz = v
    # v + 2w (u x v) + u x (2 u x v), written out (np.cross costs ~15 us a call on 3-vectors)
    tx, ty, tz = 2.0 * (uy * vz - uz * vy), 2.0 * (uz * vx - ux * vz), 2.0 * (ux * vy - uy * vx)
    return (
        vx + w * tx + (uy * tz - uz * ty),
        vy + w * ty + (uz * tx - ux * tz),
        vz + w * tz + (ux * ty - uy * tx),
    )


def _compose(a: _Parts, b: _Parts) -> _Parts:
    """a * b: b's translation rotated by a and moved by a's, rotations multiplied."""
    x, y, z = _rotate(a[3:], b[:3])
    return (a[0] + x, a[1] + y, a[2] + z, *_product(a[3:], b[3:]))


def _invert(a: _Parts) -> _Parts:
    conjugate = (-a[3], -a[4], -a[5], a[6])
    x, y, z = _rotate(conjugate, a[:3])
    return (-x, -y, -z, *conjugate)


def slerp(q0: np.ndarray, q1: np.ndarray, ratio: float) -> np.ndarray:
    """Spherical interpolation along the shortest arc, as tf2::slerp."""
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    theta = math.acos(min(1.0, dot))
    if theta == 0.0:
        return np.array(q0, dtype=np.float64)
    s0 = math.sin((1.0 - ratio) * theta) / math.sin(theta)
    s1 = math.sin(ratio * theta) / math.sin(theta)
    return s0 * q0 + s1 * q1


def format_time(stamp: int) -> str:
    """A time as ROS1 prints it: seconds, a dot, nine digits of nanoseconds."""
    secs, nsecs = divmod(int(stamp), 1_000_000_000)
    return f"{secs}.{nsecs:09d}"


@dataclass
class _Cache:
    """The transforms of one child frame to its parent(s), sorted by stamp."""

    static: bool
    stamps: list[int] = field(default_factory=list)
    parents: list[str] = field(default_factory=list)
    values: list[Transform] = field(default_factory=list)
    one_parent: bool = True  # every entry has the same parent: the frame's place in the tree

    def latest(self) -> int:
        return 0 if self.static or not self.stamps else self.stamps[-1]

    def parent_at(self, stamp: int) -> str:
        if self.static or stamp == 0:
            return self.parents[-1]
        i = bisect.bisect_left(self.stamps, stamp)
        return self.parents[min(i, len(self.parents) - 1)]

    def at(self, stamp: int) -> tuple[str, Transform]:
        """The parent and the transform to it at `stamp` (0 = latest); ExtrapolationException
        outside the buffered range (with tf2's message, without the frame names)."""
        if self.static:
            return self.parents[-1], self.values[-1]
        stamps = self.stamps
        if stamp == 0 or (len(stamps) == 1 and stamps[0] == stamp):
            return self.parents[-1], self.values[-1]
        if len(stamps) == 1:
            msg = (
                f"Lookup would require extrapolation at time {format_time(stamp)}, "
                f"but only time {format_time(stamps[0])} is in the buffer"
            )
            raise ExtrapolationException(msg)
        if stamp > stamps[-1]:
            msg = (
                "Lookup would require extrapolation into the future.  Requested time "
                f"{format_time(stamp)} but the latest data is at time {format_time(stamps[-1])}"
            )
            raise ExtrapolationException(msg)
        if stamp < stamps[0]:
            msg = (
                "Lookup would require extrapolation into the past.  Requested time "
                f"{format_time(stamp)} but the earliest data is at time {format_time(stamps[0])}"
            )
            raise ExtrapolationException(msg)
        i = bisect.bisect_left(stamps, stamp)
        if stamps[i] == stamp:
            return self.parents[i], self.values[i]
        before, after = self.values[i - 1], self.values[i]
        if self.parents[i - 1] != self.parents[i]:
            return self.parents[i - 1], before
        ratio = (stamp - stamps[i - 1]) / (stamps[i] - stamps[i - 1])
        translation = before.translation + ratio * (after.translation - before.translation)
        rotation = slerp(before.rotation, after.rotation, ratio)
        rotation = rotation / np.linalg.norm(rotation)
        return self.parents[i], Transform(translation, rotation, stamp)


class TransformBuffer:
    """The frame tree of one process: feed it with `set_transform`, query it with `lookup`."""

    def __init__(self, cache_time_ns: int = DEFAULT_CACHE_TIME_NS) -> None:
        self.cache_time_ns = int(cache_time_ns)
        self._caches: dict[str, _Cache] = {}
        self._known: set[str] = set()
        # (target, source) -> _path's answer, for paths whose frames each have one parent (the
        # same path at every time); emptied whenever the tree changes
        self._paths: dict[tuple[str, str], tuple[list[str], list[str]]] = {}

    def clear(self) -> None:
        """Forget every dynamic transform (static ones stay, as in tf2)."""
        self._paths.clear()
        self._caches = {k: c for k, c in self._caches.items() if c.static}
        self._known = set(self._caches)
        for cache in self._caches.values():
            self._known.update(cache.parents)

    def frames(self) -> list[str]:
        """Every frame seen, as child or as parent, sorted."""
        return sorted(self._known)

    def parent(self, frame: str) -> str | None:
        """The latest parent of `frame`, None for a root or an unknown frame."""
        cache = self._caches.get(frame)
        return cache.parents[-1] if cache else None

    def frames_as_string(self) -> str:
        """tf2's allFramesAsString: a line for each frame that has a parent."""
        lines = [f"Frame {f} exists with parent {p}." for f, p in self._parented()]
        return "\n".join(lines) + ("\n" if lines else "")

    def frames_as_yaml(self) -> str:
        """tf2's allFramesAsYAML, as the kit gives it: each frame with a parent and its parent."""
        return "\n".join(f"{f}: \n  parent: '{p}'" for f, p in self._parented())

    def _parented(self) -> list[tuple[str, str]]:
        return [(f, p) for f in self.frames() if (p := self.parent(f)) is not None]

    def set_transform(
        self,
        parent: str,
        child: str,
        stamp: int,
        translation: np.ndarray | tuple[float, float, float],
        rotation: np.ndarray | tuple[float, float, float, float],
        *,
        static: bool = False,
    ) -> str | None:
        """Add a transform; None when stored, else tf2's reason for ignoring it (a TF_* code)."""
        parent, child = parent.lstrip("/"), child.lstrip("/")
        t = np.array(translation, dtype=np.float64).reshape(3)
        q = np.array(rotation, dtype=np.float64).reshape(4)
        if child == parent:
            return (
                f"TF_SELF_TRANSFORM: Ignoring transform with frame_id and child_frame_id "
                f'"{child}" because they are the same'
            )
        if not child:
            return "TF_NO_CHILD_FRAME_ID: Ignoring transform because child_frame_id not set"
        if not parent:
            return (
                f'TF_NO_FRAME_ID: Ignoring transform with child_frame_id "{child}" because '
                "frame_id not set"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            return (
                f'TF_NAN_INPUT: Ignoring transform for child_frame_id "{child}" from frame_id '
                f'"{parent}" because of a nan value in the transform'
            )
        norm2 = float(np.dot(q, q))
        if abs(norm2 - 1.0) > _QUATERNION_TOLERANCE:
            return (
                f'TF_DENORMALIZED_QUATERNION: Ignoring transform for child_frame_id "{child}" '
                f'from frame_id "{parent}" because of an invalid quaternion in the transform '
                f"({q[0]} {q[1]} {q[2]} {q[3]})"
            )
        value = Transform(t, q / math.sqrt(norm2), int(stamp))
        cache = self._caches.get(child)
        if cache is None or cache.static != static:
            cache = self._caches[child] = _Cache(static=static)
            self._paths.clear()
        self._known.update((parent, child))
        if static:
            if cache.parents and cache.parents[-1] != parent:
                self._paths.clear()
            cache.stamps, cache.parents, cache.values = [int(stamp)], [parent], [value]
            return None
        return self._insert(cache, parent, child, value)

    def _insert(self, cache: _Cache, parent: str, child: str, value: Transform) -> str | None:
        stamps = cache.stamps
        if stamps and value.stamp + self.cache_time_ns < stamps[-1]:
            return f"TF_OLD_DATA ignoring data from the past for frame {child}"
        i = bisect.bisect_left(stamps, value.stamp)
        if i < len(stamps) and stamps[i] == value.stamp:
            return (
                f"TF_REPEATED_DATA ignoring data with redundant timestamp for frame {child} "
                f"at time {format_time(value.stamp)}"
            )
        if cache.one_parent and cache.parents and cache.parents[0] != parent:
            cache.one_parent = False  # the frame moves in the tree: its paths depend on the time
            self._paths.clear()
        stamps.insert(i, value.stamp)
        cache.parents.insert(i, parent)
        cache.values.insert(i, value)
        oldest = stamps[-1] - self.cache_time_ns
        drop = bisect.bisect_left(stamps, oldest)
        if drop:
            del stamps[:drop], cache.parents[:drop], cache.values[:drop]
            if not cache.one_parent:
                cache.one_parent = len(set(cache.parents)) == 1
        return None

    def _validate(self, frame: str, argument: str) -> None:
        where = f"lookupTransform argument {argument}"
        if not frame:
            msg = f"Invalid argument passed to {where} in tf2 frame_ids cannot be empty"
            raise InvalidArgumentException(msg)
        if frame.startswith("/"):
            msg = (
                f'Invalid argument "{frame}" passed to {where} in tf2 frame_ids cannot start '
                "with a '/' like: "
            )
            raise InvalidArgumentException(msg)
        if frame not in self._known:
            msg = f'"{frame}" passed to {where} does not exist. '
            raise LookupException(msg)

    def _chain(self, frame: str, stamp: int | None) -> list[str]:
        """`frame` and its ancestors up to the root, using the parents at `stamp`."""
        chain = [frame]
        while (cache := self._caches.get(chain[-1])) is not None:
            chain.append(cache.parent_at(stamp or 0))
            if len(chain) > _MAX_GRAPH_DEPTH:
                msg = "The tf tree is invalid because it contains a loop."
                raise LookupException(msg)
        return chain

    def _path(self, target: str, source: str, stamp: int) -> tuple[list[str], list[str]]:
        """The frames from source up to (not including) the common ancestor, and from target."""
        known = self._paths.get((target, source))
        if known is not None:
            return known
        up = self._chain(source, stamp)
        down = self._chain(target, stamp)
        in_up = {f: i for i, f in enumerate(up)}
        for j, frame in enumerate(down):
            if frame in in_up:
                path = up[: in_up[frame]], down[:j]
                if all(self._caches[f].one_parent for f in (*path[0], *path[1])):
                    self._paths[target, source] = path
                return path
        msg = (
            f"Could not find a connection between '{target}' and '{source}' because they are "
            "not part of the same tree.Tf has two or more unconnected trees."
        )
        raise ConnectivityException(msg)

    def latest_common_time(self, target: str, source: str) -> int:
        """The newest time every dynamic link between the frames has data for (0: all static)."""
        self._validate(target, "target_frame")
        self._validate(source, "source_frame")
        if target == source:
            cache = self._caches.get(target)
            return cache.latest() if cache else 0
        up, down = self._path(target, source, 0)
        latest = [self._caches[f].latest() for f in up + down]
        dynamic = [t for t in latest if t]
        return min(dynamic) if dynamic else 0

    def lookup(self, target: str, source: str, stamp: int = 0) -> Transform:
        """target_T_source at `stamp` (0 = latest common time): maps points given in `source`
        into `target`; its `stamp` is the time used."""
        stamp = int(stamp)
        if stamp == 0:
            stamp = self.latest_common_time(target, source)
        else:
            self._validate(target, "target_frame")
            self._validate(source, "source_frame")
        if target == source:
            return Transform.identity(stamp)
        up, down = self._path(target, source, stamp)
        link = self._link
        ancestor_T_source = _IDENTITY
        for frame in reversed(up):
            ancestor_T_source = _compose(ancestor_T_source, link(frame, stamp, source, target))
        ancestor_T_target = _IDENTITY
        for frame in reversed(down):
            ancestor_T_target = _compose(ancestor_T_target, link(frame, stamp, source, target))
        return Transform.from_parts(_compose(_invert(ancestor_T_target), ancestor_T_source), stamp)

    def lookup_full(
        self, target: str, target_stamp: int, source: str, source_stamp: int, fixed: str
    ) -> Transform:
        """target at `target_stamp` <- `fixed` <- source at `source_stamp` (tf2's
        lookupTransform with a fixed frame), stamped with the target's time."""
        fixed_T_source = self.lookup(fixed, source, source_stamp)
        fixed_T_target = self.lookup(fixed, target, target_stamp)
        value = fixed_T_target.inverse() * fixed_T_source
        return Transform(value.translation, value.rotation, fixed_T_target.stamp)

    def _link(self, frame: str, stamp: int, source: str, target: str) -> _Parts:
        try:
            return self._caches[frame].at(stamp)[1].parts
        except ExtrapolationException as exc:
            msg = f"{exc}, when looking up transform from frame [{source}] to frame [{target}]"
            raise ExtrapolationException(msg) from None

    def can_transform(self, target: str, source: str, stamp: int = 0) -> tuple[bool, str]:
        """Whether `lookup` would succeed, and tf2's error message when it would not."""
        try:
            self.lookup(target, source, stamp)
        except TransformException as exc:
            return False, str(exc)
        return True, ""
