"""The Berkeley grader's own inputs: the bags, launch files and overrides of each check it runs.

Checkpoint 1 runs the node on a tiny bag (`/scan` and `/scan_alt`, an extra `map -> odom` frame)
with the lab's launch defaults, with every arg overridden on the command line, and with launch
files that leave out one parameter each. Checkpoint 2 runs hand-made scans of a robot standing
still on a 40 x 40 grid of 0.2 m voxels: every ray runs along a voxel row or column through the
voxel centres, or at 45 degrees half a voxel off the corners, so that every way of walking a ray
the handout allows (the exact traversal, or `numpy.arange` steps up to half a voxel) passes the
same voxels and the maps agree exactly. The ranges are 0.02 m past a multiple of the voxel
size: the walk's last step before the sensor then lands inside the sensor's voxel, never on its
edge. The downsampling check casts rays that each end in a voxel of their own.

This module only writes files; it never runs or grades anything.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from occugrid import bags
from occugrid.msgs import LaserScan, Time
from occugrid.sim.messages import BURGER_STATIC, odom_tf, static_tf

SEC = 1_000_000_000
SCAN_PERIOD = SEC // 5
RANGE_MIN = 0.12
RANGE_MAX = 3.5

# Checkpoint 1: every arg of demo.launch changed at once; the bag has /scan_alt and a map frame.
PARAMETER_OVERRIDES = {
    "random_downsample": "0.5",
    "x_num": "50",
    "y_num": "40",
    "x_min": "-5.0",
    "x_max": "7.5",
    "y_min": "-6.0",
    "y_max": "4.0",
    "occupied_update": "0.8",
    "occupied_threshold": "0.95",
    "free_update": "0.4",
    "free_threshold": "0.05",
    "sensor_topic": "/scan_alt",
    "vis_topic": "/vis/alt",
    "sensor_frame": "base_footprint",
    "fixed_frame": "map",
}
PARAMETER_BAG_SCANS = {"/scan": 2, "/scan_alt": 3}
# one per TODO of LoadParameters, and one the skeleton reads already
MISSING_PARAMETERS = ("x/num", "y/max", "update/free_threshold", "topics/sensor", "frames/fixed")

# Checkpoint 2: 40 x 40 voxels of 0.2 m, the origin at the centre of voxel (20, 20); every ray
# kept. A robot at the origin facing +x casts the same rays whether or not its pose is used, so
# only the scans that test the pose fail when it is not.
GRID = {"x_num": 40, "y_num": 40, "x_min": -4.1, "x_max": 3.9, "y_min": -4.1, "y_max": 3.9}
SCENARIO_OVERRIDES = {**{k: repr(v) for k, v in GRID.items()}, "random_downsample": "1.0"}
RESOLUTION = 0.2


def voxel_coordinate(u: float) -> float:
    """The x (or y: the grid is square) at `u` voxels from the grid's edge; voxel ii's centre
    is at u = ii + 0.5."""
    return GRID["x_min"] + u * RESOLUTION


@dataclass(frozen=True)
class Sweep:
    """One LaserScan: its first angle and increment (sensor frame) and its ranges."""

    ranges: tuple[float, ...]
    angle_min: float = 0.0
    angle_increment: float = math.pi / 2


@dataclass(frozen=True)
class Scenario:
    """A robot standing at `pose` (x, y, yaw of base_footprint in odom) taking `sweeps` in turn."""

    name: str
    title: str
    checks: str
    hint: str
    pose: tuple[float, float, float]
    sweeps: tuple[Sweep, ...]


NAN = float("nan")
CENTRE = (0.0, 0.0, 0.0)
SCENARIOS = (
    Scenario(
        "ray_along_x",
        "one ray along +x",
        "a 2.02 m ray from the robot at the origin (the centre of voxel (20, 20)): voxel "
        "(30, 20) occupied once, the ten voxels before it free once each",
        "Walk back from the scan point to the sensor; give the voxel of the scan point "
        "+occupied_update and every other voxel the ray passes +free_update, each once.",
        CENTRE,
        (Sweep((2.02,)),),
    ),
    Scenario(
        "ray_at_45_degrees",
        "one ray at 45 degrees",
        "a ray at 45 degrees from the robot at (0.02, -0.08), half a voxel off the voxel corners: "
        "a staircase of voxels",
        "Step along the ray from the sensor's position (x, y) with cos and sin of its angle "
        "yaw + angle_min + idx * angle_increment, in steps of at most half a voxel.",
        (voxel_coordinate(20.6), voxel_coordinate(20.1), 0.0),
        (Sweep((8.15 * RESOLUTION * math.sqrt(2.0),), angle_min=math.pi / 4),),
    ),
    Scenario(
        "rotated_robot",
        "a rotated robot away from the origin",
        "the robot at (-1.2, 0.4) facing +y (yaw 90 degrees): beam 0 goes along +y, beam 1 "
        "along -x",
        "Cast each ray from the sensor's position (the transform's translation) at the angle "
        "yaw + angle_min + idx * angle_increment, yaw from euler_from_quaternion.",
        (voxel_coordinate(14.5), voxel_coordinate(22.5), math.pi / 2),
        (Sweep((1.42, 1.02)),),
    ),
    Scenario(
        "saturation",
        "hits and misses until saturation",
        "8 scans ending in voxel (15, 20), then 6 ending 3 voxels further: the hits stop at "
        "occupied_threshold, the misses at free_threshold, clamped after every update",
        "Clamp after every update: min(occupied_threshold, l + occupied_update) for the scan "
        "point's voxel, max(free_threshold, l + free_update) for the others.",
        CENTRE,
        tuple(Sweep((1.02,), angle_min=math.pi) for _ in range(8))
        + tuple(Sweep((1.62,), angle_min=math.pi) for _ in range(6)),
    ),
    Scenario(
        "two_rays_same_voxels",
        "two rays through the same voxels",
        "two rays 0.005 rad apart along +y through the same six voxels: each ray updates each "
        "voxel once, so every voxel gets two updates",
        "Only each voxel once per ray: the set of voxels already updated starts empty for every "
        "ray, not once per scan.",
        CENTRE,
        (Sweep((1.02, 1.02), angle_min=math.pi / 2, angle_increment=0.005),),
    ),
    Scenario(
        "nan_rays",
        "NaN ranges are ignored",
        "three NaN ranges, then the ray of 'one ray along +x'",
        "Skip a ray whose range is NaN (np.isnan(r)) before using it.",
        CENTRE,
        (Sweep((NAN, NAN, NAN, 2.02), angle_min=math.pi / 2),),
    ),
    Scenario(
        "beyond_range_max",
        "ranges beyond range_max are ignored",
        "ranges 5.0, inf and 3.6 (range_max 3.5), then the ray of 'one ray along +x'",
        "Skip a ray with r > msg.range_max: it is not a measurement.",
        CENTRE,
        (Sweep((5.0, math.inf, 3.6, 2.02), angle_min=math.pi / 2),),
    ),
    Scenario(
        "below_range_min",
        "ranges below range_min are ignored",
        "ranges 0.0 (the LDS-01's no return), 0.05 and 0.11 (range_min 0.12), then the ray of "
        "'one ray along +x'",
        "Skip a ray with r < msg.range_min (the LDS-01 reads 0.0 for no return).",
        CENTRE,
        (Sweep((0.0, 0.05, 0.11, 2.02), angle_min=math.pi / 2),),
    ),
)

# The downsampling check: rays that each end in a voxel of their own (3.4 m long, 3 degrees
# apart on a grid of 0.1 m voxels: the ends are 0.178 m apart, more than a voxel's diagonal,
# and no ray passes another's end voxel), from the origin so that the pose does not matter.
DOWNSAMPLE_FRACTION = 0.3
DOWNSAMPLE_BEAMS = 120
DOWNSAMPLE_SCANS = 4  # 4 hits stay below occupied_threshold: an end voxel counts its hits
DOWNSAMPLE_RANGE = 3.4
DOWNSAMPLE_GRID = {"x_num": 80, "y_num": 80, "x_min": -4.0, "x_max": 4.0, "y_min": -4.0,
                   "y_max": 4.0}  # fmt: skip
DOWNSAMPLE_OVERRIDES = {
    **{k: repr(v) for k, v in DOWNSAMPLE_GRID.items()},
    "random_downsample": repr(DOWNSAMPLE_FRACTION),
}
DOWNSAMPLE = Scenario(
    "downsampling",
    "random_downsample honoured",
    f"random_downsample {DOWNSAMPLE_FRACTION}: {DOWNSAMPLE_SCANS} scans of "
    f"{DOWNSAMPLE_BEAMS} rays, each ending in a voxel of its own",
    "Keep a ray only when np.random.rand() <= random_downsample (skip it when greater), one "
    "draw per ray.",
    (0.0, 0.0, 0.0),
    tuple(
        Sweep(
            (DOWNSAMPLE_RANGE,) * DOWNSAMPLE_BEAMS, angle_increment=2 * math.pi / DOWNSAMPLE_BEAMS
        )
        for _ in range(DOWNSAMPLE_SCANS)
    ),
)


def _f32(value: float) -> float:
    """A value as a float32 field of a bag carries it."""
    return float(np.float32(value))


def _scan(stamp: int, seq: int, sweep: Sweep) -> LaserScan:
    msg = LaserScan()
    msg.header.seq = seq
    msg.header.stamp = Time(0, stamp)
    msg.header.frame_id = "base_scan"
    msg.angle_min = _f32(sweep.angle_min)
    msg.angle_increment = _f32(sweep.angle_increment)
    msg.angle_max = _f32(sweep.angle_min + sweep.angle_increment * (len(sweep.ranges) - 1))
    msg.range_min = _f32(RANGE_MIN)
    msg.range_max = _f32(RANGE_MAX)
    msg.scan_time = _f32(0.2)
    msg.ranges = [_f32(r) for r in sweep.ranges]
    msg.intensities = []
    return msg


def _still(
    pose: tuple[float, float, float], scans: Sequence[tuple[str, Sweep]]
) -> list[tuple[str, int, object]]:
    """/tf_static first, then per scan an odometry transform 10 ms before it."""
    static = static_tf(SEC, (*BURGER_STATIC, ("map", "odom", (0.0, 0.0, 0.0))))
    records: list[tuple[str, int, object]] = [("/tf_static", SEC, static)]
    seqs: dict[str, int] = {}
    for k, (topic, sweep) in enumerate(scans):
        t = SEC + (k + 1) * SCAN_PERIOD
        before = t - SEC // 100
        records.append(("/tf", before, odom_tf(0, before, pose)))
        seqs[topic] = seqs.get(topic, -1) + 1
        records.append((topic, t, _scan(t, seqs[topic], sweep)))
    return records


def write_scenario_bag(scenario: Scenario, path: Path) -> Path:
    """The bag of one scenario: the robot standing still, one /scan per sweep."""
    records = _still(scenario.pose, [("/scan", s) for s in scenario.sweeps])
    return bags.write_bag(path, records, latched=["/tf_static"])  # type: ignore[arg-type]


def write_parameter_bag(path: Path) -> Path:
    """Two scans on /scan and three on /scan_alt (the override's sensor topic), interleaved."""
    ring = Sweep((1.5,) * 36, angle_increment=2 * math.pi / 36)
    topics = ["/scan", "/scan_alt", "/scan_alt", "/scan", "/scan_alt"]
    assert {t: topics.count(t) for t in set(topics)} == PARAMETER_BAG_SCANS
    records = _still((0.5, -0.3, 0.2), [(t, ring) for t in topics])
    return bags.write_bag(path, records, latched=["/tf_static"])  # type: ignore[arg-type]


def write_launch_without(launch: Path, parameter: str, path: Path) -> Path:
    """A copy of `launch` whose mapper node lacks the `<param name=parameter>`."""
    root = ET.parse(launch).getroot()
    removed = 0
    for owner in root.iter():
        for child in list(owner):
            if child.tag == "param" and child.get("name") == parameter:
                owner.remove(child)
                removed += 1
    if removed != 1:
        msg = f"{launch} sets the parameter {parameter} {removed} times, expected once"
        raise ValueError(msg)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(ET.tostring(root, encoding="utf-8"))
    return path
