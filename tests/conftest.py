"""Shared fixtures: small hand-made bags written with the kit's own writer; the `heavy` marker."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from occugrid import bags
from occugrid.msgs import LaserScan, Odometry, Time

# The modules that grade or map whole bags end to end, many sandboxed runs each: about 1,200 of
# the 1,500 s the suite's part not marked slow took on Python 3.10 with both cores loaded. What
# they run is the same code on every Python; the rest of the suite (the ROS stand-ins, launch
# files, bags, the sandbox, single runs: about 3 minutes there) is the part CI runs on each other
# Python (`-m "not slow and not heavy"`, `.ci/run`).
HEAVY_MODULES = frozenset(
    {
        "test_berkeley_correct_maps",
        "test_berkeley_ros2_reference",
        "test_berkeley_ros2_run",
        "test_berkeley_ros2_submissions",
        "test_check",
        "test_check_berkeley",
        "test_class_page",
        "test_conformance_ros1",
        "test_correct_maps",
        "test_docs",
        "test_grade_berkeley",
        "test_grade_berkeley_launch",  # issue 17: packages graded with their own launch files
        "test_grade_berkeley_ros2",
        "test_grade_berkeley_ros2_submissions",
        "test_grade_all_executors",  # a small class on local, Dask and a single-node Slurm
        "test_grade_kth",
        "test_gradescope_berkeley",
        "test_kth_hints",
        "test_notebooks",
        "test_prairielearn",
        # the replay viewer: grades short bags, then a real browser opens the pages
        "test_viewer",
        "test_viewer_berkeley",  # checks two short Berkeley drives, then the pages in a browser
    }
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.stem in HEAVY_MODULES:
            item.add_marker(pytest.mark.heavy)


def make_scan(stamp_ns: int, ranges: list[float], seq: int = 0) -> LaserScan:
    scan = LaserScan()
    scan.header.seq = seq
    scan.header.stamp = Time(0, stamp_ns)
    scan.header.frame_id = "base_scan"
    # float32 fields carry float32 values, as in a real bag
    scan.angle_min = 0.0
    scan.angle_max = float(np.float32(2 * math.pi))
    scan.angle_increment = float(np.float32(2 * math.pi / 89))
    scan.range_min = float(np.float32(0.12))
    scan.range_max = 3.5
    scan.ranges = list(ranges)
    return scan


def make_odom(stamp_ns: int, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> Odometry:
    odom = Odometry()
    odom.header.stamp = Time(0, stamp_ns)
    odom.header.frame_id = "odom"
    odom.child_frame_id = "base_footprint"
    odom.pose.pose.position.x = x
    odom.pose.pose.position.y = y
    odom.pose.pose.orientation.z = math.sin(yaw / 2)
    odom.pose.pose.orientation.w = math.cos(yaw / 2)
    return odom


@pytest.fixture
def tiny_records() -> list[tuple[str, int, object]]:
    """Odometry at 30 Hz from 5 s; three scans, the first 13.3 ms away from any odometry, the
    others 2 and 3 ms after one."""
    records: list[tuple[str, int, object]] = []
    base = 5_000_000_000
    for k in range(9):
        t = base + k * 33_333_333
        records.append(("/odom", t, make_odom(t, x=0.01 * k)))
    for k, t in enumerate((5_020_000_000, 5_102_000_000, 5_203_000_000)):
        records.append(("/scan", t, make_scan(t, [1.0] * 89 + [math.inf], seq=k)))
    records.sort(key=lambda r: r[1])
    return records


@pytest.fixture
def tiny_bag(tmp_path: Path, tiny_records: list[tuple[str, int, object]]) -> Path:
    return bags.write_bag(tmp_path / "tiny.bag", tiny_records)
