"""The Berkeley correct maps: `occugrid maps berkeley` makes them from the reference, --check
finds any change, and the committed ones are what the reference makes of the kit's bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from berkeley_bags import drive_records, write

from grader.berkeley.hints import MISTAKES
from grader.berkeley.scenarios import SCENARIOS
from grader.capture_validation import load_scan_replay
from occugrid.assignments.berkeley import run_berkeley
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / "bags" / "berkeley"
MAPS = ROOT / "correct_maps" / "berkeley"
REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"
SCENARIO_NAMES = [s.name for s in SCENARIOS]
shipped = pytest.mark.skipif(
    not (BAGS / "lab_room.bag").exists(), reason="the kit's Berkeley bags are not recorded yet"
)


def test_maps_are_written_and_a_changed_value_is_found(tmp_path: Path, capsys) -> None:
    bags = tmp_path / "bags"
    bags.mkdir()
    write(bags / "drive.bag", drive_records())
    out = tmp_path / "maps"
    assert main(["maps", "berkeley", "--bags", str(bags), "--out", str(out)]) == 0
    assert sorted(p.name for p in (out / "drive").iterdir()) == [
        "fine_map.png",
        "map.npy",
        "map.png",
        "replay.npz",  # the map after every scan, for the self-check's replay viewer
    ]
    assert sorted(p.name for p in (out / "scenarios").iterdir()) == sorted(
        f"{name}{suffix}" for name in SCENARIO_NAMES for suffix in (".npy", "_replay.npz")
    )
    grid = np.load(out / "drive" / "map.npy", allow_pickle=False)
    assert grid.shape == (25, 25) and np.count_nonzero(grid) == 42
    replay = load_scan_replay(out / "drive" / "replay.npz", grid)  # one part per scan
    assert replay.scans == 25 and np.array_equal(replay.state_after(24), grid)
    capsys.readouterr()
    check = ["maps", "berkeley", "--bags", str(bags), "--out", str(out), "--check"]
    assert main(check) == 0
    mistakes = out / "mistakes"
    assert capsys.readouterr().out.splitlines() == [
        *(
            f"{out / 'drive' / name}: same"
            for name in ("map.npy", "replay.npz", "map.png", "fine_map.png")
        ),
        *(
            f"{out / 'scenarios' / name}{suffix}: same"
            for name in SCENARIO_NAMES
            for suffix in (".npy", "_replay.npz")
        ),
        *(
            line
            for mistake in MISTAKES
            for line in (
                *(f"{mistakes / mistake / 'scenarios' / n}.npy: same" for n in SCENARIO_NAMES),
                f"{mistakes / mistake / 'drive' / 'map.npy'}: same",
            )
        ),
    ]
    # the sine and cosine swapped: the drive's map differs from the correct one
    swapped = np.load(mistakes / "SinCosSwapped" / "drive" / "map.npy", allow_pickle=False)
    assert swapped.shape == (25, 25) and np.count_nonzero(swapped != grid) > 10
    grid[3, 4] = 1.0
    np.save(out / "drive" / "map.npy", grid, allow_pickle=False)
    assert main(check) == 1
    assert f"{out / 'drive' / 'map.npy'}: 1 values differ" in capsys.readouterr().out


@shipped
def test_committed_maps_are_what_the_reference_makes(capsys) -> None:
    assert main(["maps", "berkeley", "--check"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines and all(line.endswith(": same") for line in lines)


@shipped
def test_the_mcap_recording_gives_the_same_map_as_the_ros1_bag() -> None:
    ros1 = np.load(MAPS / "lab_room" / "map.npy", allow_pickle=False)
    run = run_berkeley(BAGS / "lab_room_mcap", REFERENCE, overrides={"random_downsample": "1.0"})
    assert run.grid is not None
    assert np.array_equal(run.grid, ros1)


@shipped
def test_the_maps_show_the_room_and_the_drift() -> None:
    high, low = np.log(0.97 / (1 - 0.97)), np.log(0.03 / (1 - 0.03))
    maps = {
        n: np.load(MAPS / n / "map.npy", allow_pickle=False)
        for n in ("lab_room", "lab_room_nodrift")
    }
    for grid in maps.values():
        assert grid.shape == (25, 25) and grid.dtype == np.float64
        assert grid.min() >= low and grid.max() <= high
        assert grid[12, 12] == low  # the start, at the origin of odom: seen free every scan
        # the west wall's inner face at x = -3.5 m is in voxel column (10 - 3.5) / 0.8 -> 8
        assert np.count_nonzero(grid[8, 10:17] == high) >= 5
        assert not grid[:5].any() and not grid[:, :5].any()  # nothing beyond the room
    # the drift smears walls: the same drive gives another map
    assert np.count_nonzero(maps["lab_room"] != maps["lab_room_nodrift"]) > 10


def test_scenario_map_of_one_ray_along_x_is_one_hit_after_ten_misses() -> None:
    # The map `occugrid check berkeley` compares the first targeted scan with: the ray from the
    # centre of voxel (20, 20) ends in voxel (30, 20); logit(0.7) = 0.8473, logit(0.3) = -0.8473.
    grid = np.load(MAPS / "scenarios" / "ray_along_x.npy", allow_pickle=False)
    assert grid.shape == (40, 40)
    assert np.argwhere(grid != 0).tolist() == [[ii, 20] for ii in range(20, 31)]
    assert grid[30, 20] == pytest.approx(np.log(0.7 / 0.3), abs=1e-12)
    assert np.allclose(grid[20:30, 20], np.log(0.3 / 0.7), atol=1e-12)
