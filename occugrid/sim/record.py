"""Recording DD2410-style bags: two robots in a world, /scan, /odom, /tf and /tf_static.

Everything comes from the seed through separate random streams, one per concern (routes, start
time, noise, ...), so the same world, seed and duration give a byte-identical bag, and a longer
recording begins with the motion and scans of a shorter one. Odometry here is the true pose, as
in the course's Gazebo bags; the stamps follow Gazebo's 1 ms physics clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occugrid.bags import BagFormat, write_bag
from occugrid.errors import SimError
from occugrid.sim import laser, messages, routes
from occugrid.sim.motion import LoopDrive, SpeedLimits
from occugrid.sim.worlds import World

KTH_STAGE_SEEDS = {1: 101, 2: 102, 3: 203, 4: 14}  # chosen by eye from their previews
KTH_DURATION = 60.0
ODOM_RATE_HZ = 30.0
PAIRING_TOLERANCE = 0.01  # the course's runner skips a scan with no odometry this close (s)
ROBOT_LIMITS = SpeedLimits(speed=0.2, turn_rate=1.2, accel=0.4, lateral_accel=0.4)
OTHER_LIMITS = SpeedLimits(speed=0.15, turn_rate=1.0, accel=0.3, lateral_accel=0.3)
KTH_TOPICS = {
    "/scan": "sensor_msgs/msg/LaserScan",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
}
_MS = 1_000_000
_STREAMS = (
    "routes",
    "start",
    "scan_jitter",
    "noise",
    "dropout",
    "gap",
    "lat_scan",
    "lat_odom",
    "lat_tf",
)

Progress = Callable[[float], None]
Record = tuple[str, int, Any]


def stream(seed: int, name: str) -> np.random.Generator:
    """The random generator of one concern of the recording with `seed`."""
    return np.random.default_rng([seed, _STREAMS.index(name)])


@dataclass(frozen=True)
class Scenario:
    """The two robots of a recording: the mapping robot and the other robot (moving obstacle)."""

    world: World
    seed: int
    robot: LoopDrive
    other: LoopDrive


def kth_scenario(world: World, seed: int) -> Scenario:
    """The robots' drives in `world` for `seed`."""
    _check_seed(seed)
    loops = routes.kth_routes(world, stream(seed, "routes"))
    return Scenario(
        world, seed, LoopDrive(loops.robot, ROBOT_LIMITS), LoopDrive(loops.other, OTHER_LIMITS)
    )


@dataclass(frozen=True)
class Schedule:
    """Stamps (ns) of every scan and of every odometry message the robot published; the
    recorder lost the odometry (and its /tf) where `odom_kept` is False."""

    start_ns: int
    scan_ns: np.ndarray
    odom_ns: np.ndarray
    odom_kept: np.ndarray


def kth_schedule(seed: int, duration: float) -> Schedule:
    """Scans every 100 ms, 0-2 ms after the odometry tick they coincide with; odometry every
    1/30 s on the 1 ms clock; one gap of 3-8 lost odometry messages (1-3 scans left without
    odometry within PAIRING_TOLERANCE) between a quarter and three quarters of the way."""
    scans = round(duration * laser.GAZEBO_LDS.rate_hz)
    if scans < 1:
        msg = f"duration {duration} s is too short for one scan; give at least 0.1 s"
        raise SimError(msg)
    start_ns = int(stream(seed, "start").integers(2_000, 9_000)) * _MS
    per_scan = round(ODOM_RATE_HZ / laser.GAZEBO_LDS.rate_hz)
    odom_ms = np.round(np.arange(scans * per_scan) * (1000.0 / ODOM_RATE_HZ)).astype(np.int64)
    jitter_ms = stream(seed, "scan_jitter").integers(0, 3, scans)
    scan_ns = start_ns + (odom_ms[::per_scan] + jitter_ms) * _MS
    kept = np.ones(len(odom_ms), dtype=bool)
    if scans >= 8:
        gap = stream(seed, "gap")
        first = per_scan * int(gap.integers(scans // 4, (3 * scans) // 4)) - int(
            gap.integers(0, per_scan)
        )
        kept[first : first + int(gap.integers(3, 9))] = False
    return Schedule(start_ns, scan_ns, start_ns + odom_ms * _MS, kept)


def scans_without_odom(
    scan_ns: np.ndarray, odom_ns: np.ndarray, tolerance: float = PAIRING_TOLERANCE
) -> int:
    """How many scans have no odometry stamp within `tolerance` seconds (sorted stamps, ns)."""
    scan_ns = np.asarray(scan_ns, dtype=np.int64)
    odom_ns = np.asarray(odom_ns, dtype=np.int64)
    if len(odom_ns) == 0:
        return len(scan_ns)
    right = np.clip(np.searchsorted(odom_ns, scan_ns), 0, len(odom_ns) - 1)
    left = np.clip(right - 1, 0, len(odom_ns) - 1)
    nearest = np.minimum(np.abs(odom_ns[right] - scan_ns), np.abs(odom_ns[left] - scan_ns))
    return int(np.count_nonzero(nearest > round(tolerance * 1e9)))


def kth_records(
    world: World, seed: int, duration: float, progress: Progress | None = None
) -> list[Record]:
    """Every message of the recording as (topic, record time ns, message), in record order."""
    scenario = kth_scenario(world, seed)
    schedule = kth_schedule(seed, duration)
    model = laser.GAZEBO_LDS
    scans = _scan_ranges(scenario, schedule, model, progress)
    odom_t = (schedule.odom_ns - schedule.start_ns) / 1e9
    odom = scenario.robot.sample(odom_t)
    lat_scan = stream(seed, "lat_scan").integers(500_000, 3_000_000, len(schedule.scan_ns))
    lat_odom = stream(seed, "lat_odom").integers(200_000, 1_500_000, len(schedule.odom_ns))
    lat_tf = stream(seed, "lat_tf").integers(200_000, 1_500_000, len(schedule.odom_ns))
    records: list[tuple[int, int, Record]] = [
        (0, 0, ("/tf_static", schedule.start_ns, messages.static_tf(schedule.start_ns)))
    ]
    for j, ns in enumerate(schedule.scan_ns.tolist()):
        msg = messages.laser_scan(j, ns, model, scans[j])
        records.append((ns + int(lat_scan[j]), 1, ("/scan", ns + int(lat_scan[j]), msg)))
    for k in np.flatnonzero(schedule.odom_kept).tolist():
        ns = int(schedule.odom_ns[k])
        pose = (float(odom.x[k]), float(odom.y[k]), float(odom.yaw[k]))
        odo = messages.odometry(k, ns, pose, (float(odom.v[k]), float(odom.w[k])))
        records.append((ns + int(lat_odom[k]), 2, ("/odom", ns + int(lat_odom[k]), odo)))
        records.append(
            (ns + int(lat_tf[k]), 3, ("/tf", ns + int(lat_tf[k]), messages.odom_tf(k, ns, pose)))
        )
    records.sort(key=lambda r: (r[0], r[1]))
    return [r[2] for r in records]


def _scan_ranges(
    scenario: Scenario, schedule: Schedule, model: laser.LaserModel, progress: Progress | None
) -> np.ndarray:
    t = (schedule.scan_ns - schedule.start_ns) / 1e9
    robot = scenario.robot.sample(t)
    other = scenario.other.sample(t)
    ox, oy, _ = model.offset
    origins = np.stack(
        [
            robot.x + ox * np.cos(robot.yaw) - oy * np.sin(robot.yaw),
            robot.y + ox * np.sin(robot.yaw) + oy * np.cos(robot.yaw),
        ],
        axis=1,
    )
    angles = model.angles()[None, :] + robot.yaw[:, None]
    movers = np.stack([other.x, other.y, np.full(len(t), routes.OTHER_RADIUS)], axis=1)[:, None, :]
    noise, dropouts = stream(scenario.seed, "noise"), stream(scenario.seed, "dropout")
    out = np.empty((len(t), model.beams), dtype=np.float32)
    chunk = 100
    for lo in range(0, len(t), chunk):
        hi = lo + chunk
        dist = laser.cast(origins[lo:hi], angles[lo:hi], scenario.world, movers[lo:hi])
        out[lo:hi] = laser.measure(dist, model, noise, dropouts)
        if progress is not None:
            progress(0.5 * min(hi, len(t)) / len(t))
    return out


@dataclass(frozen=True)
class RecordSummary:
    """What a recording wrote: the bag, its topics with type and message count, and how many
    scans the course's runner will skip for want of odometry."""

    path: Path
    world: str
    seed: int
    duration: float
    topics: dict[str, tuple[str, int]]
    scans_without_odom: int


def record_kth_bag(
    world: World,
    seed: int,
    duration: float,
    out_path: str | Path,
    fmt: BagFormat = "ros1",
    *,
    progress: Progress | None = None,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
) -> RecordSummary:
    """Record `duration` seconds in `world` with `seed` to a new bag at `out_path`, the scans
    on `scan_topic` and the odometry on `odom_topic` (a robot of one's own names them so)."""
    renamed = {"/scan": scan_topic, "/odom": odom_topic}
    records = [
        (renamed.get(topic, topic), ns, msg)
        for topic, ns, msg in kth_records(world, seed, duration, progress)
    ]
    types = {renamed.get(topic, topic): msgtype for topic, msgtype in KTH_TOPICS.items()}
    counts = dict.fromkeys(types, 0)
    scan_ns, odom_ns = [], []
    for topic, _, msg in records:
        counts[topic] += 1
        if topic == scan_topic:
            scan_ns.append(msg.header.stamp.to_nsec())
        elif topic == odom_topic:
            odom_ns.append(msg.header.stamp.to_nsec())

    def reporting() -> Any:
        for i, record in enumerate(records):
            if progress is not None and i % 200 == 0:
                progress(0.5 + 0.5 * i / len(records))
            yield record

    path = write_bag(out_path, reporting(), fmt, latched=["/tf_static"])
    if progress is not None:
        progress(1.0)
    return RecordSummary(
        path=path,
        world=world.name,
        seed=seed,
        duration=duration,
        topics={t: (types[t], counts[t]) for t in types},
        scans_without_odom=scans_without_odom(np.array(scan_ns), np.sort(np.array(odom_ns))),
    )


def _check_seed(seed: int) -> None:
    if not isinstance(seed, int | np.integer) or seed < 0:
        msg = f"seed {seed!r} must be a non-negative integer"
        raise SimError(msg)
