"""ROS message classes with ROS defaults, derived from the rosbags type store.

rosbags' own classes have no defaults and want numpy arrays of exact dtypes; student code written
for rospy expects `OccupancyGridUpdate()` to work and fields to be plain Python values. This module
builds one rospy-style class per type from the ROS1 Noetic store's field definitions (never by
hand), and converts to and from rosbags objects only at the bag boundary.

`Time` and `Duration` are rospy's: `secs`/`nsecs`, `to_sec()`, arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import total_ordering
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from occugrid.errors import MessageError

# Types the labs need that the stores lack (see facts/rosbags-and-raycasting.md).
_MISSING_ROS1 = {
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "map_msgs/msg/OccupancyGridUpdate": (
        "Header header\nint32 x\nint32 y\nuint32 width\nuint32 height\nint8[] data\n"
    ),
}
_MISSING_ROS2 = {
    "map_msgs/msg/OccupancyGridUpdate": (
        "std_msgs/Header header\nint32 x\nint32 y\nuint32 width\nuint32 height\nint8[] data\n"
    ),
}

_NUMPY_DTYPES = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "octet": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}
_FLOATS = {"float32", "float64"}
_BYTES = {"uint8", "char", "byte", "octet"}  # rospy gives these arrays as `bytes`

_TIME = "builtin_interfaces/msg/Time"
_DURATION = "builtin_interfaces/msg/Duration"

# Node kinds of rosbags field definitions.
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4


def _make_store(store_id: Stores, missing: dict[str, str]) -> Typestore:
    store = get_typestore(store_id)
    for name, text in missing.items():
        if name not in store.fielddefs:
            store.register(get_types_from_msg(text, name))
    return store


ROS1_STORE = _make_store(Stores.ROS1_NOETIC, _MISSING_ROS1)
ROS2_STORE = _make_store(Stores.ROS2_HUMBLE, _MISSING_ROS2)


@total_ordering
class _TVal:
    """A rospy time value: whole seconds and nanoseconds, normalised so 0 <= nsecs < 1e9."""

    __slots__ = ("nsecs", "secs")
    __msgtype__: ClassVar[str]

    def __init__(self, secs: int | float = 0, nsecs: int = 0) -> None:
        if isinstance(secs, float):
            whole = math.floor(secs)
            nsecs += round((secs - whole) * 1e9)
            secs = whole
        total = int(secs) * 1_000_000_000 + int(nsecs)
        self.secs, self.nsecs = divmod(total, 1_000_000_000)

    @classmethod
    def from_sec(cls, seconds: float) -> Any:
        return cls(seconds)

    @classmethod
    def from_nsec(cls, nanoseconds: int) -> Any:
        return cls(0, nanoseconds)

    @property
    def sec(self) -> int:
        return self.secs

    @property
    def nanosec(self) -> int:
        return self.nsecs

    def to_sec(self) -> float:
        return self.secs + self.nsecs * 1e-9

    def to_nsec(self) -> int:
        return self.secs * 1_000_000_000 + self.nsecs

    def is_zero(self) -> bool:
        return self.secs == 0 and self.nsecs == 0

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, _TVal):
            return NotImplemented
        return self.to_nsec() == other.to_nsec()

    def __lt__(self, other: _TVal) -> bool:
        return self.to_nsec() < other.to_nsec()

    def __hash__(self) -> int:
        return hash(self.to_nsec())

    def __repr__(self) -> str:
        return f"{type(self).__name__}[{self.to_nsec()}]"


class Duration(_TVal):
    """rospy.Duration."""

    __slots__ = ()
    __msgtype__ = _DURATION

    def __add__(self, other: object) -> Any:
        if isinstance(other, Time):
            return Time(0, self.to_nsec() + other.to_nsec())
        if isinstance(other, Duration):
            return Duration(0, self.to_nsec() + other.to_nsec())
        return NotImplemented

    def __sub__(self, other: object) -> Duration:
        if isinstance(other, Duration):
            return Duration(0, self.to_nsec() - other.to_nsec())
        return NotImplemented

    def __neg__(self) -> Duration:
        return Duration(0, -self.to_nsec())

    def __mul__(self, factor: float) -> Duration:
        return Duration(0, round(self.to_nsec() * factor))

    __rmul__ = __mul__


class Time(_TVal):
    """rospy.Time; `Time()` is time zero, which tf2 reads as 'the latest available'."""

    __slots__ = ()
    __msgtype__ = _TIME

    def __add__(self, other: object) -> Time:
        if isinstance(other, Duration):
            return Time(0, self.to_nsec() + other.to_nsec())
        return NotImplemented

    __radd__ = __add__

    def __sub__(self, other: object) -> Any:
        if isinstance(other, Time):
            return Duration(0, self.to_nsec() - other.to_nsec())
        if isinstance(other, Duration):
            return Time(0, self.to_nsec() - other.to_nsec())
        return NotImplemented


class Message:
    """Base of the generated classes: rospy's construction rules and value equality."""

    __slots__: ClassVar[tuple[str, ...]] = ()
    __msgtype__: ClassVar[str] = ""
    _type: ClassVar[str] = ""
    _md5sum: ClassVar[str] = ""
    _full_text: ClassVar[str] = ""
    _slot_types: ClassVar[list[str]] = []
    _fields: ClassVar[list[tuple[str, tuple[int, Any]]]] = []
    # Each field's default, worked out once per class: values that can be shared (numbers,
    # strings, bytes), and makers of those that cannot (nested messages, lists).
    _shared_defaults: ClassVar[tuple[tuple[str, Any], ...]] = ()
    _made_defaults: ClassVar[tuple[tuple[str, Callable[[], Any]], ...]] = ()

    def __init__(self, *args: Any, **kwds: Any) -> None:
        if not (args or kwds):
            for name, value in self._shared_defaults:
                setattr(self, name, value)
            for name, make in self._made_defaults:
                setattr(self, name, make())
            return
        if args and kwds:
            msg = f"{self._type}: give fields either all by position or all by name"
            raise TypeError(msg)
        if len(args) > len(self.__slots__):
            msg = f"{self._type} takes {len(self.__slots__)} fields, got {len(args)}"
            raise TypeError(msg)
        unknown = set(kwds) - set(self.__slots__)
        if unknown:
            msg = (
                f"{self._type} has no field {sorted(unknown)[0]!r}; fields: {list(self.__slots__)}"
            )
            raise TypeError(msg)
        given = dict(zip(self.__slots__, args, strict=False)) | kwds
        for name, node in self._fields:
            setattr(self, name, given[name] if name in given else _default(node))

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(_equal(getattr(self, n), getattr(other, n)) for n in self.__slots__)

    __hash__ = None  # type: ignore[assignment]  # mutable, like rospy messages

    def __repr__(self) -> str:
        inner = ", ".join(f"{n}={getattr(self, n)!r}" for n in self.__slots__)
        return f"{type(self).__name__}({inner})"


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    return bool(a == b)


def _default(node: tuple[int, Any]) -> Any:
    shared, make = _default_of(node)
    return shared if make is None else make()


def _default_of(node: tuple[int, Any]) -> tuple[Any, Callable[[], Any] | None]:
    """A field's ROS default: `(value, None)` when one value can serve every message,
    `(None, make)` when each message needs its own."""
    kind, rest = node
    if kind == _BASE:
        typ = rest[0]
        if typ == "string":
            return "", None
        if typ == "bool":
            return False, None
        return (0.0 if typ in _FLOATS else 0), None
    if kind == _NAME:
        return None, msg_class(rest)
    if kind == _ARRAY:
        sub, count = rest
        if sub[0] == _BASE and sub[1][0] in _BYTES:
            return bytes(count), None
        element, make = _default_of(sub)
        if make is None:
            return None, lambda: [element] * count
        return None, lambda: [make() for _ in range(count)]
    sub = rest[0]
    if sub[0] == _BASE and sub[1][0] in _BYTES:
        return b"", None
    return None, list


_CLASSES: dict[str, type] = {_TIME: Time, _DURATION: Duration}


def msg_class(msgtype: str) -> type:
    """The rospy-style class of `msgtype` (`pkg/msg/Name`, or rospy's `pkg/Name`)."""
    cls = _CLASSES.get(msgtype)  # a bag's messages come by the known names: one lookup each
    if cls is not None:
        return cls
    msgtype = normalize_msgtype(msgtype)
    cls = _CLASSES.get(msgtype)
    if cls is not None:
        return cls
    if msgtype not in ROS1_STORE.fielddefs:
        msg = f"unknown message type {msgtype!r}"
        raise MessageError(msg)
    consts, fields = ROS1_STORE.fielddefs[msgtype]
    full_text, md5 = ROS1_STORE.generate_msgdef(msgtype)
    pkg, _, name = msgtype.split("/")
    namespace: dict[str, Any] = {
        "__slots__": tuple(f[0] for f in fields),
        "__msgtype__": msgtype,
        "__module__": f"{pkg}.msg",
        "_type": f"{pkg}/{name}",
        "_md5sum": md5,
        "_full_text": full_text,
        "_slot_types": [_slot_type(f[1]) for f in fields],
        "_fields": list(fields),
    }
    for cname, _ctype, cvalue in consts:
        namespace[cname] = cvalue
    defaults = [(f[0], *_default_of(f[1])) for f in fields]
    namespace["_shared_defaults"] = tuple((n, v) for n, v, make in defaults if make is None)
    namespace["_made_defaults"] = tuple((n, make) for n, _, make in defaults if make is not None)
    cls = type(name, (Message,), namespace)
    _CLASSES[msgtype] = cls
    return cls


def normalize_msgtype(msgtype: str) -> str:
    """`pkg/Name` (ROS1 style) -> `pkg/msg/Name`; `pkg/msg/Name` is returned as is."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return msgtype


def _slot_type(node: tuple[int, Any]) -> str:
    kind, rest = node
    if kind == _BASE:
        return str(rest[0])
    if kind == _NAME:
        return str(rest)
    sub = _slot_type(rest[0])
    return f"{sub}[{rest[1]}]" if kind == _ARRAY else f"{sub}[]"


def package(pkg: str) -> SimpleNamespace:
    """Every message class of a package, by name: `package('sensor_msgs').LaserScan`."""
    prefix = f"{pkg}/msg/"
    names = [t for t in ROS1_STORE.fielddefs if t.startswith(prefix)]
    if not names:
        msg = f"no message package {pkg!r}"
        raise MessageError(msg)
    return SimpleNamespace(**{t[len(prefix) :]: msg_class(t) for t in names})


# -- conversion at the bag boundary ---------------------------------------------------------------


def to_rosbags(msg: Any, store: Typestore = ROS1_STORE) -> Any:
    """A rosbags object of `store`'s type for `msg`; fields the store lacks are dropped
    (a ROS1 header's `seq` in a ROS2 bag), fields it has and `msg` lacks get their defaults."""
    msgtype = msg.__msgtype__
    if msgtype not in store.fielddefs:
        text = f"message type {msgtype} is not in the {store!r} type store"
        raise MessageError(text)
    _, fields = store.fielddefs[msgtype]
    values = {}
    for name, node in fields:
        value = getattr(msg, name) if hasattr(msg, name) else _default(node)
        values[name] = _to_rosbags_value(value, node, store)
    return store.types[msgtype](**values)


def _to_rosbags_value(value: Any, node: tuple[int, Any], store: Typestore) -> Any:
    kind, rest = node
    if kind == _BASE:
        typ = rest[0]
        if typ == "string":
            return str(value)
        if typ == "bool":
            return bool(value)
        return float(value) if typ in _FLOATS else int(value)
    if kind == _NAME:
        if rest in (_TIME, _DURATION):
            return store.types[rest](sec=int(value.secs), nanosec=int(value.nsecs))
        return to_rosbags(value, store)
    sub = rest[0]
    if sub[0] == _BASE and sub[1][0] != "string":
        dtype = _NUMPY_DTYPES[sub[1][0]]
        if isinstance(value, bytes | bytearray):
            return np.frombuffer(value, dtype=np.uint8).astype(dtype)
        return np.asarray(value, dtype=dtype).reshape(-1)
    return [_to_rosbags_value(v, sub, store) for v in value]


def from_rosbags(obj: Any, msgtype: str | None = None) -> Any:
    """The rospy-style message for a rosbags object of either store, as `msgtype` (default:
    the object's own type). Fields are matched by name, so a type of another name and the same
    fields (a bag's old `roslib/Header` in a LaserScan) converts to the type the field declares."""
    cls = msg_class(msgtype or obj.__msgtype__)
    if cls in (Time, Duration):
        return cls(int(obj.sec), int(obj.nanosec))
    msg = cls.__new__(cls)
    for name, node in cls._fields:
        if hasattr(obj, name):
            setattr(msg, name, _from_rosbags_value(getattr(obj, name), node))
        else:
            setattr(msg, name, _default(node))
    return msg


def _from_rosbags_value(value: Any, node: tuple[int, Any]) -> Any:
    kind, rest = node
    if kind == _BASE:
        return value
    if kind == _NAME:
        return from_rosbags(value, rest)
    sub = rest[0]
    if sub[0] == _BASE and sub[1][0] != "string":
        if sub[1][0] in _BYTES:
            return bytes(np.asarray(value, dtype=np.uint8))
        return np.asarray(value).tolist()
    if sub[0] == _BASE:
        return list(value)
    return [_from_rosbags_value(v, sub) for v in value]


def __getattr__(name: str) -> type:
    """`occugrid.msgs.LaserScan` etc.: the lab's types by their bare names."""
    msgtype = LAB_TYPES.get(name)
    if msgtype is None:
        msg = f"module 'occugrid.msgs' has no attribute {name!r}"
        raise AttributeError(msg)
    return msg_class(msgtype)


LAB_TYPES = {
    "Header": "std_msgs/msg/Header",
    "ColorRGBA": "std_msgs/msg/ColorRGBA",
    "Point": "geometry_msgs/msg/Point",
    "Quaternion": "geometry_msgs/msg/Quaternion",
    "Pose": "geometry_msgs/msg/Pose",
    "PoseStamped": "geometry_msgs/msg/PoseStamped",
    "PoseWithCovariance": "geometry_msgs/msg/PoseWithCovariance",
    "Twist": "geometry_msgs/msg/Twist",
    "TwistWithCovariance": "geometry_msgs/msg/TwistWithCovariance",
    "Vector3": "geometry_msgs/msg/Vector3",
    "Transform": "geometry_msgs/msg/Transform",
    "TransformStamped": "geometry_msgs/msg/TransformStamped",
    "LaserScan": "sensor_msgs/msg/LaserScan",
    "Odometry": "nav_msgs/msg/Odometry",
    "OccupancyGrid": "nav_msgs/msg/OccupancyGrid",
    "MapMetaData": "nav_msgs/msg/MapMetaData",
    "OccupancyGridUpdate": "map_msgs/msg/OccupancyGridUpdate",
    "TFMessage": "tf2_msgs/msg/TFMessage",
    "Marker": "visualization_msgs/msg/Marker",
    "MarkerArray": "visualization_msgs/msg/MarkerArray",
}
