"""Small bags that reproduce what real robots record: a laser mounted anywhere, odometry on /odom
and /tf, custom message types, and edits of each oddity the kit must take (see test_recordings)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from occugrid.msgs import ROS1_STORE, ROS2_STORE, LaserScan, TFMessage, Time, to_rosbags
from occugrid.sim.messages import odometry, transform
from tests.berkeley_bags import f32, room_ranges

REAL_DATA = Path(
    os.environ.get("OCCUGRID_REAL_DATA", Path(__file__).resolve().parents[2] / "shared/data/real")
)
"""The real recordings (../shared/data/real beside the project; OCCUGRID_REAL_DATA elsewhere)."""

SEC = 1_000_000_000
EPOCH = 1_700_000_000 * SEC
Record = tuple[str, int, Any]

NEATO_ACCEL = "neato_node/msg/Accel"
NEATO_ACCEL_MSG = "Header header\nfloat32 accelXInG\nfloat32 accelYInG\nfloat32 accelZInG\n"
OLD_TF = "tf/msg/tfMessage"  # /tf as bags recorded before ROS Hydro carry it


def sensor_path(k: int, steps: int) -> tuple[float, float, float]:
    """The laser's pose (x, y, yaw) in odom at odometry step k of `steps`: a slow arc."""
    s = k / steps
    return (-1.0 + 1.6 * s, -0.5 + 1.2 * s * s, 0.3 + 2.5 * s)


def base_pose(sensor: tuple[float, float, float], mount: Sequence[float]) -> tuple[float, ...]:
    """The base's pose that puts a laser mounted at `mount` (x, y, yaw on the base) at `sensor`."""
    x, y, yaw = sensor
    mx, my, myaw = mount
    base_yaw = yaw - myaw
    c, s = math.cos(base_yaw), math.sin(base_yaw)
    return (x - (c * mx - s * my), y - (s * mx + c * my), base_yaw)


def laser_scan(
    stamp_ns: int,
    sensor: tuple[float, float, float],
    *,
    beams: int = 360,
    angle_min: float = 0.0,
    angle_increment: float = 2 * math.pi / 360,
    frame: str = "base_scan",
) -> LaserScan:
    """An LDS-01-like scan of the room from `sensor` (no return: 0.0), float32 fields."""
    msg = LaserScan()
    msg.header.stamp = Time(0, stamp_ns)
    msg.header.frame_id = frame
    msg.angle_min = f32(angle_min)
    msg.angle_increment = f32(angle_increment)
    msg.angle_max = f32(angle_min + angle_increment * (beams - 1))
    msg.range_min, msg.range_max, msg.scan_time = f32(0.12), f32(3.5), f32(0.2)
    ranges = room_ranges(*sensor, beams=beams, angle_min=msg.angle_min, step=msg.angle_increment)
    msg.ranges = [f32(r) for r in ranges]
    return msg


def drive(
    *,
    mount: Sequence[float] = (-0.032, 0.0, 0.0),
    steps: int = 60,
    start_ns: int = EPOCH,
    stamp_offset_ns: int = 0,
    scan: Callable[..., LaserScan] = laser_scan,
) -> list[Record]:
    """A robot drives the arc: /tf_static (base_footprint -> base_link -> base_scan at `mount`),
    odom -> base_footprint on /tf and /odom at 30 Hz, a /scan every 6th step 1 ms after it
    (the last three steps after the last scan).
    Header stamps are the record times plus `stamp_offset_ns`."""
    off = stamp_offset_ns
    static = TFMessage(
        transforms=[
            transform(0, start_ns + off, "base_footprint", "base_link", translation=(0, 0, 0.01)),
            transform(0, start_ns + off, "base_link", "base_scan",
                      translation=(mount[0], mount[1], 0.17), yaw=mount[2]),
        ]
    )  # fmt: skip
    records: list[Record] = [("/tf_static", start_ns, static)]
    period = SEC // 30
    for i in range(steps):
        t = start_ns + (i + 1) * period
        sensor = sensor_path(i, steps)
        pose = base_pose(sensor, mount)
        odom = transform(i, t + off, "odom", "base_footprint", translation=(*pose[:2], 0.0),
                         yaw=pose[2])  # fmt: skip
        records.append(("/tf", t, TFMessage(transforms=[odom])))
        records.append(("/odom", t, odometry(i, t + off, pose, (0.1, 0.1))))
        if i % 6 == 2:
            records.append(("/scan", t + SEC // 1000, scan(t + off + SEC // 1000, sensor)))
    return records


def _store(header: str = "std_msgs/Header") -> Any:
    store = get_typestore(Stores.EMPTY)
    old = header != "std_msgs/Header"
    scan_type = "sensor_msgs/msg/LaserScan"
    store.register({t: d for t, d in ROS1_STORE.fielddefs.items() if not (old and t == scan_type)})
    store.register(get_types_from_msg(NEATO_ACCEL_MSG, NEATO_ACCEL))
    store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms\n", OLD_TF))
    if old:
        # a LaserScan as ROS Box Turtle defined it: the same fields, its header of another name
        store.register(get_types_from_msg(HEADER_MSG, "roslib/msg/Header"))
        scan = ROS1_STORE.generate_msgdef(scan_type)[0].split("=" * 80)[0]
        scan = scan.replace("std_msgs/Header header", f"{header} header", 1)
        store.register(get_types_from_msg(scan, scan_type))
    return store


HEADER_MSG = "uint32 seq\ntime stamp\nstring frame_id\n"
STORE = _store()
"""The Noetic types, a Neato's own type and the pre-Hydro tf/tfMessage."""
OLD_STORE = _store("roslib/Header")
"""The same with LaserScan's header a roslib/Header, as bags of 2010 carry it."""


def write_ros1(path: Path, records: list[Record], store: Any = STORE) -> Path:
    """Write `records` as a ROS1 bag with `store`'s definitions; a message given as a (type,
    rosbags object) pair is written as that type (a robot's own, or an old name), the others as
    occugrid converts them."""
    with Writer(path) as writer:
        conns: dict[str, Any] = {}
        for topic, stamp, message in records:
            msgtype, obj = message if isinstance(message, tuple) else (
                message.__msgtype__, to_rosbags(message, store)
            )  # fmt: skip
            if topic not in conns:
                latching = 1 if topic == "/tf_static" else None
                conns[topic] = writer.add_connection(
                    topic, msgtype, typestore=store, latching=latching
                )
            writer.write(conns[topic], stamp, store.serialize_ros1(obj, msgtype))
    return path


def _store2() -> Any:
    store = get_typestore(Stores.EMPTY)
    store.register(ROS2_STORE.fielddefs)
    store.register(get_types_from_msg(NEATO_ACCEL_MSG.replace("Header", "std_msgs/Header"),
                                      NEATO_ACCEL))  # fmt: skip
    return store


STORE2 = _store2()


def write_ros2(path: Path, records: list[Record], storage: str = "sqlite3") -> Path:
    """Write `records` as a ROS2 bag (sqlite3 or mcap, definitions embedded); a Neato reading
    (`neato_accel`'s pair) is written as its own type."""
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    with Writer2(path, version=9, storage_plugin=plugin) as writer:
        conns: dict[str, Any] = {}
        for topic, stamp, message in records:
            if isinstance(message, tuple):
                msgtype = message[0]
                fields = {
                    n: getattr(message[1], n) for n in ("accelXInG", "accelYInG", "accelZInG")
                }
                h = message[1].header
                obj = STORE2.types[msgtype](
                    header=STORE2.types["std_msgs/msg/Header"](stamp=h.stamp, frame_id=h.frame_id),
                    **fields,
                )
            else:
                msgtype, obj = message.__msgtype__, to_rosbags(message, STORE2)
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=STORE2)
            writer.write(conns[topic], stamp, STORE2.serialize_cdr(obj, msgtype))
    return path


def neato_accel(stamp_ns: int) -> tuple[str, Any]:
    """A Neato's accelerometer reading, of its own message type."""
    t = STORE.types
    stamp = t["builtin_interfaces/msg/Time"](sec=stamp_ns // SEC, nanosec=stamp_ns % SEC)
    header = t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="base_link")
    return NEATO_ACCEL, t[NEATO_ACCEL](
        header=header, accelXInG=0.01, accelYInG=-0.02, accelZInG=1.0
    )


def with_old_tf_name(records: list[Record]) -> list[Record]:
    """The records with /tf and /tf_static as tf/tfMessage, as bags before ROS Hydro have them."""
    out: list[Record] = []
    for topic, stamp, msg in records:
        if topic in ("/tf", "/tf_static"):
            old = STORE.types[OLD_TF](transforms=to_rosbags(msg, STORE).transforms)
            out.append((topic, stamp, (OLD_TF, old)))
        else:
            out.append((topic, stamp, msg))
    return out


def counts(array: np.ndarray) -> tuple[int, int]:
    """(voxels more occupied than unknown, voxels more free) of a log-odds map."""
    return int((array > 0).sum()), int((array < 0).sum())


def with_broken_index(bag: Path, out: Path) -> Path:
    """A copy of the ROS1 `bag` at `out` whose first index data record claims one message more
    than its entries (rosbags refuses such a bag; `rosbag reindex` repairs it)."""
    data = bytearray(bag.read_bytes())
    at = data.index(b"count=", data.index(b"op=\x04")) + len(b"count=")
    data[at] += 1
    out.write_bytes(bytes(data))
    return out
