"""Read any ROS1 or ROS2 bag into occugrid messages; write ROS1 `.bag` and ROS2 bags (mcap or
sqlite3 storage, with the QoS profiles their publishers offered).

Reading goes through rosbags' AnyReader (ROS1 `.bag`, ROS2 directories with mcap or sqlite3
storage, or a bare `.mcap` file). Every failure a user can cause becomes a `BagError` naming the
file and what is wrong.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from occugrid.errors import BagError, MessageError
from occugrid.msgs import ROS1_STORE, ROS2_STORE, from_rosbags, normalize_msgtype, to_rosbags

BagFormat = Literal["ros1", "mcap", "sqlite3"]
# rosbag2 metadata versions: sqlite3 bags keep the QoS profiles as one YAML string, the form Humble
# reads and writes (version 8: the oldest rosbags writes); mcap bags are Jazzy's (version 9).
_ROS2_WRITERS: dict[str, tuple[StoragePlugin, Literal[8, 9]]] = {
    "mcap": (StoragePlugin.MCAP, 9),
    "sqlite3": (StoragePlugin.SQLITE3, 8),
}
_FOREVER = QosTime(sec=2147483647, nsec=4294967295)  # DDS's infinite duration, as rmw reports it


def qos_profile(
    depth: int,
    *,
    best_effort: bool = False,
    transient_local: bool = False,
) -> Qos:
    """An offered QoS profile as rosbag2 stores it: KEEP_LAST `depth`, RELIABLE (or BEST_EFFORT),
    VOLATILE (or TRANSIENT_LOCAL), no deadline, lifespan or lease, automatic liveliness."""
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.BEST_EFFORT if best_effort else QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=_FOREVER,
        lifespan=_FOREVER,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_FOREVER,
        avoid_ros_namespace_conventions=False,
    )


# rclcpp::SensorDataQoS(), what both TurtleBot3 lidar drivers offer on /scan (rmw's
# rmw_qos_profile_sensor_data), and the StaticTransformBroadcaster's /tf_static profile.
SENSOR_DATA_QOS = qos_profile(5, best_effort=True)
TF_STATIC_QOS = qos_profile(1, transient_local=True)


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: its topic, the recording time in nanoseconds and the message."""

    topic: str
    timestamp: int
    msgtype: str
    msg: Any


def _open(path: Path) -> AnyReader:
    if not path.exists():
        msg = f"{path}: no such bag"
        raise BagError(msg)
    if path.is_dir() and not (path / "metadata.yaml").exists():
        msg = f"{path}: a directory without metadata.yaml is not a ROS2 bag"
        raise BagError(msg)
    reader = AnyReader([path], default_typestore=ROS2_STORE)
    try:
        reader.open()
    except Exception as exc:  # rosbags raises many kinds on a file that is not a bag
        raise BagError(f"{path}: not a readable bag ({_reason(exc)})") from exc
    return reader


def _reason(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0][:200]


def topics(path: str | Path) -> dict[str, str]:
    """The topics of a bag and their message types (`pkg/msg/Name`)."""
    path = Path(path)
    reader = _open(path)
    try:
        return {name: info.msgtype or "" for name, info in reader.topics.items()}
    finally:
        reader.close()


def offered_qos(path: str | Path) -> dict[str, tuple[Qos, ...]]:
    """The QoS profiles a ROS2 bag recorded for each topic's publishers (none for a ROS1 bag or a
    topic recorded without them): e.g. to see that /scan was offered best effort."""
    path = Path(path)
    reader = _open(path)
    try:
        return {
            c.topic: tuple(getattr(c.ext, "offered_qos_profiles", ())) for c in reader.connections
        }
    finally:
        reader.close()


def check_topics(path: str | Path, required: Mapping[str, str]) -> None:
    """Raise a `BagError` unless the bag has each required topic with the given type."""
    path = Path(path)
    reader = _open(path)
    try:
        _check_required(path, reader, required)
    finally:
        reader.close()


def _check_required(path: Path, reader: AnyReader, required: Mapping[str, str]) -> None:
    present = {name: info.msgtype or "" for name, info in reader.topics.items()}
    listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(present.items())) or "none"
    for topic, msgtype in required.items():
        if topic not in present:
            msg = f"{path}: topic {topic} is missing; the bag has: {listing}"
            raise BagError(msg)
        if present[topic] != normalize_msgtype(msgtype):
            msg = (
                f"{path}: topic {topic} carries {present[topic]}, "
                f"expected {normalize_msgtype(msgtype)}"
            )
            raise BagError(msg)


def read_messages(
    path: str | Path,
    topic_names: Iterable[str] | None = None,
    *,
    required: Mapping[str, str] | None = None,
    convert: Callable[[Any], Any] = from_rosbags,
) -> Iterator[BagMessage]:
    """The bag's messages (optionally only some topics), as occugrid messages in time order.

    With `required` ({topic: type}), a `BagError` is raised before the first message unless the
    bag has each of those topics with that type. `convert` makes the message of a rosbags object
    (default: the rospy-style classes; `occugrid.msgs_ros2.from_rosbags` for rclpy code).
    """
    path = Path(path)
    reader = _open(path)
    try:
        if required:
            _check_required(path, reader, required)
        wanted = set(topic_names) if topic_names is not None else None
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return  # rosbags reads every topic when given no connection
        try:
            for conn, timestamp, raw in reader.messages(connections=conns):
                obj = reader.deserialize(raw, conn.msgtype)
                yield BagMessage(conn.topic, timestamp, conn.msgtype, convert(obj))
        except BagError:
            raise
        except Exception as exc:  # rosbags raises many kinds on a damaged bag
            raise BagError(f"{path}: the bag is corrupt or truncated ({_reason(exc)})") from exc
    finally:
        reader.close()


def write_bag(
    path: str | Path,
    records: Iterable[tuple[str, int, Any]],
    fmt: BagFormat = "ros1",
    *,
    latched: Iterable[str] = (),
    qos: Mapping[str, Qos] | None = None,
) -> Path:
    """Write `(topic, timestamp_ns, message)` records to a new ROS1 `.bag` or ROS2 bag.

    `fmt="mcap"` or `"sqlite3"` writes a ROS2 bag directory (metadata.yaml plus one `.mcap` or
    `.db3` file, named after the directory). Topics in `latched` are marked latched (ROS1) or
    offered transient-local (ROS2, `TF_STATIC_QOS`), as `/tf_static` is. `qos` gives a ROS2
    topic the profile its publisher offered (e.g. `SENSOR_DATA_QOS` for `/scan`); a ROS2 topic in
    neither records no profile.
    """
    path = Path(path)
    if path.exists():
        msg = f"{path}: exists already; remove it or choose another output path"
        raise BagError(msg)
    profiles = dict.fromkeys(latched, TF_STATIC_QOS) | dict(qos or {})
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "ros1":
        return _write_ros1(path, records, set(latched))
    if fmt in _ROS2_WRITERS:
        return _write_ros2(path, records, fmt, profiles)
    msg = f"unknown bag format {fmt!r}; use 'ros1', 'mcap' or 'sqlite3'"
    raise BagError(msg)


def _write_ros1(path: Path, records: Iterable[tuple[str, int, Any]], latched: set[str]) -> Path:
    with Writer1(path) as writer:
        conns: dict[str, Any] = {}
        for topic, timestamp, message in records:
            conn = conns.get(topic)
            if conn is None:
                conn = writer.add_connection(
                    topic,
                    message.__msgtype__,
                    typestore=ROS1_STORE,
                    callerid="/occugrid_sim",
                    latching=1 if topic in latched else None,
                )
                conns[topic] = conn
            _check_type(topic, conn.msgtype, message)
            data = ROS1_STORE.serialize_ros1(to_rosbags(message, ROS1_STORE), conn.msgtype)
            writer.write(conn, timestamp, data)
    return path


def _write_ros2(
    path: Path,
    records: Iterable[tuple[str, int, Any]],
    fmt: str,
    profiles: Mapping[str, Qos],
) -> Path:
    storage, version = _ROS2_WRITERS[fmt]
    with Writer2(path, version=version, storage_plugin=storage) as writer:
        conns: dict[str, Any] = {}
        for topic, timestamp, message in records:
            conn = conns.get(topic)
            if conn is None:
                profile = profiles.get(topic)
                conn = writer.add_connection(
                    topic,
                    message.__msgtype__,
                    typestore=ROS2_STORE,
                    offered_qos_profiles=() if profile is None else (profile,),
                )
                conns[topic] = conn
            _check_type(topic, conn.msgtype, message)
            data = ROS2_STORE.serialize_cdr(to_rosbags(message, ROS2_STORE), conn.msgtype)
            writer.write(conn, timestamp, data)
    return path


def _check_type(topic: str, msgtype: str, message: Any) -> None:
    if message.__msgtype__ != msgtype:
        msg = f"topic {topic} was started with {msgtype}, got a {message.__msgtype__}"
        raise MessageError(msg)
