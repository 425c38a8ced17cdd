"""`occugrid run berkeley` of ROS 2 submissions: the node run as `ros2 launch mapping
demo.launch.xml` would on the shipped ROS 2 bags, the same map from mcap and sqlite3 and from the
ROS 1 form of the drive, node.log naming the launch parameters the node never declared, and the
one-line errors of bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from occugrid import bags
from occugrid.assignments.berkeley import run_berkeley
from occugrid.assignments.berkeley_ros2 import Ros2Run, run_berkeley_ros2
from occugrid.errors import BagError, NodeError, SubmissionError

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / "bags" / "berkeley_ros2"
SUBMISSIONS = ROOT / "tests" / "submissions" / "berkeley_ros2"
PER_RAY = SUBMISSIONS / "perray_walk"
SHIPPED = ("lab_room", "lab_room_mcap", "lab_room_nodrift", "lab_room_lds02_mcap")
SEC = 1_000_000_000
GRID = ("x/num", "x/min", "x/max", "y/num", "y/min", "y/max")


@pytest.fixture(scope="module")
def shipped_runs() -> dict[str, Ros2Run]:
    """The lab's per-ray walk (the lab's package layout, lab6/src/mapping) on every shipped
    ROS 2 bag, run once for the module."""
    return {name: run_berkeley_ros2(BAGS / name, PER_RAY) for name in SHIPPED}


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first 4 s of the drive (20 scans) as a ROS 2 mcap bag, /tf_static recorded after the
    third scan (late, as `ros2 bag record` started late would have it)."""
    records = list(bags.read_messages(BAGS / "lab_room_mcap"))
    start = records[0].timestamp
    scans = [r.timestamp for r in records if r.topic == "/scan"]
    late = scans[2] + 1
    kept = [
        (r.topic, late if r.topic == "/tf_static" else r.timestamp, r.msg)
        for r in records
        if r.timestamp < start + 4 * SEC and r.topic in ("/scan", "/tf", "/tf_static")
    ]
    kept.sort(key=lambda r: r[1])
    path = tmp_path_factory.mktemp("bags") / "short"
    return bags.write_bag(path, kept, "mcap", latched=["/tf_static"])


def counts(grid: np.ndarray) -> tuple[int, int]:
    return int((grid > 0).sum()), int((grid < 0).sum())


# -- the walk on the shipped bags ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "scans", "occupied", "free"),
    [
        ("lab_room", 517, 59, 55),
        ("lab_room_mcap", 517, 59, 55),
        ("lab_room_nodrift", 517, 57, 58),
        ("lab_room_lds02_mcap", 621, 55, 80),  # NaN bins skipped, range_min 0 keeps zeros
    ],
)
def test_per_ray_walk_maps_every_shipped_ros2_bag(
    shipped_runs: dict[str, Ros2Run], name: str, scans: int, occupied: int, free: int
) -> None:
    run = shipped_runs[name]
    assert run.grid is not None and run.grid.shape == (25, 25)
    assert run.marker is not None and len(run.marker.points) == 625
    assert run.marker.frame_id == "odom"
    assert (run.scans, *counts(run.grid)) == (scans, occupied, free)
    assert run.notes == []
    assert run.undeclared == [] and run.unset == {}
    assert run.callback_errors == []


def test_mcap_and_sqlite3_of_the_same_drive_give_the_same_map(
    shipped_runs: dict[str, Ros2Run],
) -> None:
    sqlite3, mcap = shipped_runs["lab_room"], shipped_runs["lab_room_mcap"]
    assert sqlite3.grid is not None and mcap.grid is not None
    assert np.array_equal(sqlite3.grid, mcap.grid)
    assert sqlite3.scans == mcap.scans


def test_ros2_node_gives_the_ros1_nodes_map_on_the_same_drive(
    shipped_runs: dict[str, Ros2Run],
) -> None:
    ros1 = run_berkeley(ROOT / "bags" / "berkeley" / "lab_room.bag",
                        ROOT / "tests" / "submissions" / "berkeley" / "perray_walk.py")  # fmt: skip
    ros2 = shipped_runs["lab_room"]
    assert ros1.grid is not None and ros2.grid is not None
    assert ros1.scans == ros2.scans
    assert np.array_equal(ros1.grid, ros2.grid)


# -- parameters the launch and the node do not share ---------------------------------------------


def test_node_log_names_launch_parameters_the_node_never_declared(short_bag: Path) -> None:
    run = run_berkeley_ros2(short_bag, SUBMISSIONS / "declares_x_num")
    assert run.undeclared == sorted(GRID)
    assert run.unset == {
        "x_num": 100, "x_min": -10.0, "x_max": 10.0, "y_num": 100, "y_min": -10.0, "y_max": 10.0,
    }  # fmt: skip
    assert run.grid is not None and run.grid.shape == (100, 100)  # the node's own defaults
    kit_lines = [
        line for line in run.log_text().splitlines() if line.startswith("[WARN] [occugrid]")
    ]
    assert kit_lines[0] == (
        "[WARN] [occugrid]: the launch file (demo.launch.xml) sets parameter 'x/max' = 10.0, "
        "which the node never declares: rclpy ignores it (declare it under this name to use it)"
    )
    assert kit_lines[6] == (
        "[WARN] [occugrid]: the node declares parameter 'x_num', which the launch file "
        "(demo.launch.xml) does not set: it ran with its default 100"
    )
    assert len(kit_lines) == 12
    assert "the map's shape is (100, 100), the launch file's x/num, y/num are (25, 25)" in run.notes
    stats = run.stats()
    assert stats["launch_parameters_not_declared"] == sorted(GRID)
    assert stats["declared_parameters_not_in_launch"] == [
        "x_max", "x_min", "x_num", "y_max", "y_min", "y_num",
    ]  # fmt: skip


def test_declaring_through_the_return_value_gives_the_packages_map(short_bag: Path) -> None:
    package = run_berkeley_ros2(short_bag, PER_RAY)
    bare = run_berkeley_ros2(short_bag, SUBMISSIONS / "declare_value.py")
    assert package.grid is not None and bare.grid is not None
    assert np.array_equal(package.grid, bare.grid)
    assert bare.undeclared == [] and "occupancy_grid_2d.py" not in bare.package.borrowed


def test_static_transforms_recorded_late_are_known_at_the_first_scan(short_bag: Path) -> None:
    run = run_berkeley_ros2(short_bag, PER_RAY, overrides={"random_downsample": "1.0"})
    assert run.scans == 20
    assert [r.text for r in run.log if "TF lookup failed" in r.text] == []
    assert run.grid is not None and counts(run.grid)[0] > 0


def test_launch_override_reaches_the_node_and_load_parameters_is_reported(
    short_bag: Path,
) -> None:
    seen: list[tuple[Any, Any]] = []
    run = run_berkeley_ros2(
        short_bag, PER_RAY, overrides={"x_num": "50", "y_num": "40"},
        on_initialize=lambda node, result, error: seen.append((node._x_num, result, error)),
    )  # fmt: skip
    assert run.grid is not None and run.grid.shape == (50, 40)
    assert run.params["x/num"] == 50
    assert seen == [(50, True, None)]


LAB_PY_LAUNCH = """\
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('fixed_frame', default_value='odom'),
        Node(package='mapping', executable='mapping_node', name='mapper', output='screen',
             parameters=[{'frames/fixed': LaunchConfiguration('fixed_frame'),
                          'frames/sensor': 'base_link', 'topics/sensor': '/scan',
                          'random_downsample': 1.0}, PARAMS]),
    ])
"""


def test_python_launch_file_with_a_parameters_file_drives_the_node(
    short_bag: Path, tmp_path: Path
) -> None:
    params = tmp_path / "grid.yaml"
    params.write_text("/**:\n  ros__parameters:\n    x/num: 30\n    y/num: 20\n")
    launch = tmp_path / "demo.launch.py"
    launch.write_text(LAB_PY_LAUNCH.replace("PARAMS", repr(str(params))))
    run = run_berkeley_ros2(short_bag, SUBMISSIONS / "declare_value.py", launch=launch)
    assert run.grid is not None and run.grid.shape == (30, 20)
    assert run.params == {
        "frames/fixed": "odom", "frames/sensor": "base_link", "topics/sensor": "/scan",
        "random_downsample": 1.0, "x/num": 30, "y/num": 20,
    }  # fmt: skip
    assert run.undeclared == []
    assert sorted(run.unset) == [
        "topics/vis", "update/free", "update/free_threshold", "update/occupied",
        "update/occupied_threshold", "x/max", "x/min", "y/max", "y/min",
    ]  # fmt: skip


# -- the starter and the node's own failures -----------------------------------------------------


def test_the_starter_runs_to_an_empty_map_naming_its_todos(short_bag: Path) -> None:
    run = run_berkeley_ros2(short_bag, None)
    assert run.grid is not None and run.grid.shape == (1, 1) and not run.grid.any()
    warnings = [r.text.split(" (/")[0] for r in run.log if r.level == "WARN"]
    assert warnings == [
        "TODO not filled in yet: load_parameters: dimensions and bounds (self._x_num ... "
        "self._y_res)",
        "TODO not filled in yet: load_parameters: topics (self._sensor_topic, self._vis_topic)",
        "TODO not filled in yet: load_parameters: frames (self._sensor_frame, self._fixed_frame)",
    ]
    assert run.scans == 0
    assert (
        "the node subscribes to /todo/sensor_topic (sensor_msgs/LaserScan), which the bag does "
        "not carry (its LaserScan topics: /scan)"
    ) in run.notes
    assert run.undeclared == sorted(
        [*GRID, "frames/fixed", "frames/sensor", "topics/sensor", "topics/vis"]
    )


def test_a_callback_that_raises_ends_the_run_as_rclpy_spin_does(short_bag: Path) -> None:
    source = SUBMISSIONS / "bug_attribute_typo.py"
    with pytest.raises(NodeError) as caught:
        run_berkeley_ros2(short_bag, source, overrides={"random_downsample": "1.0"})
    text = str(caught.value)
    assert text.startswith(
        "the node crashed in a callback, which ends rclpy.spin() as on the robot: "
    )
    assert text.endswith(
        "in sensor_callback: AttributeError: 'OccupancyGrid2d' object has no attribute "
        "'_x_resolution'"
    )
    run = caught.value.run  # type: ignore[attr-defined]
    assert run.scans == 1
    log = run.log_text()
    assert "Traceback (most recent call last):" in log
    assert f'File "{source}", line 124, in sensor_callback' in log


def test_an_init_that_raises_stops_the_node_with_rclpys_exception(short_bag: Path) -> None:
    source = SUBMISSIONS / "bug_int_default.py"
    with pytest.raises(NodeError) as caught:
        run_berkeley_ros2(short_bag, source)
    assert str(caught.value) == (
        f"the node crashed before spinning: {source}:46 in load_parameters: "
        "InvalidParameterTypeException: Trying to set parameter 'x/min' to '-10.0' of type "
        "'DOUBLE', expecting type 'INTEGER': x/min"
    )
    assert caught.value.run.scans == 0  # type: ignore[attr-defined]


# -- bad input -----------------------------------------------------------------------------------


def test_a_bag_without_the_scan_topic_is_one_line(tmp_path: Path, short_bag: Path) -> None:
    only_tf = [(r.topic, r.timestamp, r.msg) for r in bags.read_messages(short_bag, ["/tf"])]
    bag = bags.write_bag(tmp_path / "no_scan", only_tf, "mcap")
    with pytest.raises(BagError) as caught:
        run_berkeley_ros2(bag, PER_RAY)
    assert str(caught.value) == (
        f"{bag}: topic /scan is missing (the node needs it); the bag has: /tf "
        "(tf2_msgs/msg/TFMessage)"
    )


def test_a_bag_without_a_tf_path_to_the_sensor_frame_is_one_line(short_bag: Path) -> None:
    with pytest.raises(BagError) as caught:
        run_berkeley_ros2(short_bag, PER_RAY, overrides={"sensor_frame": "laser"})
    assert str(caught.value) == (
        f"{short_bag}: no TF path between the fixed frame 'odom' and the sensor frame 'laser' "
        "(the bag's frames: base_footprint, base_link, base_scan, odom)"
    )


def occugrid(*args: Any) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "occugrid", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, check=False, cwd=ROOT)


def test_run_command_detects_ros2_and_writes_the_outputs_and_animation(
    short_bag: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    done = occugrid("run", "berkeley", short_bag, "--solution", SUBMISSIONS / "declares_x_num",
                    "--out", out, "x_num:=30", "--animate")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "map.gif", "map.npy", "map.png", "markers.png", "node.log", "stats.json",
    ]  # fmt: skip
    stats = json.loads((out / "stats.json").read_text())
    assert stats["ros"] == 2 and stats["launch_parameters_not_declared"] == sorted(GRID)
    assert np.load(out / "map.npy").shape == (100, 100)
    assert (
        "note: the launch file (demo.launch.xml) sets parameter 'x/num' = 30, which the node "
        "never declares: rclpy ignores it (declare it under this name to use it)"
    ) in done.stdout.splitlines()


def test_run_command_bad_input_is_one_line_and_writes_nothing(
    short_bag: Path, tmp_path: Path
) -> None:
    not_a_package = tmp_path / "notes"
    not_a_package.mkdir()
    (not_a_package / "README.txt").write_text("my lab 6")
    out = tmp_path / "out"
    done = occugrid("run", "berkeley", short_bag, "--ros", "2", "--solution", not_a_package,
                    "--out", out)  # fmt: skip
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1
    assert str(not_a_package) in done.stderr
    assert not out.exists()


def test_a_launch_file_that_does_not_parse_is_one_line(short_bag: Path, tmp_path: Path) -> None:
    launch = tmp_path / "demo.launch.xml"
    launch.write_text(
        '<launch>\n  <node pkg="mapping" exec="mapping_node" name="mapper">\n</launch>\n'
    )
    out = tmp_path / "out"
    done = occugrid("run", "berkeley", short_bag, "--solution", PER_RAY, "--launch", launch,
                    "--out", out)  # fmt: skip
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"occugrid: error: {launch}:")
    assert not out.exists()


def test_a_node_that_returns_before_spinning_says_why_it_has_no_map(
    short_bag: Path, tmp_path: Path
) -> None:
    source = tmp_path / "occupancy_grid_2d.py"
    text = (SUBMISSIONS / "declare_value.py").read_text()
    source.write_text(
        text.replace(
            "        return True\n\n    def register_callbacks",
            "        return False\n\n    def register_callbacks",
            1,
        )
    )
    run = run_berkeley_ros2(short_bag, source)
    assert run.grid is None and run.scans == 0
    assert run.notes == [
        "the OccupancyGrid2d has no _map (__init__, once load_parameters and register_callbacks "
        "return True, sets self._map)",
        "the node's first error: 'Error loading parameters.'",
    ]
    assert [r.text for r in run.log if r.level == "ERROR"] == [
        "Error loading parameters.",
        "Failed to initialize the mapping node.",
    ]


def test_a_reliable_scan_subscription_is_noted_and_still_fed(
    short_bag: Path, tmp_path: Path
) -> None:
    source = tmp_path / "occupancy_grid_2d.py"
    text = (SUBMISSIONS / "declare_value.py").read_text()
    source.write_text(
        text.replace("self.sensor_callback, qos_profile)", "self.sensor_callback, 10)")
    )
    run = run_berkeley_ros2(short_bag, source)
    assert run.notes == [
        "the node subscribes to /scan RELIABLE: the TurtleBot3's lidar publishes BEST_EFFORT "
        "(SensorDataQoS), so on the robot it would receive no scan (the lab's register_callbacks "
        "uses ReliabilityPolicy.BEST_EFFORT)"
    ]
    assert run.scans == 20


def test_a_reliable_scan_subscription_to_a_reliable_publisher_is_not_noted(
    short_bag: Path, tmp_path: Path
) -> None:
    records = [(r.topic, r.timestamp, r.msg) for r in bags.read_messages(short_bag)]
    bag = bags.write_bag(tmp_path / "reliable", records, "mcap", latched=["/tf_static"],
                         qos={"/scan": bags.qos_profile(10)})  # fmt: skip
    source = tmp_path / "occupancy_grid_2d.py"
    text = (SUBMISSIONS / "declare_value.py").read_text()
    source.write_text(
        text.replace("self.sensor_callback, qos_profile)", "self.sensor_callback, 10)")
    )
    assert run_berkeley_ros2(bag, source).notes == []


def test_forcing_ros1_on_a_ros2_package_says_what_is_missing(short_bag: Path) -> None:
    with pytest.raises(SubmissionError, match=r"no src/occupancy_grid_2d\.py"):
        run_berkeley(short_bag, PER_RAY / "src" / "mapping")
