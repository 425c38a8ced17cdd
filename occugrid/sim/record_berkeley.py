"""Recording Berkeley-lab bags: a person drives a TurtleBot3 Burger round the lab room with the
teleop keys while its LDS-01 (or LDS-02) scans and its wheel odometry drifts.

Topics: /scan (LDS-01, 5 Hz), /odom (the drifting estimate, 30 Hz), /tf (odom -> base_footprint,
the same estimate, with every /odom), /tf_static (latched), and /ground_truth (the true pose of
base_footprint in odom, 10 Hz, on every third /odom stamp). The robot starts at the origin of
odom. Stamps are wall-clock time, as on the real robot; a scan is recorded after the driver has
read the whole revolution over the serial line, so /tf always runs ahead of /scan in the bag.
Everything comes from the seed through separate random streams, one per concern: the same seed,
duration and drift give a byte-identical bag, and a longer recording starts with the messages of
a shorter one. Nothing here reads student code.

`ros=2` records the robot as ROS 2 Humble's TurtleBot3 bringup does, into a rosbag2 (sqlite3,
Humble's default storage, or mcap): the same topics and frames, headers without `seq`, and each
topic with the QoS profile its publisher offers (`HUMBLE_QOS`). `lidar="lds02"` (ROS 2 only)
swaps the LDS-01 for the LDS-02 and its `ld08_driver` (`occugrid.sim.lds02`): a scan at the end
of every revolution of the wandering motor, its beam count with it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from rosbags.interfaces import Qos

from occugrid.bags import SENSOR_DATA_QOS, BagFormat, qos_profile, write_bag
from occugrid.errors import SimError
from occugrid.sim import laser, lds02, messages, odometry, preview, teleop
from occugrid.sim.motion import States
from occugrid.sim.worlds import LAB_DOOR_VIEW, World, lab_room

BERKELEY_SEED = 30  # the kit's committed lab-room bags; chosen by eye from the previews
ODOM_RATE_HZ = 30.0  # turtlebot3_core publishes /odom and /tf at 30 Hz
TRUTH_EVERY = 3  # /ground_truth on every third /odom stamp (10 Hz)
END_REST = 1.0  # s recorded after the drive has come to rest, by default
# 2023-10-11 15:00 UTC: stamps are wall-clock time, within an hour after it.
EPOCH_NS = 1_697_036_400 * 1_000_000_000
# The LDS-01 sends a revolution as 2520 bytes at 230400 baud (10 bits a byte): 109 ms after the
# scan's stamp before the driver can publish it.
SCAN_READOUT_NS = 109_375_000
BERKELEY_TOPICS = {
    "/scan": "sensor_msgs/msg/LaserScan",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/ground_truth": "nav_msgs/msg/Odometry",
}
# What Humble's TurtleBot3 publishers offer (/tf_static: transient local, as latched): both lidar
# drivers SensorDataQoS, turtlebot3_node's /odom KeepLast(10), its TransformBroadcaster depth 100.
HUMBLE_QOS: dict[str, Qos] = {
    "/scan": SENSOR_DATA_QOS,
    "/odom": qos_profile(10),
    "/tf": qos_profile(100),
    "/ground_truth": qos_profile(10),
}
Lidar = Literal["lds01", "lds02"]
LIDARS: tuple[Lidar, ...] = ("lds01", "lds02")
# The kit's ROS 2 bags (bags/berkeley_ros2/): folder, storage, drift, lidar; all with BERKELEY_SEED.
ROS2_BAGS: tuple[tuple[str, BagFormat, float, Lidar], ...] = (
    ("lab_room", "sqlite3", 1.0, "lds01"),
    ("lab_room_mcap", "mcap", 1.0, "lds01"),
    ("lab_room_nodrift", "sqlite3", 0.0, "lds01"),
    ("lab_room_lds02_mcap", "mcap", 1.0, "lds02"),
)
_MS = 1_000_000
_STREAMS = (
    "drive",
    "start",
    "scan_phase",
    "scan_jitter",
    "odom_jitter",
    "noise",
    "dropout",
    "odometry",
    "lat_scan",
    "lat_odom",
    "lat_tf",
    "lat_truth",
    "lds02_spin",
    "lds02_phase",
    "lds02_poll",
    "lds02_noise",
    "lds02_dropout",
    "lds02_latency",
)

Progress = Callable[[float], None]
Record = tuple[str, int, Any]


def stream(seed: int, name: str) -> np.random.Generator:
    """The random generator of one concern of the recording with `seed`."""
    return np.random.default_rng([seed, 0xB3C5, _STREAMS.index(name)])


@dataclass(frozen=True)
class Scenario:
    """The lab room and the person's drive through it for one seed."""

    world: World
    seed: int
    drive: teleop.TeleopDrive

    @property
    def default_duration(self) -> float:
        """The whole drive and END_REST seconds at rest after it."""
        return self.drive.duration + END_REST


def berkeley_scenario(seed: int) -> Scenario:
    """The drive of `seed` in the lab room."""
    if not isinstance(seed, int | np.integer) or seed < 0:
        msg = f"seed {seed!r} must be a non-negative integer"
        raise SimError(msg)
    world = lab_room()
    drive = teleop.explore_room(world, stream(seed, "drive"), [LAB_DOOR_VIEW])
    return Scenario(world, int(seed), drive)


@dataclass(frozen=True)
class Schedule:
    """Stamps (ns): start of the recording, every scan, every odometry message."""

    start_ns: int
    scan_ns: np.ndarray
    odom_ns: np.ndarray

    def seconds(self, stamps: np.ndarray) -> np.ndarray:
        """Stamps as seconds since the start (the drive's clock)."""
        return (np.asarray(stamps, dtype=np.int64) - self.start_ns) / 1e9


def berkeley_schedule(seed: int, duration: float) -> Schedule:
    """Odometry every 1/30 s (0-3 ms late), scans every 200 ms (+-1 ms) from 50-250 ms in,
    every stamp within `duration` seconds of the start."""
    if not np.isfinite(duration) or duration < 0.3:
        msg = f"duration {duration:g} s is too short for one scan; give at least 0.3 s"
        raise SimError(msg)
    start_ns = EPOCH_NS + int(stream(seed, "start").integers(0, 3_600_000)) * _MS
    limit = round(duration * 1e9)
    period = round(1e9 / laser.LDS_01.rate_hz)
    first = int(stream(seed, "scan_phase").integers(50, 250)) * _MS
    scans = (limit - first - _MS) // period + 1
    scan_jitter = stream(seed, "scan_jitter").integers(-1_000_000, 1_000_001, scans)
    scan_ns = start_ns + first + np.arange(scans) * period + scan_jitter
    ticks = np.arange(int(np.ceil(duration * ODOM_RATE_HZ)))
    odom_jitter = stream(seed, "odom_jitter").integers(0, 3_000_000, len(ticks))
    odom_ns = start_ns + np.round(ticks * (1e9 / ODOM_RATE_HZ)).astype(np.int64) + odom_jitter
    keep = odom_ns - start_ns < limit
    return Schedule(start_ns, scan_ns.astype(np.int64), odom_ns[keep])


@dataclass(frozen=True)
class Trajectories:
    """The true states and the odometry's at the odometry stamps."""

    truth: States
    odom: States


def trajectories(
    scenario: Scenario, schedule: Schedule, drift: odometry.DriftModel
) -> Trajectories:
    """The true and the odometry states at `schedule.odom_ns`."""
    truth = scenario.drive.sample(schedule.seconds(schedule.odom_ns))
    odom = odometry.wheel_odometry(truth, drift, stream(scenario.seed, "odometry"))
    return Trajectories(truth, odom)


def drift_model(drift: float) -> odometry.DriftModel:
    """The kit's default drift scaled by `drift` (1: the default, 0: perfect odometry)."""
    return odometry.DEFAULT_DRIFT.scaled(drift)


def berkeley_records(
    scenario: Scenario,
    duration: float | None = None,
    drift: float = 1.0,
    progress: Progress | None = None,
    lidar: Lidar = "lds01",
) -> list[Record]:
    """Every message of the recording as (topic, record time ns, message), in record order;
    `duration` None records the whole drive (`Scenario.default_duration`)."""
    seed = scenario.seed
    if duration is None:
        duration = scenario.default_duration
    if lidar not in LIDARS:
        msg = f"unknown lidar {lidar!r}; use one of {', '.join(LIDARS)}"
        raise SimError(msg)
    schedule = berkeley_schedule(seed, duration)
    paths = trajectories(scenario, schedule, drift_model(drift))
    scans = (
        _lds01_scans(scenario, schedule, progress)
        if lidar == "lds01"
        else _lds02_scans(scenario, schedule, duration, progress)
    )
    n_odom = len(schedule.odom_ns)
    lat_odom = stream(seed, "lat_odom").integers(1 * _MS, 5 * _MS, n_odom)
    lat_tf = lat_odom + stream(seed, "lat_tf").integers(50_000, 500_000, n_odom)
    lat_truth = stream(seed, "lat_truth").integers(500_000, 2 * _MS, n_odom)
    start = schedule.start_ns
    records: list[tuple[int, int, Record]] = [
        (start, 0, ("/tf_static", start, messages.static_tf(start)))
    ]
    records += [(at, 1, ("/scan", at, scan)) for at, scan in scans]
    odom, truth = paths.odom, paths.truth
    for k, ns in enumerate(schedule.odom_ns.tolist()):
        pose = (float(odom.x[k]), float(odom.y[k]), float(odom.yaw[k]))
        twist = (float(odom.v[k]), float(odom.w[k]))
        at = ns + int(lat_odom[k])
        msg = messages.odometry(k, ns, pose, twist, messages.NO_COVARIANCE)
        records.append((at, 2, ("/odom", at, msg)))
        at = ns + int(lat_tf[k])
        records.append((at, 3, ("/tf", at, messages.odom_tf(k, ns, pose))))
        if k % TRUTH_EVERY == 0:
            true_pose = (float(truth.x[k]), float(truth.y[k]), float(truth.yaw[k]))
            true_twist = (float(truth.v[k]), float(truth.w[k]))
            at = ns + int(lat_truth[k])
            msg = messages.odometry(
                k // TRUTH_EVERY, ns, true_pose, true_twist, messages.NO_COVARIANCE
            )
            records.append((at, 4, ("/ground_truth", at, msg)))
    records.sort(key=lambda r: (r[0], r[1]))
    return [r[2] for r in records]


def _lds01_scans(
    scenario: Scenario, schedule: Schedule, progress: Progress | None
) -> list[tuple[int, Any]]:
    """(record time, LaserScan) of the LDS-01: stamped when the revolution starts, recorded once
    the driver has read it over the serial line."""
    model = laser.LDS_01
    ranges = _scan_ranges(scenario, schedule, model, progress)
    stamps = schedule.scan_ns.tolist()
    lat = SCAN_READOUT_NS + stream(scenario.seed, "lat_scan").integers(
        1 * _MS, 8 * _MS, len(stamps)
    )
    return [
        (ns + int(lat[j]), messages.laser_scan(j, ns, model, ranges[j]))
        for j, ns in enumerate(stamps)
    ]


def _lds02_scans(
    scenario: Scenario, schedule: Schedule, duration: float, progress: Progress | None
) -> list[tuple[int, Any]]:
    """(record time, LaserScan) of the LDS-02: one a revolution, stamped by ld08_driver's 100 Hz
    loop after the revolution is in (`node->now()`), recorded 0.5-2 ms later. Every point is
    measured from the laser's true pose at the stamp; the LDS-02 sits where the LDS-01 does."""
    seed = scenario.seed
    revs = lds02.revolutions(
        duration, stream(seed, "lds02_spin"), float(stream(seed, "lds02_phase").random())
    )
    points = lds02.point_stream(revs)
    frames = lds02.driver_frames(points, revs)
    poll = stream(seed, "lds02_poll").integers(0, 10 * _MS, len(frames))
    stamps = [round(f.ready * 1e9) + int(poll[k]) for k, (f, _) in enumerate(frames)]
    limit = round(duration * 1e9)
    kept = [(f, idx, ns) for (f, idx), ns in zip(frames, stamps, strict=True) if 0 <= ns < limit]
    robot = scenario.drive.sample(np.array([ns for _, _, ns in kept]) / 1e9)
    ox, oy, _ = laser.LDS_01.offset
    c, s = np.cos(robot.yaw), np.sin(robot.yaw)
    noise, dropouts = stream(seed, "lds02_noise"), stream(seed, "lds02_dropout")
    latency = stream(seed, "lds02_latency").integers(500_000, 2 * _MS, len(kept))
    scans = []
    for j, (frame, idx, ns) in enumerate(kept):
        origin = np.array([robot.x[j] + ox * c[j] - oy * s[j], robot.y[j] + ox * s[j] + oy * c[j]])
        distance, confidence, survives = lds02.measure(
            origin,
            float(robot.yaw[j]),
            points.true[idx],
            scenario.world,
            noise=noise,
            dropouts=dropouts,
        )
        done, ranges, intensities = lds02.to_laserscan(
            frame, points.reported[idx][survives], distance[survives], confidence[survives]
        )
        stamp = schedule.start_ns + ns
        msg = messages.laser_scan(j, stamp, done, ranges, intensities)
        scans.append((stamp + int(latency[j]), msg))
        if progress is not None and j % 50 == 0:
            progress(0.5 * j / len(kept))
    return scans


def _scan_ranges(
    scenario: Scenario, schedule: Schedule, model: laser.LaserModel, progress: Progress | None
) -> np.ndarray:
    robot = scenario.drive.sample(schedule.seconds(schedule.scan_ns))
    ox, oy, _ = model.offset
    c, s = np.cos(robot.yaw), np.sin(robot.yaw)
    origins = np.stack([robot.x + ox * c - oy * s, robot.y + ox * s + oy * c], axis=1)
    angles = model.angles()[None, :] + robot.yaw[:, None]
    noise, dropouts = stream(scenario.seed, "noise"), stream(scenario.seed, "dropout")
    out = np.empty((len(origins), model.beams), dtype=np.float32)
    chunk = 50
    for lo in range(0, len(origins), chunk):
        hi = lo + chunk
        dist = laser.cast(origins[lo:hi], angles[lo:hi], scenario.world)
        out[lo:hi] = laser.measure(dist, model, noise, dropouts)
        if progress is not None:
            progress(0.5 * min(hi, len(origins)) / len(origins))
    return out


@dataclass(frozen=True)
class DriftSummary:
    """How far the odometry ended up from the truth: metres and degrees, at the end and at
    worst over the recording."""

    final_position: float
    max_position: float
    final_heading: float
    max_heading: float


def drift_summary(paths: Trajectories) -> DriftSummary:
    """The odometry's position and heading errors against the truth."""
    position = np.hypot(paths.odom.x - paths.truth.x, paths.odom.y - paths.truth.y)
    heading = np.degrees(np.abs(np.angle(np.exp(1j * (paths.odom.yaw - paths.truth.yaw)))))
    return DriftSummary(
        float(position[-1]), float(position.max()), float(heading[-1]), float(heading.max())
    )


@dataclass(frozen=True)
class RecordSummary:
    """What a recording wrote: the bag, its topics with type and message count, the drift."""

    path: Path
    seed: int
    duration: float
    drift: float
    topics: dict[str, tuple[str, int]]
    errors: DriftSummary
    lidar: Lidar = "lds01"


def record_berkeley_bag(
    seed: int,
    out_path: str | Path,
    fmt: BagFormat = "ros1",
    *,
    duration: float | None = None,
    drift: float = 1.0,
    progress: Progress | None = None,
    scenario: Scenario | None = None,
    ros: int = 1,
    lidar: Lidar = "lds01",
) -> RecordSummary:
    """Record the lab-room drive of `seed` to a new bag at `out_path` (`duration` None: the
    whole drive; `drift` scales the default odometry errors, 0 for perfect odometry). A
    `scenario` made by `berkeley_scenario(seed)` already saves planning the drive again.
    `ros=2` records as Humble does (`fmt` "sqlite3" or "mcap", the offered QoS profiles);
    `lidar="lds02"` needs it."""
    _check_ros(ros, fmt, lidar)
    if scenario is None or scenario.seed != seed:
        scenario = berkeley_scenario(seed)
    if duration is None:
        duration = scenario.default_duration
    records = berkeley_records(scenario, duration, drift, progress, lidar)
    counts = dict.fromkeys(BERKELEY_TOPICS, 0)
    for topic, _, _ in records:
        counts[topic] += 1

    def reporting() -> Iterator[Record]:
        for i, record in enumerate(records):
            if progress is not None and i % 500 == 0:
                progress(0.5 + 0.5 * i / len(records))
            yield record

    qos = HUMBLE_QOS if ros == 2 else None
    path = write_bag(out_path, reporting(), fmt, latched=["/tf_static"], qos=qos)
    if progress is not None:
        progress(1.0)
    schedule = berkeley_schedule(seed, duration)
    errors = drift_summary(trajectories(scenario, schedule, drift_model(drift)))
    return RecordSummary(
        path=path,
        seed=int(seed),
        duration=float(duration),
        drift=float(drift),
        topics={t: (BERKELEY_TOPICS[t], counts[t]) for t in BERKELEY_TOPICS},
        errors=errors,
        lidar=lidar,
    )


def _check_ros(ros: int, fmt: BagFormat, lidar: Lidar) -> None:
    if ros not in (1, 2):
        msg = f"ROS {ros} is not a ROS this kit records; use 1 or 2"
        raise SimError(msg)
    if ros == 2 and fmt == "ros1":
        msg = "a ROS 2 recording is a rosbag2: give the storage, sqlite3 or mcap"
        raise SimError(msg)
    if lidar == "lds02" and ros != 2:
        msg = "the LDS-02 is recorded as the ROS 2 ld08_driver reports it: give ROS 2"
        raise SimError(msg)


def save_preview(
    path: str | Path, scenario: Scenario, duration: float | None = None, drift: float = 1.0
) -> Path:
    """A PNG of the lab room with the true path (blue) and the odometry's (red), both from the
    start (circled); 60 pixels a metre over [-7, 7] m squared."""
    if duration is None:
        duration = scenario.default_duration
    paths = trajectories(scenario, berkeley_schedule(scenario.seed, duration), drift_model(drift))
    image = preview.world_preview(
        scenario.world, [paths.truth.xy, paths.odom.xy], extent=7.0, px_per_m=60.0
    )
    path = Path(path)
    image.save(path, format="PNG")
    return path
