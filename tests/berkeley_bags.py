"""Small hand-made bags of the Berkeley lab: TurtleBot3 TF tree, LDS-01-like scans, known poses."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from occugrid import bags
from occugrid.msgs import LaserScan, Time
from occugrid.sim.messages import BURGER_STATIC, odom_tf, static_tf

SEC = 1_000_000_000
LDS_BEAMS = 360
SCAN_X = BURGER_STATIC[1][2][0]  # base_scan behind base_link on the Burger


def f32(value: float) -> float:
    """A value as a float32 field of a real bag carries it."""
    return float(np.float32(value))


def scan(
    stamp_ns: int,
    ranges: Sequence[float],
    angle_min: float = 0.0,
    angle_increment: float = 2 * math.pi / LDS_BEAMS,
    seq: int = 0,
) -> LaserScan:
    msg = LaserScan()
    msg.header.seq = seq
    msg.header.stamp = Time(0, stamp_ns)
    msg.header.frame_id = "base_scan"
    msg.angle_min = f32(angle_min)
    msg.angle_increment = f32(angle_increment)
    msg.angle_max = f32(angle_min + angle_increment * (len(ranges) - 1))
    msg.range_min = f32(0.12)
    msg.range_max = f32(3.5)
    msg.scan_time = f32(0.2)
    msg.ranges = [f32(r) for r in ranges]
    msg.intensities = []
    return msg


def still_records(
    pose: tuple[float, float, float], scans: Iterable[LaserScan], start_ns: int = SEC
) -> list[tuple[str, int, object]]:
    """A robot standing at `pose` (x, y, yaw of base_footprint in odom): /tf_static first, then
    for each scan an odometry transform 10 ms before it."""
    records: list[tuple[str, int, object]] = [("/tf_static", start_ns, static_tf(start_ns))]
    t = start_ns
    for k, msg in enumerate(scans):
        t += SEC // 5
        records.append(("/tf", t - 10_000_000, odom_tf(0, t - 10_000_000, pose)))
        msg.header.stamp = Time(0, t)
        msg.header.seq = k
        records.append(("/scan", t, msg))
    return records


def room_ranges(
    x: float,
    y: float,
    yaw: float,
    half: float = 2.0,
    *,
    beams: int = LDS_BEAMS,
    angle_min: float = 0.0,
    step: float | None = None,
) -> list[float]:
    """LDS-01 ranges from (x, y) heading `yaw` inside a square room |x|, |y| < half with a
    0.6 m box at (0.9, -0.7); beyond 3.5 m the sensor reads 0.0 (no return). The beams are
    `angle_min + i * step` (default: the LDS-01's 360 over a turn)."""
    step = f32(2 * math.pi / LDS_BEAMS) if step is None else step
    angles = yaw + angle_min + np.arange(beams) * step
    dx, dy = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (half - x) / dx, np.where(dx < 0, (-half - x) / dx, np.inf))
        ty = np.where(dy > 0, (half - y) / dy, np.where(dy < 0, (-half - y) / dy, np.inf))
        best = np.minimum(tx, ty)
        lo, hi = np.array([0.6, -1.0]), np.array([1.2, -0.4])
        t1 = (lo[0] - x) / dx, (lo[1] - y) / dy
        t2 = (hi[0] - x) / dx, (hi[1] - y) / dy
        near = np.maximum(np.minimum(t1[0], t2[0]), np.minimum(t1[1], t2[1]))
        far = np.minimum(np.maximum(t1[0], t2[0]), np.maximum(t1[1], t2[1]))
    box = (near <= far) & (near > 0)
    best = np.where(box, np.minimum(best, near), best)
    return np.where(best > 3.5, 0.0, best).tolist()


def drive_records(steps: int = 25, start_ns: int = SEC) -> list[tuple[str, int, object]]:
    """The robot drives a slow arc through the room: odometry at 30 Hz, scans at 5 Hz, each
    scan taken from the pose of the last odometry before it."""
    records: list[tuple[str, int, object]] = [("/tf_static", start_ns, static_tf(start_ns))]
    period = SEC // 30
    t, k = start_ns, 0
    pose = (-1.0, -0.5, 0.3)
    for i in range(steps * 6):
        t = start_ns + (i + 1) * period
        s = i / (steps * 6)
        pose = (-1.0 + 1.6 * s, -0.5 + 1.2 * s * s, 0.3 + 2.5 * s)
        records.append(("/tf", t, odom_tf(0, t, pose)))
        if i % 6 == 5:
            bx = pose[0] + SCAN_X * math.cos(pose[2])
            by = pose[1] + SCAN_X * math.sin(pose[2])
            records.append(
                ("/scan", t + 1_000_000, scan(t + 1_000_000, room_ranges(bx, by, pose[2]), seq=k))
            )
            k += 1
    return records


def write(path: Path, records: list[tuple[str, int, object]], fmt: str = "ros1") -> Path:
    return bags.write_bag(path, records, fmt, latched=["/tf_static"])  # type: ignore[arg-type]
