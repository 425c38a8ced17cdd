"""Scan/odometry pairing: the nearest odometry by header stamp, skipped beyond 0.01 s."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from occugrid.assignments.kth import read_pairs
from occugrid.replay import nearest_within


def test_nearest_picks_the_closest_stamp_either_side() -> None:
    odom = np.array([0, 33, 66, 100])
    assert nearest_within(odom, np.array([10, 20, 60, 99]), 50).tolist() == [0, 1, 2, 3]


def test_nearest_tie_goes_to_the_earlier_stamp() -> None:
    assert nearest_within(np.array([0, 10]), np.array([5]), 5).tolist() == [0]


def test_beyond_tolerance_is_minus_one_and_the_bound_is_inclusive() -> None:
    odom = np.array([1_000_000_000])
    scans = np.array([1_010_000_000, 1_010_000_001, 989_999_999])
    assert nearest_within(odom, scans, 10_000_000).tolist() == [0, -1, -1]


def test_no_odometry_at_all_skips_everything() -> None:
    assert nearest_within(np.array([], dtype=np.int64), np.array([1, 2]), 10).tolist() == [-1, -1]


def test_scan_without_odometry_within_10ms_is_skipped(tiny_bag: Path) -> None:
    pairs, skipped = read_pairs(tiny_bag)
    assert skipped == 1
    assert [scan.header.seq for scan, _ in pairs] == [1, 2]
    assert [odom.header.stamp.to_nsec() for _, odom in pairs] == [5_099_999_999, 5_199_999_998]
    assert [odom.pose.pose.position.x for _, odom in pairs] == [0.01 * 3, 0.01 * 6]
