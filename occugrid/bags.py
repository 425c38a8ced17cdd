"""Read any ROS1 or ROS2 bag into occugrid messages; write ROS1 `.bag` and ROS2 bags (mcap or
sqlite3 storage, with the QoS profiles their publishers offered).

Reading goes through rosbags' AnyReader (ROS1 `.bag`, ROS2 directories with mcap or sqlite3
storage, or a bare `.mcap` file). A bag is read for the topics a run asks for: the types of the
others, a robot's custom messages included, are never converted, so they cannot fail a run. The
definitions a bag carries are used (every ROS1 bag has them, ROS2 bags where their metadata or mcap
schemas hold them); types a ROS2 bag does not define come from the Humble store. A ROS1 bag
whose index records are inconsistent is read by rebuilding its index from the chunks, as
`rosbag reindex` does (`broken_index` says so, for the note a run prints). Every failure a user can
cause becomes a `BagError` naming the file and what is wrong: an index that cannot be rebuilt says
to run `rosbag reindex`, a file that is no bag says what a bag is.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag1.reader import Header, IndexData, RecordType, read_bytes, read_uint32
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from occugrid.errors import BagError, BrokenIndexError, MessageError
from occugrid.msgs import (
    ROS1_STORE,
    ROS2_STORE,
    from_rosbags,
    msg_class,
    normalize_msgtype,
    to_rosbags,
)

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

ALIASES = {"tf/msg/tfMessage": "tf2_msgs/msg/TFMessage"}
"""Old names of the types the labs read, as bags recorded before ROS Hydro carry them (their
fields are the new type's), mapped to the name occugrid delivers them as."""

_NOT_A_BAG = (
    "not a bag (a ROS1 bag is a .bag file, a ROS2 bag a folder with metadata.yaml, or its .mcap "
    "file)"
)


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: its topic, the recording time in nanoseconds and the message."""

    topic: str
    timestamp: int
    msgtype: str
    msg: Any


def _open(path: Path, *, strict: bool = False) -> AnyReader:
    """An open reader of the bag; a ROS1 bag whose index is broken is read with its index
    rebuilt from the chunks, unless `strict` (then, or when that fails too, `BrokenIndexError`)."""
    try:
        return _open_reader(path, reindex=False)
    except BrokenIndexError as exc:
        if strict:
            raise
        broken = exc
    try:
        return _open_reader(path, reindex=True)
    except BagError:
        raise broken from None


def _open_reader(path: Path, *, reindex: bool) -> AnyReader:
    if not path.exists():
        msg = f"{path}: no such bag"
        raise BagError(msg)
    if path.is_dir() and not (path / "metadata.yaml").exists():
        msg = (
            f"{path}: a directory without metadata.yaml is not a ROS2 bag (if it is one that lost "
            "its metadata, `ros2 bag reindex` rebuilds it)"
        )
        raise BagError(msg)
    if path.is_file() and path.suffix not in (".bag", ".mcap"):
        raise BagError(f"{path}: {_NOT_A_BAG}")
    try:
        reader = AnyReader([path], default_typestore=ROS2_STORE)
        if not reader.is2:
            reader.readers = [_Ros1Reader(path, reindex=reindex)]
        reader.open()
    except Exception as exc:  # rosbags raises many kinds on a file that is not a bag
        reason = _open_failure(path, exc)
        if reason.startswith("the bag's index is broken"):
            raise BrokenIndexError(f"{path}: {reason}", _index_reason(exc)) from exc
        raise BagError(f"{path}: {reason}") from exc
    if reader.is2:
        _complete_types(reader)
    return reader


_OLD_HEADER = "MSG: roslib/Header\n"


class _Ros1Reader(Reader1):
    """rosbags' ROS1 reader for bags of any age. The definitions of bags recorded before ROS
    Diamondback name `Header` and embed it as roslib/Header: the std_msgs/Header a bare `Header`
    means today is added beside it (the same fields, so the same md5). With `reindex`, each
    chunk's message index is rebuilt from the chunk's own records, as `rosbag reindex` does,
    for a bag whose index data records are inconsistent (rosbags refuses those)."""

    def __init__(self, path: Path, *, reindex: bool = False) -> None:
        super().__init__(path)
        self.reindex = reindex
        self.indexed_chunks: set[int] = set()

    def open(self) -> None:
        super().open()
        self.connections = [_with_std_header(c) for c in self.connections]

    def read_index_data(self, pos: int, indexes: dict[int, list[IndexData]]) -> None:
        if not self.reindex:
            super().read_index_data(pos, indexes)
            return
        assert self.bio is not None
        Header.read(self.bio, RecordType.IDXDATA)
        self.bio.seek(read_uint32(self.bio), os.SEEK_CUR)  # the record's data, whatever it says
        if pos in self.indexed_chunks:
            return  # one index record per connection follows a chunk: index the chunk once
        self.indexed_chunks.add(pos)
        resume = self.bio.tell()
        chunk = self.chunks[pos]
        self.bio.seek(chunk.datapos)
        data = io.BytesIO(chunk.decompressor(read_bytes(self.bio, chunk.datasize)))
        self.bio.seek(resume)
        size = len(data.getbuffer())
        while data.tell() < size:
            offset = data.tell()
            header = Header.read(data)
            length = read_uint32(data)
            if header.get_uint8("op") == RecordType.MSGDATA:
                entry = IndexData(header.get_time("time"), pos, offset)
                indexes[header.get_uint32("conn")].append(entry)
            data.seek(length, os.SEEK_CUR)


def _with_std_header(conn: Any) -> Any:
    text = conn.msgdef.data
    if _OLD_HEADER not in text or "\nMSG: std_msgs/Header\n" in text:
        return conn
    body = text.split(_OLD_HEADER, 1)[1].split("=" * 80, 1)[0]
    extra = f"{'=' * 80}\nMSG: std_msgs/Header\n{body}"
    return conn._replace(msgdef=type(conn.msgdef)(conn.msgdef.format, f"{text.rstrip()}\n{extra}"))


def _open_failure(path: Path, exc: BaseException) -> str:
    """What is wrong with a bag rosbags cannot open, and what to do about it."""
    if path.suffix != ".bag":
        return f"not a readable bag ({_reason(exc)})"
    with path.open("rb") as f:
        magic = f.readline(64)
    if not magic.startswith(b"#ROSBAG V"):
        return "not a ROS1 bag (a ROS1 bag starts with '#ROSBAG V2.0')"
    version = magic[len(b"#ROSBAG V") :].strip().decode(errors="replace")
    if version != "2.0":
        return (
            f"a ROS1 bag of format V{version}; occugrid reads format V2.0 (ROS C Turtle and "
            "later): play it in ROS1 and record it again with `rosbag record`"
        )
    reason = _index_reason(exc)
    if "encryption" in reason:
        return f"an encrypted ROS1 bag ({reason}); decrypt it with `rosbag decrypt` first"
    return (
        f"the bag's index is broken ({reason}); repair it with `rosbag reindex {path}` (ROS1; "
        "it keeps the original as .orig.bag), then run again"
    )


def _index_reason(exc: BaseException) -> str:
    # rosbags asserts on index records whose sizes do not add up, without a message
    return "its index records are inconsistent" if isinstance(exc, AssertionError) else _reason(exc)


def _complete_types(reader: AnyReader) -> None:
    """Give a ROS2 reader the Humble definitions of the types its bag does not define (a
    sqlite3 bag whose metadata has no message_definitions for some topics)."""
    if all(c.msgtype in reader.typestore.fielddefs for c in reader.connections):
        return
    known = reader.typestore.fielddefs
    with suppress(Exception):  # a Humble definition clashing with the bag's: keep the bag's
        reader.typestore.register({t: d for t, d in ROS2_STORE.fielddefs.items() if t not in known})


def _reason(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0][:200]


def delivered_type(msgtype: str) -> str:
    """The type a bag's `msgtype` is delivered as (an old name mapped to today's)."""
    return ALIASES.get(msgtype, msgtype)


def readable(msgtype: str) -> bool:
    """Whether occugrid has message classes for `msgtype` (a bag's type name), so a run can
    be given its messages; other types (a robot's own) are skipped."""
    try:
        msg_class(delivered_type(msgtype))
    except MessageError:
        return False
    return True


def topics(path: str | Path) -> dict[str, str]:
    """The topics of a bag and the message types (`pkg/msg/Name`) they are delivered as."""
    path = Path(path)
    reader = _open(path)
    try:
        return _present(reader)
    finally:
        reader.close()


def message_counts(path: str | Path) -> dict[str, int]:
    """How many messages each topic of a bag holds (from its index or metadata)."""
    reader = _open(Path(path))
    try:
        return {name: info.msgcount for name, info in reader.topics.items()}
    finally:
        reader.close()


def recorded_types(path: str | Path) -> dict[str, str]:
    """The topics of a bag and their types as recorded (old names kept)."""
    reader = _open(Path(path))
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


def record_times(path: str | Path) -> dict[str, np.ndarray]:
    """Each topic's recording times (int64 ns, in order), read without decoding a message."""
    path = Path(path)
    reader = _open(path)
    try:
        times: dict[str, list[int]] = {name: [] for name in reader.topics}
        for conn, timestamp, _ in reader.messages():
            times[conn.topic].append(timestamp)
    except Exception as exc:  # rosbags raises many kinds on a damaged bag
        raise BagError(f"{path}: the bag is corrupt or truncated ({_reason(exc)})") from exc
    finally:
        reader.close()
    return {name: np.sort(np.array(t, dtype=np.int64)) for name, t in times.items()}


def broken_index(path: str | Path) -> str | None:
    """None for a bag whose index is sound; for a ROS1 bag whose index is broken and is read
    with it rebuilt (as every read here does), the one line that says so: what is broken, how
    many chunks and messages the rebuilt index holds, and how to repair the file itself."""
    path = Path(path)
    try:
        _open(path, strict=True).close()
    except BrokenIndexError as exc:
        reason = exc.reason
    else:
        return None
    reader = _open(path)
    try:
        (rebuilt,) = reader.readers
        chunks, messages = len(rebuilt.indexed_chunks), sum(c.msgcount for c in reader.connections)
    finally:
        reader.close()
    return (
        f"the bag's index is broken ({reason}): read with the index rebuilt from its {chunks} "
        f"chunks ({messages} messages), as `rosbag reindex` does; the file is unchanged "
        f"(`rosbag reindex {path}` repairs it)"
    )


def check_topics(path: str | Path, required: Mapping[str, str]) -> None:
    """Raise a `BagError` unless the bag has each required topic with the given type."""
    path = Path(path)
    reader = _open(path)
    try:
        _check_required(path, reader, required)
    finally:
        reader.close()


def _present(reader: AnyReader) -> dict[str, str]:
    return {name: delivered_type(info.msgtype or "") for name, info in reader.topics.items()}


def _check_required(path: Path, reader: AnyReader, required: Mapping[str, str]) -> None:
    present = _present(reader)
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
    convert: Callable[[Any, str], Any] = from_rosbags,
) -> Iterator[BagMessage]:
    """The bag's messages (optionally only some topics), as occugrid messages in time order.

    With `required` ({topic: type}), a `BagError` is raised before the first message unless the
    bag has each of those topics with that type. `convert(obj, msgtype)` makes the message of a
    rosbags object (default: the rospy-style classes; `occugrid.msgs_ros2.from_rosbags` for
    rclpy code).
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
                msgtype = delivered_type(conn.msgtype)
                yield BagMessage(conn.topic, timestamp, msgtype, convert(obj, msgtype))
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
