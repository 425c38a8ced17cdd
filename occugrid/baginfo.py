"""`occugrid info`: what a bag holds and whether each lab can run on it, with which arguments.

`describe(path)` reads a bag once (the LaserScan, Odometry and TF topics; other topics only from
the index) and returns a `BagInfo`: topics with types, counts and rates; the TF tree (each link
static or dynamic, its topic, first and last stamps) and its conflicts; each scan topic's geometry
and census of no-returns; each odometry topic's path; and a `LabVerdict` per lab (the frames that
connect, a Berkeley grid covering the path plus the laser's reach, whether the robot stays in the
DD2410 map). A CARMEN log is described as the bag `occugrid import carmen` would write of it
(the same conversion, `occugrid.carmen`), with what the log holds and the import command; the
labs' commands then name that bag. `scan_points` places the scan endpoints in the fixed frame
through TF, as the lab's node does, for the `--preview` picture.

It reads and describes; it never changes a bag and never runs a solution.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from occugrid import bags, carmen
from occugrid.assignments.kth import ODOM_TOPIC, SCAN_TOPIC, pair_scans
from occugrid.errors import BagError
from occugrid.grid import KTH_GEOMETRY
from occugrid.recording import SCAN_TYPE, TF_TOPICS, NoReturns, TfTree, feed_tf, scan_problem
from occugrid.replay import stamp_ns
from occugrid.ros.tfbuffer import TransformBuffer, TransformException, rotate

ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
BERKELEY_MAX_VOXELS = 200
KTH_MAX_CELLS = 2000 * 2000  # a map of your own the runner fills in seconds, not minutes
"""Voxels along the longer side of the grid `info` proposes: the lab's Visualize publishes one
cube per voxel after every scan, so a finer grid makes a run slow."""
_NICE_RESOLUTIONS = (0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0)


@dataclass
class TopicInfo:
    topic: str
    msgtype: str  # as recorded
    count: int
    rate_hz: float | None  # from the recording times; None with fewer than two messages
    read_as: str | None  # the type occugrid delivers it as, None when a run skips it


@dataclass
class ScanInfo:
    topic: str
    frame_id: str
    count: int
    beams: tuple[int, int]  # fewest and most ranges in a scan
    angle_min: float
    angle_max: float
    angle_increment: float
    span_degrees: float  # from the first beam to one step past the last
    first_last_overlap: bool  # the last beam points where the first does (a full turn)
    range_min: float
    range_max: float
    rate_hz: float | None  # from the header stamps
    malformed: int
    no_returns: dict[str, Any]


@dataclass
class OdomInfo:
    topic: str
    frame_id: str
    child_frame_id: str
    count: int
    path_length: float
    extent: tuple[float, float, float, float]  # x_min, x_max, y_min, y_max


@dataclass
class LabVerdict:
    """Whether a lab's runner can map the bag, why not, and the command that would."""

    lab: str
    can_run: bool
    notes: list[str] = field(default_factory=list)
    command: str = ""
    arguments: dict[str, str] = field(default_factory=dict)


@dataclass
class CarmenInfo:
    """What a CARMEN log holds beside the bag it becomes, and the command that makes the bag."""

    lines: dict[str, int]  # lines of the log by kind ("#": comments)
    conversion: list[str]  # what `import carmen` prints of it (Conversion.summary)
    notes: list[str]  # what the import notes (e.g. FLASER lines that repeat ROBOTLASER1's)
    backwards: int  # steps in which the raw stamps ran backwards, repaired
    import_command: str


@dataclass
class BagInfo:
    path: str
    start: float  # recording times, seconds
    end: float
    messages: int
    topics: list[TopicInfo]
    tf_links: list[dict[str, Any]]
    tf_conflicts: list[str]
    scans: list[ScanInfo]
    odometry: list[OdomInfo]
    labs: list[LabVerdict]
    broken_index: str | None = None  # `bags.broken_index`: a ROS1 bag read with it rebuilt
    carmen: CarmenInfo | None = None  # a CARMEN log, described as the bag it becomes

    @property
    def duration(self) -> float:
        return self.end - self.start

    def to_dict(self) -> dict[str, Any]:
        return asdict(self) | {"duration": round(self.duration, 6)}


def _rate(stamps: np.ndarray) -> float | None:
    if stamps.size < 2 or stamps[-1] == stamps[0]:
        return None
    return round((stamps.size - 1) / ((stamps[-1] - stamps[0]) / 1e9), 3)


def describe(path: str | Path) -> BagInfo:
    """Everything `occugrid info` reports about the bag (or CARMEN log) at `path`."""
    path = Path(path)
    if carmen.is_log(path):
        return _describe_log(path)
    present = bags.topics(path)
    recorded = bags.recorded_types(path)
    times = bags.record_times(path)
    wanted = [t for t, ty in present.items() if ty in (SCAN_TYPE, ODOM_TYPE, TF_TYPE)]
    records = list(bags.read_messages(path, wanted))
    info = _describe(path, present, recorded, times, records, bag=path)
    info.broken_index = bags.broken_index(path)
    return info


def _log_records(path: Path) -> tuple[carmen.CarmenLog, carmen.Conversion, list[bags.BagMessage]]:
    """A CARMEN log, its conversion and the records of the bag `import carmen` would write."""
    log = carmen.read_log(path)
    conversion = carmen.convert(log)
    records = [bags.BagMessage(topic, ns, msg.__msgtype__, msg)
               for topic, ns, msg in conversion.records]  # fmt: skip
    return log, conversion, records


def _describe_log(path: Path) -> BagInfo:
    log, conversion, records = _log_records(path)
    present = {r.topic: r.msgtype for r in records}
    times = {t: np.array([r.timestamp for r in records if r.topic == t]) for t in present}
    bag = carmen.bag_name(path)
    info = _describe(path, present, present, times, records, bag=Path(bag))
    kinds = Counter(laser.kind for laser in log.lasers)
    lines = dict(kinds) | {"ODOM": log.odom_lines, "PARAM": len(log.params)}
    lines |= {"#": log.comments} | dict(log.skipped)
    info.carmen = CarmenInfo(
        lines={k: n for k, n in lines.items() if n},
        conversion=conversion.summary(path),
        notes=conversion.notes,
        backwards=conversion.backwards,
        import_command=f"occugrid import carmen {path} --out {bag}",
    )
    return info


def _describe(
    path: Path,
    present: dict[str, str],
    recorded: dict[str, str],
    times: dict[str, np.ndarray],
    records: list[Any],
    *,
    bag: Path,
) -> BagInfo:
    """The report of a recording's topics (delivered and recorded types), their recording
    times and the records of its scan, odometry and TF topics; the labs' commands name `bag`."""
    topics = [
        TopicInfo(t, recorded[t], int(times[t].size), _rate(times[t]),
                  present[t] if bags.readable(present[t]) else None)
        for t in sorted(present)
    ]  # fmt: skip
    all_times = np.concatenate([v for v in times.values()]) if times else np.zeros(0)
    tree = TfTree.of(records)
    scans = [_scan_info(t, [r.msg for r in records if r.topic == t])
             for t in present if present[t] == SCAN_TYPE]  # fmt: skip
    odoms = [_odom_info(t, [r.msg for r in records if r.topic == t])
             for t in present if present[t] == ODOM_TYPE]  # fmt: skip
    info = BagInfo(
        path=str(path),
        start=float(all_times.min()) / 1e9 if all_times.size else 0.0,
        end=float(all_times.max()) / 1e9 if all_times.size else 0.0,
        messages=int(all_times.size),
        topics=topics,
        tf_links=[asdict(k) | {"static": k.static} for k in tree.links],
        tf_conflicts=tree.conflicts(),
        scans=[s for s in scans if s is not None],
        odometry=[o for o in odoms if o is not None],
        labs=[],
    )
    info.labs = [_kth_verdict(bag, info, records), _berkeley_verdict(bag, info, records, tree)]
    return info


def _scan_info(topic: str, msgs: list[Any]) -> ScanInfo | None:
    good = [m for m in msgs if scan_problem(m) is None]
    if not good:
        return None
    first = good[0]
    census = NoReturns.of_scans(good)
    n = len(first.ranges)
    step = float(first.angle_increment)
    span = abs(step) * n
    return ScanInfo(
        topic=topic,
        frame_id=first.header.frame_id,
        count=len(msgs),
        beams=(min(len(m.ranges) for m in good), max(len(m.ranges) for m in good)),
        angle_min=round(float(first.angle_min), 6),
        angle_max=round(float(first.angle_max), 6),
        angle_increment=round(step, 8),
        span_degrees=round(math.degrees(span), 3),
        first_last_overlap=span > 2 * math.pi + abs(step) / 2,
        range_min=round(float(first.range_min), 4),
        range_max=round(float(first.range_max), 4),
        rate_hz=_rate(np.array(sorted(stamp_ns(m) for m in msgs), dtype=np.int64)),
        malformed=len(msgs) - len(good),
        no_returns=census.to_dict(),
    )


def _xy(msgs: list[Any]) -> np.ndarray:
    return np.array([(m.pose.pose.position.x, m.pose.pose.position.y) for m in msgs]).reshape(-1, 2)


def _extent(xy: np.ndarray) -> tuple[float, float, float, float]:
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    return (round(lo[0], 3), round(hi[0], 3), round(lo[1], 3), round(hi[1], 3))


def _odom_info(topic: str, msgs: list[Any]) -> OdomInfo | None:
    if not msgs:
        return None
    msgs = sorted(msgs, key=stamp_ns)
    xy = _xy(msgs)
    return OdomInfo(
        topic=topic,
        frame_id=msgs[0].header.frame_id,
        child_frame_id=msgs[0].child_frame_id,
        count=len(msgs),
        path_length=round(float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum()), 3),
        extent=_extent(xy),
    )


# -- the labs -------------------------------------------------------------------------------------


def _pairs(records: list[Any]) -> tuple[list[Any], list[tuple[Any, Any]]]:
    """The sound /scan messages and their pairs with /odom, as the DD2410 runner makes them."""
    scans = [r.msg for r in records if r.topic == SCAN_TOPIC and scan_problem(r.msg) is None]
    return scans, pair_scans(scans, [r.msg for r in records if r.topic == ODOM_TOPIC])


def _kth_verdict(path: Path, info: BagInfo, records: list[Any]) -> LabVerdict:
    """The course's runner: /scan with the /odom nearest in stamp (within 0.01 s), the odometry
    pose as the laser's, in the course's 7.5 m map centred on the odometry origin."""
    verdict = LabVerdict("kth", can_run=False)
    types = {t.topic: t.read_as for t in info.topics}
    for topic, msgtype in (("/scan", SCAN_TYPE), ("/odom", ODOM_TYPE)):
        if types.get(topic) != msgtype:
            have = f"it carries {types[topic]}" if topic in types else "the bag has none"
            verdict.notes.append(f"needs {topic} ({msgtype}); {have}")
    if verdict.notes:
        return verdict
    scans, pairs = _pairs(records)
    paired = len(pairs)
    verdict.notes.append(f"{paired} of {len(scans)} scans have /odom within 0.01 s")
    res = float(KTH_GEOMETRY["resolution"])
    x0, y0 = float(KTH_GEOMETRY["map_origin_x"]), float(KTH_GEOMETRY["map_origin_y"])
    x1, y1 = x0 + res * int(KTH_GEOMETRY["width"]), y0 + res * int(KTH_GEOMETRY["height"])
    xy = _xy([odom for _, odom in pairs])
    inside = (xy[:, 0] >= x0) & (xy[:, 0] < x1) & (xy[:, 1] >= y0) & (xy[:, 1] < y1)
    where = f"x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m of {KTH_GEOMETRY['frame_id']}"
    map_options = ""  # the course's map, unless the robot leaves it
    if xy.size and inside.all():
        verdict.notes.append(f"the robot stays inside the DD2410 map ({where})")
    elif xy.size:
        ex = _extent(xy)
        verdict.notes.append(
            f"the robot leaves the DD2410 map ({where}) at {int((~inside).sum())} of "
            f"{len(xy)} scans: its path spans x {ex[0]:g}..{ex[1]:g}, y {ex[2]:g}..{ex[3]:g}"
        )
        map_options = _kth_map_covering(xy, info)
    mounting = _laser_mounting(records, info)
    if mounting:
        verdict.notes.append(mounting)
    verdict.can_run = paired > 0
    if verdict.can_run:
        verdict.command = f"occugrid run kth {path} --out OUT{map_options}"
    return verdict


def _reach(scan: Any) -> float:
    """How far the laser sees: its largest return within the limits, else its range_max."""
    largest = float(scan.no_returns["largest_range"])
    return min(largest, scan.range_max) if largest else scan.range_max


def _kth_map_covering(xy: np.ndarray, info: BagInfo) -> str:
    """The `run kth` map options of a map of your own that covers the robot's path plus the
    laser's reach, at the course's 2.5 cm or the finest nice resolution that keeps it within
    KTH_MAX_CELLS cells."""
    scan = next((s for s in info.scans if s.topic == SCAN_TOPIC), None)
    reach = _reach(scan) if scan is not None else 0.0
    lo = np.floor(xy.min(axis=0) - reach)
    hi = np.ceil(xy.max(axis=0) + reach)
    resolutions = (float(KTH_GEOMETRY["resolution"]), *_NICE_RESOLUTIONS)
    resolution = next(
        (r for r in resolutions if np.prod(np.ceil((hi - lo) / r)) <= KTH_MAX_CELLS),
        resolutions[-1],
    )
    width, height = np.ceil((hi - lo) / resolution).astype(int)
    return (
        f" --resolution {resolution:g} --width {width} --height {height} "
        f"--origin {lo[0]:g} {lo[1]:g}"
    )


def _laser_mounting(records: list[Any], info: BagInfo) -> str | None:
    """Where TF puts the laser on the odometry's child frame, when that is not where the
    DD2410 runner assumes it (on the odometry pose, facing forward)."""
    scan = next((s for s in info.scans if s.topic == SCAN_TOPIC), None)
    odom = next((o for o in info.odometry if o.topic == ODOM_TOPIC), None)
    if scan is None or odom is None:
        return None
    buffer = TransformBuffer()
    for record in records:
        if record.topic in TF_TOPICS:
            feed_tf(buffer, record.msg, static=record.topic == "/tf_static")
    base, laser = odom.child_frame_id.lstrip("/"), scan.frame_id.lstrip("/")
    try:
        value = buffer.lookup(base, laser, 0)
    except TransformException:
        return None
    ex = rotate(value.rotation, np.array([1.0, 0.0, 0.0]))
    yaw = math.degrees(math.atan2(ex[1], ex[0]))
    offset = float(np.hypot(*value.translation[:2]))
    if offset < 0.05 and abs(yaw) < 1.0:
        return None
    return (
        f"TF mounts the laser ({laser}) {offset:.3f} m from {base}, turned {yaw:.1f} degrees; "
        "the DD2410 runner takes the odometry pose as the laser's, as the course did"
    )


def _berkeley_verdict(path: Path, info: BagInfo, records: list[Any], tree: TfTree) -> LabVerdict:
    """The lab's node: scans on its sensor topic, its pose looked up in TF as fixed_frame <-
    sensor_frame at time 0, a grid of x_num x y_num voxels over the bounds."""
    verdict = LabVerdict("berkeley", can_run=False)
    if not info.scans:
        verdict.notes.append("needs a sensor_msgs/msg/LaserScan topic; the bag has none")
        return verdict
    scan = next((s for s in info.scans if s.topic == "/scan"), info.scans[0])
    if "/tf" not in {t.topic for t in info.topics}:
        verdict.notes.append("needs /tf (the node looks its pose up in TF); the bag has none")
        return verdict
    sensor = scan.frame_id.lstrip("/")
    frames = tree.frames()
    if sensor not in frames:
        verdict.notes.append(
            f"the scans' frame {sensor} is not in the TF tree ({', '.join(frames)})"
        )
        return verdict
    fixed = "odom" if "odom" in frames and tree.connected("odom", sensor) else tree.root_of(sensor)
    _, path_xy, looked_up = scan_points(records, scan.topic, fixed, sensor)
    verdict.notes.append(f"{looked_up} of {scan.count} scans find {fixed} <- {sensor} in TF")
    last_tf = tree.last_dynamic_stamp()
    late = sum(1 for r in records if r.topic == scan.topic and last_tf is not None
               and stamp_ns(r.msg) > last_tf)  # fmt: skip
    if late:
        verdict.notes.append(f"{late} scans are stamped after the last /tf transform: the node "
                             "maps them from the last pose")  # fmt: skip
    if not looked_up:
        return verdict
    reach = _reach(scan)
    lo = np.floor(path_xy.min(axis=0) - reach)
    hi = np.ceil(path_xy.max(axis=0) + reach)
    resolution = next((r for r in _NICE_RESOLUTIONS if max(hi - lo) / r <= BERKELEY_MAX_VOXELS),
                      _NICE_RESOLUTIONS[-1])  # fmt: skip
    nums = np.ceil((hi - lo) / resolution).astype(int)
    hi = lo + nums * resolution
    verdict.notes.append(
        f"the grid covers the sensor's path plus its reach ({reach:.2f} m) in {resolution:g} m "
        "voxels"
    )
    args = {
        "sensor_topic": scan.topic,
        "sensor_frame": sensor,
        "fixed_frame": fixed,
        "x_min": f"{lo[0]:g}",
        "x_max": f"{hi[0]:g}",
        "y_min": f"{lo[1]:g}",
        "y_max": f"{hi[1]:g}",
        "x_num": str(nums[0]),
        "y_num": str(nums[1]),
    }
    verdict.can_run = True
    verdict.arguments = args
    verdict.command = f"occugrid run berkeley {path} --out OUT " + " ".join(
        f"{k}:={v}" for k, v in args.items()
    )
    return verdict


def scan_points(
    records: list[Any], scan_topic: str, fixed: str, sensor: str
) -> tuple[np.ndarray, np.ndarray, int]:
    """The scans' endpoints (N, 2) in `fixed` through TF, the sensor's path (M, 2) and M, the
    number of scans placed: each scan at its stamp when TF has it, else at the latest transform
    so far (what the lab's node looks up), in recording order."""
    buffer = TransformBuffer()
    points, path = [], []
    for record in records:
        if record.topic in TF_TOPICS:
            feed_tf(buffer, record.msg, static=record.topic == "/tf_static")
            continue
        if record.topic != scan_topic or scan_problem(record.msg) is not None:
            continue
        try:
            value = buffer.lookup(fixed, sensor, stamp_ns(record.msg))
        except TransformException:
            try:
                value = buffer.lookup(fixed, sensor, 0)
            except TransformException:
                continue
        points.append(_endpoints(record.msg, value))
        path.append(value.translation[:2])
    if not path:
        return np.zeros((0, 2)), np.zeros((0, 2)), 0
    return np.concatenate(points), np.array(path), len(path)


def _endpoints(scan: Any, value: Any) -> np.ndarray:
    """A scan's returns within its limits, in the frame `value` maps the sensor frame into."""
    ranges = np.asarray(scan.ranges, dtype=np.float64)
    angles = scan.angle_min + np.arange(ranges.size) * scan.angle_increment
    ok = np.isfinite(ranges) & (ranges >= scan.range_min) & (ranges <= scan.range_max)
    r, a = ranges[ok], angles[ok]
    # the scan lies in the sensor's xy plane: its points are combinations of the rotated axes
    ex = rotate(value.rotation, np.array([1.0, 0.0, 0.0]))[:2]
    ey = rotate(value.rotation, np.array([0.0, 1.0, 0.0]))[:2]
    return value.translation[:2] + np.outer(r * np.cos(a), ex) + np.outer(r * np.sin(a), ey)


def odometry_points(records: list[Any]) -> tuple[np.ndarray, np.ndarray, int]:
    """Without TF: the /scan endpoints placed at the nearest /odom pose (the DD2410 runner's
    pairing, the pose taken as the laser's)."""
    points, path = [], []
    for scan, odom in _pairs(records)[1]:
        pose = odom.pose.pose
        p, q = pose.position, pose.orientation
        value = _Pose(np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w]))
        points.append(_endpoints(scan, value))
        path.append(value.translation[:2])
    if not path:
        return np.zeros((0, 2)), np.zeros((0, 2)), 0
    return np.concatenate(points), np.array(path), len(path)


@dataclass(frozen=True)
class _Pose:
    translation: np.ndarray
    rotation: np.ndarray


def preview_points(path: str | Path, info: BagInfo) -> tuple[np.ndarray, np.ndarray, str]:
    """The points and path the preview draws, and its title: through TF in the Berkeley
    verdict's fixed frame, else at the odometry poses, else the first scan in its own frame."""
    if info.carmen is not None:
        records = _log_records(Path(path))[2]
    else:
        wanted = [t.topic for t in info.topics if t.read_as in (SCAN_TYPE, ODOM_TYPE, TF_TYPE)]
        records = list(bags.read_messages(path, wanted))
    berkeley = next(v for v in info.labs if v.lab == "berkeley")
    if berkeley.can_run:
        a = berkeley.arguments
        points, xy, n = scan_points(records, a["sensor_topic"], a["fixed_frame"], a["sensor_frame"])
        return points, xy, f"{a['sensor_topic']}: {n} scans in {a['fixed_frame']} through TF"
    points, xy, n = odometry_points(records)
    if n:
        return points, xy, f"/scan: {n} scans at the nearest /odom pose"
    if not info.scans:
        msg = f"{path}: no LaserScan topic to preview"
        raise BagError(msg)
    scan = info.scans[0]
    first = next(r.msg for r in records if r.topic == scan.topic and scan_problem(r.msg) is None)
    origin = _Pose(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    title = f"{scan.topic}: the first scan in its own frame {scan.frame_id} (no TF, no /odom)"
    return _endpoints(first, origin), np.zeros((1, 2)), title


# -- the text report ------------------------------------------------------------------------------


def _hz(rate: float | None) -> str:
    return "-" if rate is None else f"{rate:.2f} Hz"


def text_lines(info: BagInfo) -> Iterator[str]:
    """The report `occugrid info` prints."""
    log = info.carmen
    yield f"{'log' if log else 'bag'}:       {info.path}"
    yield f"duration:  {info.duration:.3f} s ({info.start:.3f} .. {info.end:.3f})"
    yield f"messages:  {info.messages}"
    if info.broken_index is not None:
        yield f"  ! {info.broken_index}"
    if log is not None:
        kinds = ", ".join(f"{k} {n}" for k, n in log.lines.items())
        yield f"carmen:    lines {kinds}; read as `occugrid import carmen` writes the bag:"
        yield from (f"  {line}" for line in log.conversion)
        yield from (f"  note: {note}" for note in log.notes)
        yield f"  {log.import_command}"
    yield "topics:"
    width = max((len(t.topic) for t in info.topics), default=0)
    for t in info.topics:
        read = "" if t.read_as == t.msgtype else (
            f"  (read as {t.read_as})" if t.read_as else "  (skipped: not a type the labs use)"
        )  # fmt: skip
        yield f"  {t.topic:<{width}}  {t.count:>7} msgs  {_hz(t.rate_hz):>10}  {t.msgtype}{read}"
    yield "tf tree:" if info.tf_links else "tf tree:   none (no /tf, no /tf_static)"
    for k in info.tf_links:
        kind = "static " if k["static"] else "dynamic"
        yield (
            f"  {k['parent']} -> {k['child']}  {kind} on {k['topic']}  {k['count']} transforms, "
            f"stamps {k['first_stamp'] / 1e9:.3f} .. {k['last_stamp'] / 1e9:.3f}"
        )
    for note in info.tf_conflicts:
        yield f"  ! {note}"
    for s in info.scans:
        beams = f"{s.beams[0]}" if s.beams[0] == s.beams[1] else f"{s.beams[0]}..{s.beams[1]}"
        yield f"scan {s.topic} (frame {s.frame_id}): {s.count} scans, {_hz(s.rate_hz)}"
        yield (
            f"  {beams} beams, {s.angle_min:.4f} .. {s.angle_max:.4f} rad by "
            f"{s.angle_increment:.6f} ({s.span_degrees:g} degrees"
            + (", the first and last beam overlap)" if s.first_last_overlap else ")")
        )
        yield f"  range_min {s.range_min:g} m, range_max {s.range_max:g} m"
        c = s.no_returns
        yield (
            f"  ranges: {c['valid']} of {c['beams']} within the limits; no-returns: {c['inf']} "
            f"inf, {c['nan']} NaN, {c['zero']} 0.0, {c['below_range_min']} below range_min, "
            f"{c['above_range_max']} beyond range_max (largest {c['largest_range']:g} m)"
        )
        if s.malformed:
            yield f"  ! {s.malformed} malformed scans (ranges that do not match the angles)"
    for o in info.odometry:
        x0, x1, y0, y1 = o.extent
        yield (
            f"odometry {o.topic}: {o.frame_id} -> {o.child_frame_id}, {o.count} messages, "
            f"path {o.path_length:.2f} m, x {x0:g}..{x1:g}, y {y0:g}..{y1:g}"
        )
    for v in info.labs:
        yield f"{v.lab}: {'can run' if v.can_run else 'cannot run'}"
        for note in v.notes:
            yield f"  {note}"
        if v.command:
            yield f"  {v.command}"
