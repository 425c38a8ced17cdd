"""Read CARMEN logs (the classic real-robot 2-D datasets) and turn them into ROS messages.

A CARMEN log is text, one message per line (`.clf`, `.log`, optionally gzip- or bzip2-compressed):
`FLASER n r1 .. rn x y theta odom_x odom_y odom_theta ipc_timestamp host logger_timestamp` (the
front laser: its readings, the laser's pose, the odometry pose), `RLASER` likewise for a rear
laser, `ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r1 .. rn
m e1 .. em laser_x laser_y laser_theta x y theta tv rv forward side turn ipc_timestamp host
logger_timestamp` (a laser with its own angles), `ODOM x y theta tv rv accel ipc_timestamp host
logger_timestamp`, `PARAM name value ...`, and `#` comments. Other kinds (SYNC, RAWLASER1,
TRUEPOS, ...) are counted and skipped.

CARMEN's conventions, as the messages get them:
- A FLASER/RLASER scan spans 180 degrees from -90 degrees, counter-clockwise, its n beams evenly
  spaced: 1 degree for 180 or 181 beams, 0.5 degree for 360 or 361 (an odd count reaches +90
  degrees, an even one stops one step short), `pi / (n - 1)` or `pi / n` in general.
- The scan was taken from the pose on its own line. `/odom` and `/tf` (odom -> base_footprint) are
  written at each scan's stamp from that line's odometry pose, never from the ODOM lines: logs whose
  poses were corrected by SLAM rewrite the laser lines and keep the ODOM lines raw. The laser pose
  minus the odometry pose is the laser's mounting, written once on `/tf_static`
  (base_footprint -> base_link -> laser). ODOM lines give the twist of `/odom` (the last one before
  the scan in the file).
- A reading at the sensor's max-range code (81.83 m on the Intel log, 81.91 m on Freiburg 079 and
  MIT CSAIL, 50 m on ACES; ROBOTLASER1 says its own) is no return: it becomes +inf (REP 117), and
  range_max is the code.
- Stamps are the ipc timestamps. Where they run backwards (the Intel log: 631 times) the file order
  is kept and the stamps are repaired to increase (`repair_stamps`).

This module only reads and converts; it never writes a bag (see `occugrid.commands.import_`;
`occugrid info LOG` describes the bag the import would write from the same conversion).
"""

from __future__ import annotations

import bz2
import gzip
import itertools
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from occugrid.errors import CarmenError
from occugrid.msgs import LaserScan, TFMessage
from occugrid.sim.messages import NO_COVARIANCE, odom_tf, odometry, stamp, transform

LASER_KINDS = ("FLASER", "RLASER", "ROBOTLASER1")
BASE_FRAME = "base_footprint"
BODY_FRAME = "base_link"
FRAMES = {"FLASER": "laser", "ROBOTLASER1": "laser", "RLASER": "rear_laser"}
TOPICS = {"FLASER": "/scan", "ROBOTLASER1": "/scan", "RLASER": "/rear_scan"}
# A log's largest reading is its max-range code when at least this share of its scans read it
# (a real largest distance is seen once or twice; the Intel log reads 81.83 in 6,414 beams).
CODE_SHARE = 0.01
# The laser's mounting may differ this much between lines before the import says so.
OFFSET_SPREAD = 0.01
KINDS = frozenset({*LASER_KINDS, "ODOM", "PARAM", "SYNC", "TRUEPOS", "RAWLASER1", "RAWLASER2"})
"""Kinds of line that tell a CARMEN log (`is_log`): those read here and common skipped ones."""
SNIFF_LINES = 50


@dataclass(frozen=True)
class LaserLine:
    """One laser line of a log: its readings and angles, both poses, its twist and raw stamp."""

    kind: str
    line: int
    ranges: np.ndarray  # float64, metres, as logged
    angle_min: float
    angle_increment: float
    max_range: float | None  # ROBOTLASER1's own maximum range; None: the log's code
    laser_pose: tuple[float, float, float]
    odom_pose: tuple[float, float, float]
    twist: tuple[float, float]  # tv, rv of the last ODOM line before it
    seconds: float


@dataclass
class CarmenLog:
    """What a log holds: its laser lines in file order, PARAMs, and what was skipped."""

    path: Path
    lasers: list[LaserLine] = field(default_factory=list)
    params: dict[str, str] = field(default_factory=dict)
    odom_lines: int = 0
    comments: int = 0
    skipped: Counter[str] = field(default_factory=Counter)  # other kinds of lines, by kind


def flaser_angles(beams: int) -> tuple[float, float]:
    """(angle_min, angle_increment) of a FLASER/RLASER scan of `beams` readings."""
    steps = beams - 1 if beams % 2 else beams
    return -math.pi / 2, math.pi / max(steps, 1)


def _open_text(path: Path) -> IO[str]:
    """The log as text, decompressed by its first bytes (gzip, bzip2) whatever its name."""
    with path.open("rb") as raw:
        magic = raw.read(3)
    if magic[:2] == b"\x1f\x8b":
        return gzip.open(path, "rt", encoding="ascii")
    if magic == b"BZh":
        return bz2.open(path, "rt", encoding="ascii")
    return path.open(encoding="ascii")


def is_log(path: str | Path) -> bool:
    """Whether `path` is a CARMEN log, plain or compressed, whatever its name: a file (not a
    .bag or .mcap) whose first line that is not a comment starts with a kind of CARMEN line."""
    path = Path(path)
    if not path.is_file() or path.suffix in (".bag", ".mcap"):
        return False
    try:
        with _open_text(path) as text:
            for line in itertools.islice(text, SNIFF_LINES):
                tokens = line.split()
                if tokens and not tokens[0].startswith("#"):
                    return tokens[0] in KINDS
    except (UnicodeDecodeError, OSError, EOFError):
        return False
    return False


def bag_name(path: str | Path) -> str:
    """The name of the bag a log becomes, as `occugrid info` suggests it: intel.clf.bz2 ->
    intel.bag."""
    name = Path(path).name
    for suffix in (".gz", ".bz2", ".clf", ".log"):
        name = name.removesuffix(suffix)
    return f"{name or 'log'}.bag"


def read_log(path: str | Path) -> CarmenLog:
    """Parse a CARMEN log; a `CarmenError` names the first malformed line."""
    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such CARMEN log"
        raise CarmenError(msg)
    log = CarmenLog(path)
    twist = (0.0, 0.0)
    try:
        with _open_text(path) as text:
            for number, line in enumerate(text, start=1):
                tokens = line.split()
                if not tokens:
                    continue
                kind = tokens[0]
                if kind.startswith("#"):
                    log.comments += 1
                elif kind in ("FLASER", "RLASER"):
                    log.lasers.append(_flaser(tokens, number, twist, path))
                elif kind == "ROBOTLASER1":
                    log.lasers.append(_robotlaser(tokens, number, twist, path))
                elif kind == "ODOM":
                    twist = _odom_twist(tokens, number, path)
                    log.odom_lines += 1
                elif kind == "PARAM":
                    if len(tokens) < 3:
                        raise _malformed(path, number, "PARAM needs a name and a value")
                    log.params[tokens[1]] = tokens[2]
                else:
                    log.skipped[kind] += 1
    except UnicodeDecodeError as exc:
        msg = f"{path}: not a CARMEN log (not text: byte {exc.start} is {exc.object[exc.start]:#x})"
        raise CarmenError(msg) from exc
    except (OSError, EOFError) as exc:
        msg = f"{path}: cannot be read to the end ({exc}); is the file truncated?"
        raise CarmenError(msg) from exc
    if not log.lasers:
        found = ", ".join(f"{k} {n}" for k, n in log.skipped.most_common(5)) or "none"
        msg = (
            f"{path}: no FLASER, RLASER or ROBOTLASER1 lines, so no scans to import "
            f"(other lines: {found})"
        )
        raise CarmenError(msg)
    return log


def _malformed(path: Path, number: int, what: str) -> CarmenError:
    return CarmenError(f"{path}:{number}: malformed line: {what}")


def _numbers(tokens: list[str], path: Path, number: int, kind: str) -> np.ndarray:
    try:
        values = np.array(tokens, dtype=np.float64)
    except ValueError:
        bad = next(t for t in tokens if not _is_number(t))
        raise _malformed(path, number, f"{kind} has {bad!r} where a number belongs") from None
    if not np.all(np.isfinite(values)):
        raise _malformed(path, number, f"{kind} has a value that is not finite")
    return values


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _count(token: str, path: Path, number: int, kind: str) -> int:
    if not token.isdigit():
        raise _malformed(path, number, f"{kind} has {token!r} where the number of readings belongs")
    return int(token)


def _flaser(tokens: list[str], number: int, twist: tuple[float, float], path: Path) -> LaserLine:
    kind = tokens[0]
    if len(tokens) < 2:
        raise _malformed(path, number, f"{kind} without the number of readings")
    n = _count(tokens[1], path, number, kind)
    # n readings, laser pose, odometry pose, ipc timestamp (the host and logger time may follow)
    needed = 2 + n + 7
    if len(tokens) < needed:
        raise _malformed(
            path,
            number,
            f"{kind} with {n} readings needs at least {needed} fields "
            "(readings, laser pose, odometry pose, timestamp), it has "
            f"{len(tokens)}",
        )
    values = _numbers(tokens[2:needed], path, number, kind)
    angle_min, increment = flaser_angles(n)
    return LaserLine(
        kind=kind,
        line=number,
        ranges=values[:n],
        angle_min=angle_min,
        angle_increment=increment,
        max_range=None,
        laser_pose=_pose(values[n : n + 3]),
        odom_pose=_pose(values[n + 3 : n + 6]),
        twist=twist,
        seconds=float(values[n + 6]),
    )


def _robotlaser(
    tokens: list[str], number: int, twist: tuple[float, float], path: Path
) -> LaserLine:
    kind = tokens[0]
    if len(tokens) < 9:
        raise _malformed(path, number, f"{kind} needs at least 9 fields before its readings")
    header = _numbers(tokens[2:8], path, number, kind)  # start, fov, resolution, max range, ..
    n = _count(tokens[8], path, number, kind)
    if len(tokens) < 10 + n:
        raise _malformed(path, number, f"{kind} with {n} readings ends before its remissions")
    m = _count(tokens[9 + n], path, number, f"{kind}'s remissions")
    tail = 10 + n + m
    # laser pose, robot pose, tv, rv, forward/side safety distances, turn axis, ipc timestamp
    needed = tail + 12
    if len(tokens) < needed:
        raise _malformed(
            path, number, f"{kind} with {n} readings and {m} remissions needs {needed} fields, "
            f"it has {len(tokens)}",
        )  # fmt: skip
    ranges = _numbers(tokens[9 : 9 + n], path, number, kind)
    values = _numbers(tokens[tail:needed], path, number, kind)
    return LaserLine(
        kind=kind,
        line=number,
        ranges=ranges,
        angle_min=float(header[0]),
        angle_increment=float(header[2]),
        max_range=float(header[3]),
        laser_pose=_pose(values[0:3]),
        odom_pose=_pose(values[3:6]),
        twist=(float(values[6]), float(values[7])),
        seconds=float(values[11]),
    )


def _odom_twist(tokens: list[str], number: int, path: Path) -> tuple[float, float]:
    if len(tokens) < 8:
        raise _malformed(
            path, number, f"ODOM needs x y theta tv rv accel timestamp, it has {len(tokens) - 1}"
        )
    values = _numbers(tokens[1:8], path, number, "ODOM")
    return float(values[3]), float(values[4])


def _pose(values: np.ndarray) -> tuple[float, float, float]:
    return float(values[0]), float(values[1]), float(values[2])


def repair_stamps(stamps_ns: np.ndarray) -> tuple[np.ndarray, int]:
    """Stamps made strictly increasing in file order, and how many steps ran backwards.

    A stamp later than one after it is lowered to the earliest later stamp (on the Intel log the
    backward steps follow a single stamp that jumped ahead, and the next ones carry on from
    before the jump); stamps left equal are then spread evenly between their neighbours."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    backwards = int(np.count_nonzero(np.diff(stamps) < 0))
    lowered = np.minimum.accumulate(stamps[::-1])[::-1]
    repaired = lowered.copy()
    starts = np.flatnonzero(np.diff(lowered) != 0) + 1
    for begin, end in zip(np.r_[0, starts], np.r_[starts, lowered.size], strict=True):
        run = end - begin
        if run == 1:
            continue
        value = int(lowered[begin])
        before = int(repaired[begin - 1]) if begin else value - run * 1_000_000
        steps = np.arange(1, run + 1, dtype=np.int64)
        repaired[begin:end] = before + (value - before) * steps // run
    return repaired, backwards


def max_range_code(log: CarmenLog) -> float | None:
    """The log's max-range code: its largest FLASER/RLASER reading, when at least 1% of those
    scans read it; None when the largest reading is a distance seen in a few scans only."""
    scans = [laser.ranges for laser in log.lasers if laser.max_range is None]
    if not scans:
        return None
    largest = max((float(r.max()) for r in scans if r.size), default=0.0)
    reading = sum(bool(np.any(r >= largest)) for r in scans)
    return largest if reading >= max(2, CODE_SHARE * len(scans)) else None


def mounting(lasers: list[LaserLine]) -> tuple[tuple[float, float, float], float]:
    """The laser pose in the odometry pose's frame (x, y, yaw; the median over `lasers`), and
    how far the lines' own offsets spread from it (metres)."""
    laser = np.array([line.laser_pose for line in lasers])
    odom = np.array([line.odom_pose for line in lasers])
    c, s = np.cos(odom[:, 2]), np.sin(odom[:, 2])
    dx, dy = laser[:, 0] - odom[:, 0], laser[:, 1] - odom[:, 1]
    local = np.stack(
        [c * dx + s * dy, -s * dx + c * dy, np.angle(np.exp(1j * (laser[:, 2] - odom[:, 2])))],
        axis=1,
    )
    median = np.median(local, axis=0)
    spread = float(np.max(np.hypot(local[:, 0] - median[0], local[:, 1] - median[1])))
    return (float(median[0]), float(median[1]), float(median[2])), spread


@dataclass
class Conversion:
    """A log turned into bag records, with the numbers its summary line reports."""

    records: list[tuple[str, int, Any]]
    scans: dict[str, int]  # per topic
    duration: float  # seconds from the first to the last scan
    backwards: int  # steps in which the raw stamps ran backwards
    moved: int  # stamps the repair changed
    path_length: float  # metres of odometry along the scans' odometry poses
    codes: dict[str, float | None]  # max-range code per topic
    offsets: dict[str, tuple[float, float, float]]  # laser mounting per frame
    notes: list[str]

    def summary(self, log: Path) -> list[str]:
        """What `import carmen` prints of the conversion of the log at `log`: scans, duration,
        path and repaired stamps; each topic's max-range code; each laser's mounting."""
        lines = [
            f"{log}: {sum(self.scans.values())} scans over {self.duration:.1f} s, "
            f"{self.path_length:.1f} m of odometry, {self.backwards} backward stamp steps "
            f"repaired ({self.moved} stamps moved)"
        ]
        for topic, count in self.scans.items():
            code = self.codes[topic]
            limit = f"{code:g} m read as no return" if code is not None else "no max-range code"
            lines.append(f"  {topic}: {count} scans, {limit}")
        for frame, (x, y, yaw) in self.offsets.items():
            lines.append(
                f"  {frame} at x {x:+.3f} m, y {y:+.3f} m, yaw {yaw:+.3f} rad in base_link"
            )
        return lines


def convert(log: CarmenLog, max_range: float | None = None) -> Conversion:
    """The bag records of `log`: /tf_static first, then per laser line /tf, /odom and /scan (or
    /rear_scan) at its repaired stamp. `max_range` overrides the detected max-range code."""
    lasers = log.lasers
    notes: list[str] = []
    if any(line.kind == "ROBOTLASER1" for line in lasers) and any(
        line.kind == "FLASER" for line in lasers
    ):
        # CARMEN's logger writes each front scan both ways; ROBOTLASER1 carries its own angles
        dropped = sum(line.kind == "FLASER" for line in lasers)
        lasers = [line for line in lasers if line.kind != "FLASER"]
        notes.append(f"{dropped} FLASER lines skipped: the log has the same scans as ROBOTLASER1")
    raw = np.array([round(line.seconds * 1e9) for line in lasers], dtype=np.int64)
    if raw.min() < 0:
        first = lasers[int(np.argmin(raw))]
        msg = f"{log.path}:{first.line}: malformed line: {first.kind} has a negative timestamp"
        raise CarmenError(msg)
    stamps, backwards = repair_stamps(raw)
    code = max_range if max_range is not None else max_range_code(log)
    # without a code every reading is a return, so range_max lies just above the largest
    largest = max((float(line.ranges.max()) for line in lasers if line.ranges.size), default=0.0)
    offsets: dict[str, tuple[float, float, float]] = {}
    for frame in sorted({FRAMES[line.kind] for line in lasers}):
        offset, spread = mounting([line for line in lasers if FRAMES[line.kind] == frame])
        offsets[frame] = offset
        if spread > OFFSET_SPREAD:
            notes.append(
                f"the {frame}'s offset from the odometry pose differs between lines by up to "
                f"{spread:.3f} m; the median is used"
            )
    static = [transform(0, int(stamps[0]), BASE_FRAME, BODY_FRAME, translation=(0.0, 0.0, 0.0))]
    static += [
        transform(0, int(stamps[0]), BODY_FRAME, frame, translation=(x, y, 0.0), yaw=yaw)
        for frame, (x, y, yaw) in offsets.items()
    ]
    records: list[tuple[str, int, Any]] = [
        ("/tf_static", int(stamps[0]), TFMessage(transforms=static))
    ]
    scans: Counter[str] = Counter()
    codes: dict[str, float | None] = {}
    path_length, previous = 0.0, None
    for seq, (line, ns) in enumerate(zip(lasers, stamps.tolist(), strict=True)):
        topic = TOPICS[line.kind]
        limit = line.max_range if line.max_range is not None else code
        codes.setdefault(topic, limit)
        # the pose first: a node looking up the latest TF when the scan arrives finds the
        # scan's own pose, as on a robot whose TF runs ahead of its laser
        records.append(("/tf", ns, odom_tf(seq, ns, line.odom_pose)))
        odom = odometry(seq, ns, line.odom_pose, line.twist, NO_COVARIANCE)
        records.append(("/odom", ns, odom))
        records.append((topic, ns, _scan(seq, ns, line, limit, largest + 0.01)))
        scans[topic] += 1
        if previous is not None:
            path_length += math.hypot(
                line.odom_pose[0] - previous[0], line.odom_pose[1] - previous[1]
            )
        previous = line.odom_pose
    return Conversion(
        records=records,
        scans=dict(scans),
        duration=(int(stamps[-1]) - int(stamps[0])) / 1e9,
        backwards=backwards,
        moved=int(np.count_nonzero(stamps != raw)),
        path_length=path_length,
        codes=codes,
        offsets=offsets,
        notes=notes,
    )


def _scan(seq: int, ns: int, line: LaserLine, code: float | None, above: float) -> LaserScan:
    """The LaserScan of a laser line: readings at `code` as +inf, range_max the code (`above`
    the log's largest reading when it has no code)."""
    ranges = line.ranges.astype(np.float32)
    if code is not None:
        ranges[line.ranges >= code] = np.inf
    range_max = code if code is not None else above
    n = len(ranges)
    msg = LaserScan(
        angle_min=line.angle_min,
        angle_max=line.angle_min + (n - 1) * line.angle_increment,
        angle_increment=line.angle_increment,
        time_increment=0.0,
        scan_time=0.0,
        range_min=0.0,
        range_max=range_max,
        ranges=ranges.tolist(),
        intensities=[],
    )
    msg.header.seq = seq
    msg.header.stamp = stamp(ns)
    msg.header.frame_id = FRAMES[line.kind]
    return msg
