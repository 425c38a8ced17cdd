"""`occugrid run berkeley`: the lab's node run as roslaunch would, end to end on hand-made bags;
submissions as a package or a file; clear errors; the per-ray walk and the typical bugs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from berkeley_bags import drive_records, scan, still_records, write
from PIL import Image

from occugrid.assignments.berkeley import BerkeleyRun, run_berkeley
from occugrid.cli import main
from occugrid.errors import BagError, LaunchError, NodeError, SubmissionError

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"
REFERENCE_FILE = REFERENCE / "src" / "occupancy_grid_2d.py"
SUBMISSIONS = ROOT / "tests" / "submissions" / "berkeley"
ONE = {"random_downsample": "1.0"}
LAB_BAG = ROOT / "bags" / "berkeley" / "lab_room_nodrift.bag"
# A map agrees with the reference when, over the voxels either touched, at most 8 % have another
# sign and the mean |difference| is at most 0.45. Measured on the kit's two lab bags at 25 x 25
# and 100 x 100: the handout's walk with steps of 1/2 to 1/50 voxel stays within 5.9 % and 0.37
# (a step of a whole voxel reaches 9.3 % and 0.55); the bug variants have a mean of 0.50 (not
# once per ray, drift-free bag, 100 x 100, where only 7.2 % change sign) to thousands. The
# grader's single-ray checks catch the once-per-ray rule more sharply than any map tolerance.
SIGN_TOLERANCE, MEAN_TOLERANCE = 0.08, 0.45
OCCUPIED_THRESHOLD = float(np.log(0.97 / (1.0 - 0.97)))


@pytest.fixture(scope="module")
def drive_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write(tmp_path_factory.mktemp("bags") / "drive.bag", drive_records())


@pytest.fixture(scope="module")
def reference_run(drive_bag: Path) -> BerkeleyRun:
    return run_berkeley(drive_bag, REFERENCE, overrides=ONE)


def agreement(mine: np.ndarray, right: np.ndarray) -> tuple[float, float, float]:
    """Over the voxels either map touched: the fraction that differ, the fraction of another
    sign (occupied / free / unknown), and the mean absolute difference."""
    touched = (mine != 0) | (right != 0)
    diff = np.abs(mine - right)[touched]
    sign = np.sign(np.round(mine, 9)) != np.sign(np.round(right, 9))
    n = touched.sum()
    return float((diff > 1e-9).sum() / n), float(sign[touched].sum() / n), float(diff.mean())


def test_run_writes_every_file(drive_bag: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    argv = ["run", "berkeley", str(drive_bag), "--solution", str(REFERENCE), "--out", str(out)]
    assert main([*argv, "random_downsample:=1.0", "--animate"]) == 0
    grid = np.load(out / "map.npy", allow_pickle=False)
    assert grid.dtype == np.float64 and grid.shape == (25, 25)
    assert np.count_nonzero(grid) == 42
    with Image.open(out / "map.png") as image:
        assert image.size == (56 + 400 + 24, 34 + 400 + 96)
        # voxel (0, 0), bottom left, is unknown: mid grey
        assert image.convert("RGB").getpixel((56 + 8, 34 + 400 - 8)) == (128, 128, 128)
    with Image.open(out / "markers.png") as image:
        assert image.width == 600
    with Image.open(out / "map.gif") as gif:
        assert gif.n_frames == 25 and gif.size == (400, 400)
    log = (out / "node.log").read_text().splitlines()
    assert log == [
        "[REPLAY] 1 scan is stamped after the last /tf transform (at 6.000000 s): a lookup at "
        "time 0 gives it the last pose; one at the scan's stamp would raise tf2's "
        "ExtrapolationException",
        "[WARN] [1.201000] /mapper: /mapper/grid_map_2d: skipped 0 ranges > 3.500000 and 14 "
        "ranges < 0.120000 (no return) in a scan.",
    ]
    stats = json.loads((out / "stats.json").read_text())
    assert (stats["scans"], stats["markers"], stats["callback_errors"]) == (25, 625, 0)
    assert 0 < stats["visualize_seconds"] < stats["callback_seconds"] < stats["replay_seconds"]
    assert stats["from_the_lab"] == [] and stats["seed"] == 0
    printed = capsys.readouterr().out
    for name in ("map.npy", "map.png", "markers.png", "map.gif", "node.log", "stats.json"):
        assert f"wrote {out / name}" in printed


def test_the_markers_picture_shows_the_last_cube_list(reference_run: BerkeleyRun) -> None:
    marker = reference_run.marker
    assert marker is not None
    assert (marker.topic, marker.frame_id, marker.type) == ("/vis/map", "odom", 6)
    assert marker.scale == pytest.approx((0.8, 0.8, 0.01))
    assert marker.points.shape == (625, 3) and marker.colors.shape == (625, 4)
    assert reference_run.grid is not None
    p = 1.0 / (1.0 + np.exp(-reference_run.grid.ravel()))
    assert np.allclose(marker.colors[:, 0], p) and np.allclose(marker.colors[:, 2], 1 - p)


def test_ros1_and_mcap_bags_give_the_same_map(tmp_path: Path, reference_run: BerkeleyRun) -> None:
    mcap = write(tmp_path / "drive_mcap", drive_records(), fmt="mcap")
    run = run_berkeley(mcap, REFERENCE, overrides=ONE)
    assert run.grid is not None and reference_run.grid is not None
    assert np.array_equal(run.grid, reference_run.grid)
    assert run.scans == 25


def test_overrides_after_the_options_reach_the_node(drive_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    argv = ["run", "berkeley", str(drive_bag), "--out", str(out), "--solution", str(REFERENCE)]
    assert main([*argv, "x_num:=50", "y_min:=-5.0"]) == 0
    assert np.load(out / "map.npy").shape == (50, 25)


def test_a_file_submission_borrows_the_labs_node_and_launch(drive_bag: Path) -> None:
    run = run_berkeley(drive_bag, REFERENCE_FILE, overrides=ONE)
    assert run.package.borrowed == ["mapping_node.py", "launch/demo.launch"]
    assert run.grid is not None and np.count_nonzero(run.grid) == 42


def test_a_packages_own_launch_file_is_used(drive_bag: Path, tmp_path: Path) -> None:
    package = tmp_path / "mapping"
    shutil.copytree(REFERENCE, package)
    launch = package / "launch" / "demo.launch"
    launch.write_text(launch.read_text().replace('"x_num" default="25"', '"x_num" default="10"'))
    assert run_berkeley(drive_bag, package).grid.shape == (10, 25)  # type: ignore[union-attr]
    other = tmp_path / "other.launch"
    other.write_text(launch.read_text().replace('"y_num" default="25"', '"y_num" default="7"'))
    run = run_berkeley(drive_bag, package, launch=other, overrides={"x_num": "3"})
    assert run.grid is not None and run.grid.shape == (3, 7)


def test_the_seed_decides_which_rays_are_kept(drive_bag: Path) -> None:
    a, b = (run_berkeley(drive_bag, REFERENCE, seed=s).grid for s in (0, 0))
    c = run_berkeley(drive_bag, REFERENCE, seed=1).grid
    assert np.array_equal(a, b) and not np.array_equal(a, c)


# -- errors ----------------------------------------------------------------------------------


def test_a_folder_without_the_labs_file_is_a_submission_error(drive_bag, tmp_path) -> None:
    with pytest.raises(SubmissionError, match=r"no src/occupancy_grid_2d\.py in this folder"):
        run_berkeley(drive_bag, tmp_path)
    with pytest.raises(SubmissionError, match="no such file or folder"):
        run_berkeley(drive_bag, tmp_path / "missing.py")


def test_a_malformed_launch_file_names_its_line(drive_bag: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.launch"
    bad.write_text("<launch>\n  <arg name='x_num' default='25'>\n</launch>\n")
    with pytest.raises(LaunchError, match=r"bad\.launch:3: malformed XML"):
        run_berkeley(drive_bag, REFERENCE, launch=bad)


def test_an_unknown_override_is_refused(drive_bag: Path, tmp_path: Path, capsys) -> None:
    argv = ["run", "berkeley", str(drive_bag), "--out", str(tmp_path), "xnum:=50"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("occugrid: error: ")
    assert "no arg named 'xnum' in this launch file" in err


def test_initialize_false_exits_1_with_the_nodes_errors(drive_bag: Path, tmp_path: Path) -> None:
    with pytest.raises(NodeError) as caught:
        run_berkeley(drive_bag, REFERENCE, overrides={"free_update": "1.5"})
    assert str(caught.value) == (
        "mapping_node.py: the node exited with status 1 because OccupancyGrid2d.Initialize() "
        "returned False; its error log: '/mapper/grid_map_2d: ~update/free must be a "
        "probability in (0, 1), got 1.5.' / '/mapper/grid_map_2d: Error loading parameters.'"
    )
    out = tmp_path / "out"
    argv = ["run", "berkeley", str(drive_bag), "--out", str(out), "--solution", str(REFERENCE)]
    assert main([*argv, "free_update:=1.5"]) == 2
    assert (out / "node.log").read_text().splitlines()[-1] == (
        "[ERROR] [0.000000] /mapper: Failed to initialize the mapping node."
    )


def test_a_syntax_error_names_file_and_line(drive_bag: Path, tmp_path: Path) -> None:
    broken = tmp_path / "occupancy_grid_2d.py"
    broken.write_text("import rospy\nclass OccupancyGrid2d(:\n")
    with pytest.raises(SubmissionError, match=r"occupancy_grid_2d\.py:2: syntax error"):
        run_berkeley(drive_bag, broken)


def test_a_bag_without_the_sensor_topic_is_a_bag_error(tmp_path: Path) -> None:
    records = [r for r in drive_records() if r[0] != "/scan"]
    bag = write(tmp_path / "noscan.bag", records)
    with pytest.raises(BagError, match="topic /scan is missing"):
        run_berkeley(bag, REFERENCE)


def test_callback_exceptions_are_counted_and_the_run_goes_on(drive_bag, tmp_path) -> None:
    update = "        too_far, too_near = self.update_map("
    source = REFERENCE_FILE.read_text().replace(update, f"        1 / 0\n{update}")
    student = tmp_path / "occupancy_grid_2d.py"
    student.write_text(source)
    shutil.copy(REFERENCE_FILE.with_name("ray_updates.py"), tmp_path)  # the core it imports
    run = run_berkeley(drive_bag, student)
    assert len(run.callback_errors) == 25 and run.scans == 25
    assert run.notes[-1].startswith("25 callback(s) raised an exception; the first: File ")
    assert run.notes[-1].endswith("ZeroDivisionError: division by zero")


# -- the per-ray walk and the typical bugs ---------------------------------------------------


def test_per_ray_walk_agrees_with_the_reference_within_tolerance(
    drive_bag: Path, reference_run: BerkeleyRun
) -> None:
    walk = run_berkeley(drive_bag, SUBMISSIONS / "perray_walk.py", overrides=ONE)
    assert walk.grid is not None and reference_run.grid is not None
    _, sign, mean = agreement(walk.grid, reference_run.grid)
    assert sign <= SIGN_TOLERANCE and mean <= MEAN_TOLERANCE
    fine = {**ONE, "x_num": "60", "y_num": "60"}
    walk = run_berkeley(drive_bag, SUBMISSIONS / "perray_walk.py", overrides=fine)
    right = run_berkeley(drive_bag, REFERENCE, overrides=fine)
    _, sign, mean = agreement(walk.grid, right.grid)  # type: ignore[arg-type]
    assert sign <= SIGN_TOLERANCE and mean <= MEAN_TOLERANCE


@pytest.mark.skipif(not LAB_BAG.exists(), reason="the kit's Berkeley bags are not recorded yet")
def test_per_ray_walk_agrees_with_the_reference_on_the_lab_bag() -> None:
    walk = run_berkeley(LAB_BAG, SUBMISSIONS / "perray_walk.py", overrides=ONE)
    right = run_berkeley(LAB_BAG, REFERENCE, overrides=ONE)
    assert walk.scans == right.scans == 517
    _, sign, mean = agreement(walk.grid, right.grid)  # type: ignore[arg-type]
    assert sign <= SIGN_TOLERANCE and mean <= MEAN_TOLERANCE


@pytest.mark.parametrize(
    "name", ["bug_resolution_num_minus_1", "bug_not_once_per_ray", "bug_pose_ignored"]
)
def test_typical_bugs_fall_outside_the_tolerance(
    name: str, drive_bag: Path, reference_run: BerkeleyRun
) -> None:
    run = run_berkeley(drive_bag, SUBMISSIONS / f"{name}.py", overrides=ONE)
    assert run.grid is not None and reference_run.grid is not None
    _, sign, mean = agreement(run.grid, reference_run.grid)
    assert mean > MEAN_TOLERANCE and sign > SIGN_TOLERANCE


@pytest.mark.filterwarnings("ignore:overflow encountered in exp")  # the lab's Colormap, unclamped
def test_no_clamping_goes_past_the_thresholds(drive_bag: Path) -> None:
    run = run_berkeley(drive_bag, SUBMISSIONS / "bug_no_clamping.py", overrides=ONE)
    assert run.grid is not None
    assert run.grid.max() > 100 * OCCUPIED_THRESHOLD and run.grid.min() < -100 * OCCUPIED_THRESHOLD


def test_a_parameter_not_read_ignores_the_command_line(drive_bag: Path) -> None:
    run = run_berkeley(drive_bag, SUBMISSIONS / "bug_param_not_read.py", overrides={"x_num": "50"})
    assert run.grid is not None and run.grid.shape == (25, 25)
    assert run.notes == ["the map's shape is (25, 25), the launch file's x/num, y/num are (50, 25)"]


def test_pose_ignored_is_right_only_at_the_origin(tmp_path: Path) -> None:
    # standing at the origin facing +x, ignoring the pose is harmless
    ranges = [1.0 + 0.3 * (k % 7) for k in range(360)]
    bag = write(tmp_path / "origin.bag", still_records((0.0, 0.0, 0.0), [scan(0, ranges)]))
    # base_link is at z = 0.01 but x, y = 0: the same rays either way
    bug = run_berkeley(bag, SUBMISSIONS / "bug_pose_ignored.py", overrides=ONE).grid
    walk = run_berkeley(bag, SUBMISSIONS / "perray_walk.py", overrides=ONE).grid
    assert np.array_equal(bug, walk)
