"""TF: the buffer remembers the frame path of a lookup and works it out again when the tree
changes (a new frame, a frame given another parent, clear), never answering from a stale path."""

from __future__ import annotations

import pytest

from occugrid.ros.tfbuffer import ConnectivityException, LookupException, TransformBuffer

SEC = 1_000_000_000
STILL = (0.0, 0.0, 0.0, 1.0)


def robot() -> TransformBuffer:
    """odom -> base_footprint (odometry at 1 s and 2 s) -> base_scan, translations only (so
    every composed value is exact)."""
    buf = TransformBuffer()
    buf.set_transform("odom", "base_footprint", 1 * SEC, (1.0, 2.0, 0.0), STILL)
    buf.set_transform("odom", "base_footprint", 2 * SEC, (3.0, 2.0, 0.0), STILL)
    buf.set_transform("base_footprint", "base_scan", 0, (0.0, 0.0, 0.25), STILL, static=True)
    return buf


def test_repeated_lookup_reuses_the_frame_path(monkeypatch: pytest.MonkeyPatch) -> None:
    buf = robot()
    assert buf.lookup("odom", "base_scan", 1 * SEC).translation.tolist() == [1.0, 2.0, 0.25]

    def no_walk(frame: str, stamp: int | None) -> list[str]:
        raise AssertionError("the path was worked out again")

    monkeypatch.setattr(buf, "_chain", no_walk)
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [3.0, 2.0, 0.25]
    assert buf.lookup("odom", "base_scan", 2 * SEC).stamp == 2 * SEC


def test_new_frame_between_two_frames_gives_the_new_path() -> None:
    buf = robot()
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [3.0, 2.0, 0.25]
    # base_link arrives, and the scanner is mounted on it from now on
    buf.set_transform("base_footprint", "base_link", 0, (0.0, 0.0, 0.5), STILL, static=True)
    buf.set_transform("base_link", "base_scan", 0, (0.25, 0.0, 0.25), STILL, static=True)
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [3.25, 2.0, 0.75]
    assert buf.lookup("base_link", "base_scan", 0).translation.tolist() == [0.25, 0.0, 0.25]


def test_static_frame_moved_to_another_parent_gives_the_new_path() -> None:
    buf = robot()
    buf.set_transform("base_footprint", "base_link", 0, (0.0, 0.0, 0.5), STILL, static=True)
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [3.0, 2.0, 0.25]
    buf.set_transform("base_link", "base_scan", 0, (0.25, 0.0, 0.25), STILL, static=True)
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [3.25, 2.0, 0.75]


def test_frame_turned_from_dynamic_to_static_gives_the_new_path() -> None:
    buf = robot()
    buf.set_transform("odom", "map", 0, (0.0, 0.0, 1.0), STILL, static=True)
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [3.0, 2.0, 0.25]
    buf.set_transform("map", "base_footprint", 0, (0.5, 0.5, 0.0), STILL, static=True)
    t = buf.lookup("odom", "base_scan", 0)
    assert (t.translation.tolist(), t.stamp) == ([0.5, 0.5, 1.25], 0)


def test_new_root_frame_joins_two_trees() -> None:
    buf = robot()
    buf.set_transform("map", "dock", 0, (0.0, 5.0, 0.0), STILL, static=True)
    with pytest.raises(ConnectivityException):
        buf.lookup("dock", "base_scan", 0)
    with pytest.raises(LookupException):
        buf.lookup("world", "base_scan", 0)
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [3.0, 2.0, 0.25]
    buf.set_transform("map", "odom", 0, (10.0, 0.0, 0.0), STILL, static=True)
    assert buf.lookup("dock", "base_scan", 0).translation.tolist() == [13.0, -3.0, 0.25]
    assert buf.lookup("map", "base_scan", 0).translation.tolist() == [13.0, 2.0, 0.25]
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [3.0, 2.0, 0.25]


def test_frame_given_another_parent_is_looked_up_through_the_parent_of_the_time() -> None:
    buf = TransformBuffer()
    buf.set_transform("world", "odom", 0, (10.0, 0.0, 0.0), STILL, static=True)
    buf.set_transform("world", "map", 0, (0.0, 10.0, 0.0), STILL, static=True)
    buf.set_transform("odom", "base", 1 * SEC, (1.0, 0.0, 0.0), STILL)
    assert buf.lookup("world", "base", 0).translation.tolist() == [11.0, 0.0, 0.0]
    # from 2 s on, base is localized in the map instead
    buf.set_transform("map", "base", 2 * SEC, (2.0, 0.0, 0.0), STILL)
    assert buf.lookup("world", "base", 0).translation.tolist() == [2.0, 10.0, 0.0]
    assert buf.lookup("world", "base", 1 * SEC).translation.tolist() == [11.0, 0.0, 0.0]
    assert buf.lookup("world", "base", 2 * SEC).translation.tolist() == [2.0, 10.0, 0.0]
    assert buf.lookup("world", "base", 1 * SEC).translation.tolist() == [11.0, 0.0, 0.0]


def test_frame_whose_old_parent_fell_out_of_the_cache_has_one_path_again() -> None:
    buf = TransformBuffer(cache_time_ns=10 * SEC)
    buf.set_transform("world", "odom", 0, (10.0, 0.0, 0.0), STILL, static=True)
    buf.set_transform("world", "map", 0, (0.0, 10.0, 0.0), STILL, static=True)
    buf.set_transform("odom", "base", 1 * SEC, (1.0, 0.0, 0.0), STILL)
    buf.set_transform("map", "base", 2 * SEC, (2.0, 0.0, 0.0), STILL)
    buf.set_transform("map", "base", 20 * SEC, (4.0, 0.0, 0.0), STILL)  # 1 s and 2 s dropped
    assert buf.lookup("world", "base", 0).translation.tolist() == [4.0, 10.0, 0.0]
    buf.set_transform("odom", "base", 21 * SEC, (1.0, 0.0, 0.0), STILL)
    assert buf.lookup("world", "base", 0).translation.tolist() == [11.0, 0.0, 0.0]
    assert buf.lookup("world", "base", 20 * SEC).translation.tolist() == [4.0, 10.0, 0.0]


def test_clear_forgets_the_paths_of_dynamic_frames() -> None:
    buf = robot()
    buf.set_transform("odom", "map", 0, (0.0, 0.0, 1.0), STILL, static=True)
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [3.0, 2.0, 0.25]
    buf.clear()
    with pytest.raises(ConnectivityException):
        buf.lookup("odom", "base_scan", 0)  # base_footprint's parent went with its data
    buf.set_transform("map", "base_footprint", 5 * SEC, (1.0, 1.0, 0.0), STILL)
    assert buf.lookup("odom", "base_scan", 0).translation.tolist() == [1.0, 1.0, 1.25]
