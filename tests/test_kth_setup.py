"""DD2410 on a map of one's own: the runner's geometry, topics and laser mounting (`KthSetup`) as
options of run, check, grade, maps and sim kth; the course's setup stays the default."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from grader.kth.check import CorrectMapsError, check_kth, load_correct_maps
from grader.kth.grade import ReferenceRuns, grade_kth
from grader.sandbox import Limits
from occugrid import bags
from occugrid.assignments.kth import COURSE, KthSetup, run_kth
from occugrid.cli import main
from occugrid.commands.maps import make_kth_maps
from occugrid.grid import KTH_GEOMETRY
from occugrid.msgs import TFMessage
from occugrid.render import load_kth_map
from occugrid.sim.messages import transform
from tests.conftest import make_odom, make_scan

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "kth" / "mapping.py"
T0 = 5_000_000_000
# 5 m x 2.5 m at 12.5 cm; the robot at the odometry origin lies in cell (20, 10), 0.4 cells in
OWN = {
    "frame_id": "map",
    "resolution": 0.125,
    "width": 40,
    "height": 20,
    "map_origin_x": -2.55,
    "map_origin_y": -1.3,
    "map_origin_yaw": 0.0,
}
OWN_OPTIONS = ["--map-frame", "map", "--resolution", "0.125", "--width", "40", "--height", "20",
               "--origin", "-2.55", "-1.3"]  # fmt: skip
UNK, FREE, CSP, OCC = -1, 0, -128, -2


def _one_beam_bag(
    path: Path,
    *,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
    mount: tuple[float, float] | None = None,
    fmt: str = "ros1",
) -> Path:
    """One scan whose first beam (angle 0) reads 1 m, the others nothing, the robot at the
    origin facing +x; with `mount` (x, yaw) a /tf_static base_footprint -> base_link ->
    base_scan placing the laser x metres ahead, turned by yaw."""
    ranges = [1.0] + [math.inf] * 89
    records: list[tuple[str, int, object]] = []
    if mount is not None:
        static = [
            transform(0, T0, "base_footprint", "base_link", translation=(0.0, 0.0, 0.01)),
            transform(0, T0, "base_link", "base_scan", translation=(mount[0], 0.0, 0.17),
                      yaw=mount[1]),
        ]  # fmt: skip
        records.append(("/tf_static", T0, TFMessage(transforms=static)))
    records += [(odom_topic, T0, make_odom(T0)), (scan_topic, T0, make_scan(T0, ranges))]
    return bags.write_bag(path, records, fmt, latched=["/tf_static"])


def _counts(grid: np.ndarray) -> dict[int, int]:
    values, counts = np.unique(grid, return_counts=True)
    return dict(zip(values.tolist(), counts.tolist(), strict=True))


def test_the_course_setup_is_the_default() -> None:
    assert KthSetup() == COURSE
    assert dict(COURSE.geometry) == dict(KTH_GEOMETRY)
    assert (COURSE.scan_topic, COURSE.odom_topic, COURSE.laser_frame) == ("/scan", "/odom", None)
    assert COURSE.shape == (300, 300)
    assert KthSetup.from_json(KthSetup(geometry=OWN, laser_frame="x").to_json()) == KthSetup(
        geometry=OWN, laser_frame="x"
    )


def test_run_kth_help_names_the_course_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["run", "kth", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    g = KTH_GEOMETRY
    assert f"the map's frame (default: {g['frame_id']})" in text
    assert f"cell size (default: {g['resolution']})" in text
    assert f"cells along x (default: {g['width']})" in text
    assert f"cells along y (default: {g['height']})" in text
    assert f"corner (default: {g['map_origin_x']} {g['map_origin_y']})" in text


def test_a_map_of_ones_own_has_its_shape_and_cells(tmp_path: Path) -> None:
    bag = _one_beam_bag(tmp_path / "one.bag")
    run = run_kth(bag, REFERENCE, setup=KthSetup(geometry=OWN))
    assert run.grid.shape == (20, 40)
    # free from the robot's cell (20, 10) up to the endpoint (28, 10), which is occupied
    assert _counts(run.grid) == {OCC: 1, UNK: 791, FREE: 8}
    assert run.grid[10, 28] == OCC
    assert np.all(run.grid[10, 20:28] == FREE)
    # inflation: the 81 cells of the radius-5 disc round the endpoint, all inside the map
    assert _counts(run.inflated) == {CSP: 80, OCC: 1, UNK: 716, FREE: 3}
    course = run_kth(bag, REFERENCE)
    assert course.grid.shape == (300, 300)
    assert _counts(course.grid) == {OCC: 1, UNK: 89_959, FREE: 40}


def test_run_kth_options_write_the_map_of_the_given_geometry(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = _one_beam_bag(tmp_path / "one.bag")
    out = tmp_path / "out"
    argv = ["run", "kth", str(bag), "--solution", str(REFERENCE), "--out", str(out), *OWN_OPTIONS]
    assert main(argv) == 0
    grid = np.load(out / "map.npy", allow_pickle=False)
    assert grid.shape == (20, 40)
    assert load_kth_map(out / "map.png").shape == (20, 40)
    assert _counts(grid) == {OCC: 1, UNK: 791, FREE: 8}


def test_scan_and_odometry_topics_are_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = _one_beam_bag(tmp_path / "own.bag", scan_topic="/base_scan", odom_topic="/wheel_odom")
    setup = KthSetup(geometry=OWN, scan_topic="/base_scan", odom_topic="/wheel_odom")
    assert _counts(run_kth(bag, REFERENCE, setup=setup).grid) == {OCC: 1, UNK: 791, FREE: 8}
    out = tmp_path / "out"
    argv = ["run", "kth", str(bag), "--solution", str(REFERENCE), "--out", str(out)]
    assert main(argv) == 2
    assert capsys.readouterr().err == (
        f"occugrid: error: {bag}: topic /scan is missing; the bag has: /base_scan "
        "(sensor_msgs/msg/LaserScan), /wheel_odom (nav_msgs/msg/Odometry)\n"
    )
    argv += ["--scan-topic", "/base_scan", "--odom-topic", "/wheel_odom"]
    assert main(argv) == 0
    assert np.count_nonzero(np.load(out / "map.npy") == OCC) == 1


def test_laser_frame_moves_the_endpoints_by_the_mounting(tmp_path: Path) -> None:
    ahead = _one_beam_bag(tmp_path / "ahead.bag", mount=(0.25, 0.0))
    setup = KthSetup(geometry=OWN, laser_frame="base_scan")
    # without --laser-frame the odometry pose is the laser's, as in the course
    assert np.argwhere(
        run_kth(ahead, REFERENCE, setup=KthSetup(geometry=OWN)).grid == OCC
    ).tolist() == [[10, 28]]
    grid = run_kth(ahead, REFERENCE, setup=setup).grid
    # 0.25 m ahead is two cells: the beam starts in cell (22, 10) and ends in (30, 10)
    assert np.argwhere(grid == OCC).tolist() == [[10, 30]]
    assert np.flatnonzero(grid[10] == FREE).tolist() == list(range(22, 30))
    turned = _one_beam_bag(tmp_path / "turned.bag", mount=(0.0, math.pi))
    grid = run_kth(turned, REFERENCE, setup=setup).grid
    # a laser mounted backwards: the 1 m beam ends 1 m behind the robot, in cell (12, 10)
    assert np.argwhere(grid == OCC).tolist() == [[10, 12]]


def test_laser_frame_the_bag_does_not_connect_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = _one_beam_bag(tmp_path / "ahead.bag", mount=(0.25, 0.0))
    out = tmp_path / "out"
    argv = ["run", "kth", str(bag), "--solution", str(REFERENCE), "--out", str(out),
            "--laser-frame", "lidar"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        f"occugrid: error: {bag}: no transform from the odometry's frame base_footprint to the "
        "laser frame lidar on /tf or /tf_static ("
    )
    assert err.endswith("); the frames there: base_footprint, base_link, base_scan\n")
    assert err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize(
    ("options", "error"),
    [
        (["--resolution", "0"], "the map resolution must be a positive number of metres, got 0.0"),
        (["--width", "0"], "the map must have 1 to 100000000 cells, got 0 x 300"),
        (["--scan-topic", "scan"], "the scan topic must be a name starting with '/', got 'scan'"),
        (["--odom-topic", "/scan"], "the scan and odometry topics are both /scan"),
    ],
)
def test_a_bad_map_option_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str], error: str
) -> None:
    bag = _one_beam_bag(tmp_path / "one.bag")
    argv = ["run", "kth", str(bag), "--out", str(tmp_path / "out"), *options]
    assert main(argv) == 2
    assert capsys.readouterr().err == f"occugrid: error: {error}\n"


@pytest.mark.slow
def test_grading_and_checking_apply_one_geometry_to_reference_and_submission(
    tmp_path: Path,
) -> None:
    bag = _one_beam_bag(tmp_path / "own.bag", mount=(0.25, 0.0))
    setup = KthSetup(geometry=OWN, laser_frame="base_scan")
    references = ReferenceRuns(REFERENCE, tmp_path / "cache", Limits(), setup)
    graded = grade_kth(REFERENCE, [bag], references)
    assert graded.grade == "C"
    (result,) = graded.bags
    assert result.mine is not None and result.right is not None
    assert result.mine.final.shape == result.right.final.shape == (20, 40)
    assert np.argwhere(result.right.final == OCC).tolist() == [[10, 30]]
    # the correct maps of one's own recording, then a student's check against them
    maps = tmp_path / "maps"
    make_kth_maps(bag, REFERENCE, maps / "own", setup)
    assert load_kth_map(maps / "own" / "c_map.png").shape == (20, 40)
    assert check_kth(REFERENCE, [bag], maps, setup=setup).grade == "C"
    with pytest.raises(CorrectMapsError, match=r"40x20 pixels, expected 300x300"):
        load_correct_maps(maps / "own")


@pytest.mark.slow
def test_maps_and_grade_commands_take_the_map_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bags_dir = tmp_path / "bags"
    bags_dir.mkdir()
    bag = _one_beam_bag(bags_dir / "own.bag")
    maps = tmp_path / "maps"
    argv = ["maps", "kth", "--bags", str(bags_dir), "--out", str(maps), *OWN_OPTIONS]
    assert main(argv) == 0
    assert load_kth_map(maps / "own" / "e_map.png").shape == (20, 40)
    assert main([*argv, "--check"]) == 0
    assert main(["maps", "kth", "--bags", str(bags_dir), "--out", str(maps), "--check"]) == 1
    capsys.readouterr()
    out = tmp_path / "graded"
    argv = ["grade", "kth", str(REFERENCE), "--bags", str(bag), "--out", str(out), *OWN_OPTIONS]
    assert main(argv) == 0
    assert "grade C" in capsys.readouterr().out
    check = ["check", "kth", "--solution", str(REFERENCE), "--bags", str(bag), "--maps",
             str(maps), "--out", str(tmp_path / "check"), *OWN_OPTIONS]  # fmt: skip
    assert main(check) == 0
    assert "Grade on these bags: C" in capsys.readouterr().out


@pytest.mark.slow
def test_sim_kth_hidden_makes_correct_maps_of_the_given_geometry(tmp_path: Path) -> None:
    out = tmp_path / "hidden"
    argv = ["sim", "kth", "--hidden", "1", "--seed", "5", "--duration", "2", "--out", str(out),
            "--resolution", "0.05", "--width", "120", "--height", "100",
            "--origin", "-3", "-2.5"]  # fmt: skip
    assert main(argv) == 0
    for name in ("e_map", "c_map", "c_inflated_map"):
        assert load_kth_map(out / "correct_maps" / "hidden_1" / f"{name}.png").shape == (100, 120)


@pytest.mark.slow
def test_ros2_recordings_get_correct_maps_and_grades_like_ros1_bags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    own = tmp_path / "own"
    own.mkdir()
    _one_beam_bag(own / "drive_ros1.bag", mount=(0.25, 0.0))
    _one_beam_bag(own / "drive_ros2", mount=(0.25, 0.0), fmt="mcap")
    options = [*OWN_OPTIONS, "--laser-frame", "base_scan"]
    maps = tmp_path / "maps"
    assert main(["maps", "kth", "--bags", str(own), "--out", str(maps), *options]) == 0
    ros1, ros2 = (load_kth_map(maps / name / "c_map.png") for name in ("drive_ros1", "drive_ros2"))
    assert np.array_equal(ros1, ros2)
    assert np.argwhere(ros2 == OCC).tolist() == [[10, 30]]
    out = tmp_path / "graded"
    argv = ["grade", "kth", str(REFERENCE), "--bags", str(own / "drive_ros1.bag"), "--hidden",
            str(own), "--out", str(out), *options]  # fmt: skip
    assert main(argv) == 2  # drive_ros1 twice: once public, once hidden
    assert "two bags share a name" in capsys.readouterr().err
    argv = ["grade", "kth", str(REFERENCE), "--bags", str(own / "drive_ros2"), "--out", str(out),
            *options]  # fmt: skip
    assert main(argv) == 0
    assert "grade C" in capsys.readouterr().out


def test_sim_kth_records_on_the_given_topics_and_run_kth_reads_them_with_the_same_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    course, own = tmp_path / "course.bag", tmp_path / "own.bag"
    sim = ["sim", "kth", "--stage", "1", "--seed", "5", "--duration", "3"]
    topics = ["--scan-topic", "/base_scan", "--odom-topic", "/wheel_odom"]
    assert main([*sim, "--out", str(course)]) == 0
    assert main([*sim, "--out", str(own), *topics]) == 0
    printed = capsys.readouterr().out
    assert "  /base_scan  sensor_msgs/msg/LaserScan      30 messages\n" in printed
    assert "  /wheel_odom nav_msgs/msg/Odometry          82 messages\n" in printed
    assert "scans without odometry within 0.01 s (the course's runner skips them): 2\n" in printed
    assert bags.topics(own) == {
        "/base_scan": "sensor_msgs/msg/LaserScan",
        "/wheel_odom": "nav_msgs/msg/Odometry",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/tf_static": "tf2_msgs/msg/TFMessage",
    }
    run = ["run", "kth", "--solution", str(REFERENCE)]
    assert main([*run, str(course), "--out", str(tmp_path / "course")]) == 0
    assert main([*run, str(own), "--out", str(tmp_path / "own"), *topics]) == 0
    made, expected = (np.load(tmp_path / d / "map.npy") for d in ("own", "course"))
    assert np.array_equal(made, expected)
    assert _counts(made)[OCC] > 100
    assert main([*run, str(own), "--out", str(tmp_path / "default")]) == 2
    assert capsys.readouterr().err.startswith(
        f"occugrid: error: {own}: topic /scan is missing; the bag has: /base_scan "
    )


def test_sim_kth_refuses_a_bad_topic_before_writing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bad.bag"
    argv = ["sim", "kth", "--stage", "1", "--duration", "1", "--out", str(out),
            "--scan-topic", "base_scan"]  # fmt: skip
    assert main(argv) == 2
    assert capsys.readouterr().err == (
        "occugrid: error: the scan topic must be a name starting with '/', got 'base_scan'\n"
    )
    assert not out.exists()
