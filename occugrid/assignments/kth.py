"""The DD2410 "Mapping" lab: load a `mapping.py`, replay a bag through it as the course's node did.

For each `/scan` paired with the nearest `/odom` (none within 0.01 s: skipped), the node calls
`update_map(grid_map, pose, scan)` and keeps the map and the update it returns. At the end it
inflates a copy of the final map with `inflate_map`, once: the course inflated a copy after every
scan with update data, which gives the same final inflated map at a fraction of the time.

A `KthSetup` runs the same node on a map of one's own: another map geometry, other topics, and
optionally the laser's mounting from TF (the pose handed to `update_map` is then the laser's,
the odometry pose composed with the robot-to-laser transform; the course hands the odometry pose).

This module runs the solution in the current process; it never grades.
"""

from __future__ import annotations

import copy
import hashlib
import importlib.util
import json
import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType, ModuleType
from typing import Any, Protocol

import numpy as np

from occugrid import bags, numpy_compat
from occugrid.errors import BagError, OccugridError, SubmissionError
from occugrid.grid import KTH_CELLS, KTH_GEOMETRY, KTH_RADIUS, GridMap, observing_writes
from occugrid.msgs import Point, Pose, PoseStamped, Quaternion
from occugrid.recording import ReplayReport, screen_records
from occugrid.replay import nearest_within, progress, stamp_ns
from occugrid.ros import SITE_DIR
from occugrid.ros.tfbuffer import Transform as RigidTransform
from occugrid.ros.tfbuffer import TransformBuffer, TransformException

SCAN_TOPIC = "/scan"
ODOM_TOPIC = "/odom"
REQUIRED_TOPICS = {SCAN_TOPIC: "sensor_msgs/msg/LaserScan", ODOM_TOPIC: "nav_msgs/msg/Odometry"}
PAIRING_TOLERANCE_NS = 10_000_000  # 0.01 s, as the course's exported data shows
MAX_CELLS = 10_000 * 10_000  # a map larger than this is a typo, not a building
_TF_TOPICS = {"/tf": False, "/tf_static": True}  # topic: static
UPDATE_FIELDS = frozenset({"header", "x", "y", "width", "height", "data"})
NAMES_KEPT = 10  # of the attributes an update sets beyond its fields


@dataclass(frozen=True)
class KthSetup:
    """What the course's runner maps into and listens to: the map's geometry (`GridMap`'s keyword
    arguments), the scan and odometry topics, and the laser frame whose mounting on the robot
    comes from TF (None: the odometry pose stands for the laser's, as in the course)."""

    geometry: Mapping[str, Any] = field(default_factory=lambda: KTH_GEOMETRY)
    scan_topic: str = SCAN_TOPIC
    odom_topic: str = ODOM_TOPIC
    laser_frame: str | None = None

    def __post_init__(self) -> None:
        g = MappingProxyType(dict(self.geometry))
        object.__setattr__(self, "geometry", g)  # frozen: a copy nobody else can change
        if set(g) != set(KTH_GEOMETRY):
            msg = f"a map geometry has the fields {sorted(KTH_GEOMETRY)}, got {sorted(g)}"
            raise OccugridError(msg)
        if not (math.isfinite(g["resolution"]) and g["resolution"] > 0):
            msg = f"the map resolution must be a positive number of metres, got {g['resolution']}"
            raise OccugridError(msg)
        width, height = g["width"], g["height"]
        if not (width >= 1 and height >= 1 and width * height <= MAX_CELLS):
            msg = f"the map must have 1 to {MAX_CELLS} cells, got {width} x {height}"
            raise OccugridError(msg)
        if not all(math.isfinite(g[k]) for k in ("map_origin_x", "map_origin_y")):
            msg = "the map origin must be finite"
            raise OccugridError(msg)
        for name, topic in (("scan", self.scan_topic), ("odometry", self.odom_topic)):
            if not topic.startswith("/") or topic == "/":
                msg = f"the {name} topic must be a name starting with '/', got {topic!r}"
                raise OccugridError(msg)
        if self.scan_topic == self.odom_topic:
            msg = f"the scan and odometry topics are both {self.scan_topic}"
            raise OccugridError(msg)
        if self.laser_frame is not None and not self.laser_frame.strip("/"):
            msg = "the laser frame must be a frame name"
            raise OccugridError(msg)

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the map's array."""
        return int(self.geometry["height"]), int(self.geometry["width"])

    @property
    def required_topics(self) -> dict[str, str]:
        return {
            self.scan_topic: REQUIRED_TOPICS[SCAN_TOPIC],
            self.odom_topic: REQUIRED_TOPICS[ODOM_TOPIC],
        }

    def to_json(self) -> str:
        """The setup as JSON (how the grader hands it to the sandboxed run)."""
        return json.dumps(
            {
                "geometry": dict(self.geometry),
                "scan_topic": self.scan_topic,
                "odom_topic": self.odom_topic,
                "laser_frame": self.laser_frame,
            },
            sort_keys=True,
        )

    @staticmethod
    def from_json(text: str) -> KthSetup:
        data = json.loads(text)
        return KthSetup(
            geometry=data["geometry"],
            scan_topic=data["scan_topic"],
            odom_topic=data["odom_topic"],
            laser_frame=data["laser_frame"],
        )


COURSE = KthSetup()
"""The course's own setup: its map, /scan and /odom, the odometry pose as the laser's."""


@dataclass(frozen=True)
class DataForm:
    """How an update's data came when it was not flat: a 2-D list or array of `rows` x `cols`
    (the runner hands the grader its values flattened row by row, as numpy reads them)."""

    scan_index: int
    kind: str  # "list", "numpy array", or the Python type's name
    rows: int
    cols: int


@dataclass
class Update:
    """One scan's OccupancyGridUpdate as the solution returned it (data empty at E level)."""

    scan_index: int
    x: int
    y: int
    width: int
    height: int
    data: np.ndarray
    # attributes the solution set on the update beyond its fields (the course's class takes
    # any, so `update.w = 3` runs and leaves width 0), and the form of a data that was not flat
    extra_attributes: tuple[str, ...] = ()
    data_form: DataForm | None = None


@dataclass
class KthRun:
    """What one replay produced: the final map, its inflation, every update, and the timings."""

    grid: np.ndarray
    inflated: np.ndarray | None
    updates: list[Update] = field(default_factory=list)
    stamps: list[int] = field(default_factory=list)  # header stamp (ns) of each replayed scan
    scans: int = 0
    skipped_scans: int = 0
    callback_seconds: float = 0.0
    callback_cpu_seconds: float = 0.0  # the CPU time of the same (steadier on a busy machine)
    replay_seconds: float = 0.0
    replay: ReplayReport = field(default_factory=ReplayReport)  # malformed scans, no-returns

    @property
    def inflation_changed_map(self) -> bool:
        return self.inflated is not None and not np.array_equal(self.inflated, self.grid)

    def stats(self) -> dict[str, Any]:
        return {
            "scans": self.scans,
            "skipped_scans": self.skipped_scans,
            "replay": self.replay.to_dict(),
            "updates_with_data": sum(1 for u in self.updates if u.data.size),
            "update_attributes": sorted({a for u in self.updates for a in u.extra_attributes})[
                :NAMES_KEPT
            ],
            "update_data_form": next(
                (vars(u.data_form) for u in self.updates if u.data_form is not None), None
            ),
            "callback_seconds": round(self.callback_seconds, 6),
            "callback_cpu_seconds": round(self.callback_cpu_seconds, 6),
            "replay_seconds": round(self.replay_seconds, 6),
        }


class ScanRecorder(Protocol):
    """Sees every write of the solution's update_map and the map after each scan."""

    def on_write(self, grid_map: GridMap, x: Any, y: Any, value: Any) -> None: ...

    def after_scan(self, index: int, grid_map: GridMap) -> None: ...


def load_solution(path: str | Path) -> ModuleType:
    """Import a course-style `mapping.py` with the course's modules (`local.*`, `grid_map`)
    importable for it."""
    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such solution file (give the student's mapping.py)"
        raise SubmissionError(msg)
    for entry in (str(path.resolve().parent), str(SITE_DIR)):
        if entry not in sys.path:
            sys.path.insert(0, entry)
    digest = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:12]
    spec = importlib.util.spec_from_file_location(f"occugrid_solution_{digest}", path)
    if spec is None or spec.loader is None:
        msg = f"{path}: cannot be imported as a Python module"
        raise SubmissionError(msg)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        msg = f"{path}:{exc.lineno}: syntax error: {exc.msg}"
        raise SubmissionError(msg) from exc
    except ImportError as exc:
        note = numpy_compat.explain(exc)
        msg = f"{path}: import failed: {exc}" + (f" ({note})" if note else "")
        raise SubmissionError(msg) from exc
    return module


def make_mapping(module: ModuleType, class_name: str = "Mapping") -> Any:
    """The solution's Mapping object, built with the course's cell values and radius."""
    cls = getattr(module, class_name, None)
    if cls is None:
        msg = f"{module.__file__}: no class {class_name} (the course's file defines class Mapping)"
        raise SubmissionError(msg)
    return cls(
        unknown_space=KTH_CELLS.unknown,
        free_space=KTH_CELLS.free,
        c_space=KTH_CELLS.c_space,
        occupied_space=KTH_CELLS.occupied,
        radius=KTH_RADIUS,
    )


def new_map(setup: KthSetup = COURSE) -> GridMap:
    """An all-unknown map of the setup's geometry (the course's by default)."""
    return GridMap(**setup.geometry)


def read_pairs(bag: str | Path, setup: KthSetup = COURSE) -> tuple[list[tuple[Any, Any]], int]:
    """The bag's scans paired with the nearest odometry message, in time order, and how many
    scans were skipped for having no odometry within 0.01 s."""
    pairs, skipped, _ = read_pairs_report(bag, setup)
    return pairs, skipped


def read_pairs_report(
    bag: str | Path, setup: KthSetup = COURSE
) -> tuple[list[tuple[Any, Any]], int, ReplayReport]:
    """`read_pairs`, without the malformed scans (ranges that do not match their angles), and
    the report of the replay: those scans, the scans' no-returns and a broken index read round."""
    required = setup.required_topics
    records, report = screen_records(
        list(bags.read_messages(bag, required, required=required)), [setup.scan_topic]
    )
    report.broken_index = bags.broken_index(bag)
    scans, odoms = [], []
    for record in records:
        (scans if record.topic == setup.scan_topic else odoms).append(record.msg)
    pairs = pair_scans(scans, odoms)
    return pairs, len(scans) - len(pairs), report


def pair_scans(scans: list[Any], odoms: list[Any]) -> list[tuple[Any, Any]]:
    """Each scan with the odometry message nearest in header stamp, in the scans' order; a scan
    with none within 0.01 s is left out."""
    odoms = sorted(odoms, key=stamp_ns)
    nearest = nearest_within(
        np.array([stamp_ns(o) for o in odoms], dtype=np.int64),
        np.array([stamp_ns(s) for s in scans], dtype=np.int64),
        PAIRING_TOLERANCE_NS,
    )
    return [(scan, odoms[i]) for scan, i in zip(scans, nearest, strict=True) if i >= 0]


def laser_mounting(bag: str | Path, base_frame: str, laser_frame: str) -> RigidTransform:
    """base_frame_T_laser_frame from the bag's /tf_static and /tf (the latest, as the mounting
    is fixed); a `BagError` naming both frames when the bag does not connect them."""
    buffer = TransformBuffer(cache_time_ns=2**62)
    for record in bags.read_messages(bag, _TF_TOPICS):
        for t in record.msg.transforms:
            tr, q = t.transform.translation, t.transform.rotation
            buffer.set_transform(
                t.header.frame_id,
                t.child_frame_id,
                stamp_ns(t),
                (tr.x, tr.y, tr.z),
                (q.x, q.y, q.z, q.w),
                static=_TF_TOPICS[record.topic],
            )
    base, laser = base_frame.lstrip("/"), laser_frame.lstrip("/")
    try:
        return buffer.lookup(base, laser)
    except TransformException as exc:
        frames = ", ".join(buffer.frames()) or "none"
        msg = (
            f"{bag}: no transform from the odometry's frame {base} to the laser frame {laser} "
            f"on /tf or /tf_static ({exc}); the frames there: {frames}"
        )
        raise BagError(msg) from exc


def laser_pose(odom: Any, mounting: RigidTransform | None) -> PoseStamped:
    """The pose `update_map` gets: the odometry pose (the course), or with a mounting the
    laser's pose, odom_T_base composed with base_T_laser."""
    if mounting is None:
        return PoseStamped(header=odom.header, pose=odom.pose.pose)
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    base = RigidTransform(np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w]))
    laser = base * mounting
    (x, y, z), (qx, qy, qz, qw) = laser.translation.tolist(), laser.rotation.tolist()
    pose = Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))
    return PoseStamped(header=odom.header, pose=pose)


def run_kth(
    bag: str | Path,
    solution: str | Path,
    class_name: str = "Mapping",
    recorder: ScanRecorder | None = None,
    *,
    setup: KthSetup = COURSE,
    milestone: Callable[[str], None] | None = None,
) -> KthRun:
    """Replay `bag` through the solution's `update_map`, then `inflate_map` the final map.

    A `recorder` sees the writes of each `update_map` call and the map after it; `setup` says
    which map, topics and laser mounting (the course's by default). `milestone` is told
    "started" once the solution is imported and its Mapping built, and "first callback" once its
    first call (update_map, or inflate_map on a bag without scans) returned."""
    started = time.perf_counter()
    reached = milestone or (lambda name: None)
    pairs, skipped, report = read_pairs_report(bag, setup)
    mounting = None
    if setup.laser_frame is not None and pairs:
        mounting = laser_mounting(bag, pairs[0][1].child_frame_id, setup.laser_frame)
    mapping = make_mapping(load_solution(solution), class_name)
    reached("started")
    grid_map = new_map(setup)
    run = KthRun(
        grid=np.empty(0), inflated=None, scans=len(pairs), skipped_scans=skipped, replay=report
    )
    in_callbacks = 0.0
    cpu0 = time.process_time()
    for index, (scan, odom) in enumerate(progress(pairs, len(pairs), Path(bag).name)):
        pose = laser_pose(odom, mounting)
        run.stamps.append(stamp_ns(scan))
        t0 = time.perf_counter()
        if recorder is None:
            result = mapping.update_map(grid_map, pose, scan)
        else:
            with observing_writes(recorder.on_write):
                result = mapping.update_map(grid_map, pose, scan)
        in_callbacks += time.perf_counter() - t0
        if index == 0:
            reached("first callback")
        grid_map, update = _check_update_result(result, index)
        run.updates.append(_record_update(update, index))
        if recorder is not None:
            recorder.after_scan(index, grid_map)
    run.grid = _map_array(grid_map, "update_map")
    t0 = time.perf_counter()
    inflated = mapping.inflate_map(copy.deepcopy(grid_map))
    in_callbacks += time.perf_counter() - t0
    if not pairs:
        reached("first callback")
    run.inflated = _map_array(inflated, "inflate_map")
    run.callback_seconds = in_callbacks
    # the replay loop's own work is small beside the callbacks: all of it is counted
    run.callback_cpu_seconds = time.process_time() - cpu0
    run.replay_seconds = time.perf_counter() - started
    return run


def _check_update_result(result: Any, index: int) -> tuple[GridMap, Any]:
    if not (isinstance(result, tuple) and len(result) == 2):
        msg = (
            f"update_map must return (grid_map, update); on scan {index} it returned "
            f"{type(result).__name__}"
        )
        raise SubmissionError(msg)
    grid_map, update = result
    if not isinstance(grid_map, GridMap):
        msg = f"update_map returned a {type(grid_map).__name__} as the map on scan {index}"
        raise SubmissionError(msg)
    return grid_map, update


def _record_update(update: Any, index: int) -> Update:
    try:
        fields = [int(update.x), int(update.y), int(update.width), int(update.height)]
        data = np.asarray(update.data)
    except (AttributeError, TypeError, ValueError) as exc:
        msg = f"update_map's update on scan {index} is not an OccupancyGridUpdate ({exc})"
        raise SubmissionError(msg) from exc
    extra = tuple(sorted(str(a)[:40] for a in set(getattr(update, "__dict__", {})) - UPDATE_FIELDS))
    form = None
    if data.ndim == 2 and data.size:  # a 2-D list or array: the grader says so
        kind = {list: "list", np.ndarray: "numpy array"}.get(type(update.data))
        form = DataForm(index, kind or type(update.data).__name__, *data.shape)
        data = data.reshape(-1)
    if data.size == 0:
        return Update(index, *fields, data=np.zeros(0, dtype=np.int8), extra_attributes=extra)
    if data.dtype.kind not in "iu" or data.ndim != 1 or data.min() < -128 or data.max() > 127:
        msg = (
            f"update_map's update on scan {index}: data must be a flat sequence of int8 cell "
            f"values, got {data.dtype} of shape {data.shape}"
        )
        raise SubmissionError(msg)
    return Update(index, *fields, data=data.astype(np.int8), extra_attributes=extra, data_form=form)


def _map_array(grid_map: Any, where: str) -> np.ndarray:
    if not isinstance(grid_map, GridMap):
        msg = f"{where} must return a GridMap, got {type(grid_map).__name__}"
        raise SubmissionError(msg)
    return grid_map.to_numpy()
