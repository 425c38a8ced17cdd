"""The Berkeley reference in its ROS 2 form: every launch parameter declared under the launch's
name, its errors, the ROS 1 reference's map of the same drive bit for bit (one shared core), the
correct maps `occugrid maps berkeley_ros2` makes and checks, and the starter it differs from."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from bundles import function_bodies

from occugrid import bags
from occugrid.assignments.berkeley_ros2 import run_berkeley_ros2
from occugrid.assignments.ros2_package import resolve_ros2_package
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / "bags" / "berkeley_ros2"
MAPS = ROOT / "correct_maps" / "berkeley_ros2"
ROS1_MAPS = ROOT / "correct_maps" / "berkeley"
REFERENCE = ROOT / "reference_solution" / "berkeley_ros2" / "mapping"
ROS1_REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"
TEMPLATE = ROOT / "student_template" / "berkeley_ros2" / "mapping"
SHIPPED = ("lab_room", "lab_room_lds02_mcap", "lab_room_mcap", "lab_room_nodrift")
ONE = {"random_downsample": "1.0"}
SEC = 1_000_000_000


def logit(p: float) -> float:
    """The lab's probability_to_logodds."""
    return float(np.log(p / (1.0 - p)))


A, H, L = logit(0.7), logit(0.97), logit(0.03)  # occupied update and threshold, free threshold
LAUNCH_PARAMETERS = [
    "frames/fixed", "frames/sensor", "random_downsample", "topics/sensor", "topics/vis",
    "update/free", "update/free_threshold", "update/occupied", "update/occupied_threshold",
    "x/max", "x/min", "x/num", "y/max", "y/min", "y/num",
]  # fmt: skip


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first 3 s of the LDS-02 drive (NaN bins, range_min 0) as a ROS 2 mcap bag."""
    records = list(bags.read_messages(BAGS / "lab_room_lds02_mcap"))
    start = records[0].timestamp
    kept = [
        (r.topic, r.timestamp, r.msg)
        for r in records
        if r.timestamp < start + 3 * SEC and r.topic in ("/scan", "/tf", "/tf_static")
    ]
    path = tmp_path_factory.mktemp("bags") / "short"
    return bags.write_bag(path, kept, "mcap", latched=["/tf_static"])


def errors(run) -> list[str]:
    return [r.text for r in run.log if r.level in ("ERROR", "FATAL")]


# -- the parameters -------------------------------------------------------------------------------


def test_reference_declares_every_parameter_the_launch_passes(short_bag: Path) -> None:
    run = run_berkeley_ros2(short_bag, REFERENCE)
    assert sorted(run.params) == LAUNCH_PARAMETERS
    assert run.undeclared == [] and run.unset == {}
    assert errors(run) == [] and run.notes == []
    assert run.grid is not None and run.grid.shape == (25, 25)
    assert run.scans == 18


def test_visualize_publishes_the_labs_cube_list_of_the_last_map(short_bag: Path) -> None:
    run = run_berkeley_ros2(short_bag, REFERENCE, overrides={**ONE, "x_num": "10"})
    assert run.grid is not None and run.marker is not None
    cubes = run.marker
    assert (cubes.topic, cubes.frame_id, cubes.type) == ("/vis/map", "odom", 6)
    assert cubes.scale == (2.0, 0.8, 0.01)
    # one cube per voxel at its centre, ii outer and jj inner, coloured as the lab's colormap
    ii, jj = np.divmod(np.arange(250), 25)
    assert np.array_equal(cubes.points, np.c_[-9.0 + 2.0 * ii, -10.0 + 0.8 * (jj + 0.5), 0 * ii])
    p = 1.0 / (1.0 + np.exp(-run.grid.ravel()))
    assert np.array_equal(cubes.colors, np.c_[p, 0.1 + 0 * p, 1.0 - p, 0.75 + 0 * p])


def test_launch_overrides_reach_the_grid(short_bag: Path) -> None:
    run = run_berkeley_ros2(
        short_bag, REFERENCE, overrides={**ONE, "x_num": "50", "y_min": "-5.0", "y_num": "15"}
    )
    assert run.grid is not None and run.grid.shape == (50, 15)
    assert run.bounds == (-10.0, 10.0, -5.0, 10.0)
    assert run.marker is not None and len(run.marker.points) == 750


def test_an_int_where_the_launch_passes_a_float_stops_the_node_naming_it(short_bag: Path) -> None:
    # `x_min:=-10` is an int by YAML's rules; rclpy does not promote it to the declared float
    run = run_berkeley_ros2(short_bag, REFERENCE, overrides={"x_min": "-10"})
    assert run.grid is None and run.scans == 0
    assert errors(run) == [
        "parameter x/min: Trying to set parameter 'x/min' to '-10' of type 'INTEGER', expecting "
        "type 'DOUBLE': x/min",
        "Error loading parameters.",
        "Failed to initialize the mapping node.",
    ]


def test_a_probability_outside_zero_one_stops_the_node_naming_it(short_bag: Path) -> None:
    run = run_berkeley_ros2(short_bag, REFERENCE, overrides={"occupied_update": "1.5"})
    assert run.grid is None
    assert errors(run)[:2] == [
        "update/occupied must be a probability in (0, 1), got 1.5.",
        "Error loading parameters.",
    ]


def test_an_empty_grid_range_stops_the_node_naming_it(short_bag: Path) -> None:
    run = run_berkeley_ros2(short_bag, REFERENCE, overrides={"y_max": "-10.0"})
    assert run.grid is None
    assert errors(run)[0] == (
        "y/num must be a positive integer and y/min below y/max (got 25, -10.0, -10.0)."
    )


# -- one core for both forms ---------------------------------------------------------------------


def test_the_ros2_reference_runs_the_ros1_references_core_file() -> None:
    shared = ROS1_REFERENCE / "src" / "ray_updates.py"
    assert (REFERENCE / "ray_updates.py").resolve() == shared.resolve()
    imported = {
        node.module if isinstance(node, ast.ImportFrom) else alias.name
        for node in ast.walk(ast.parse(shared.read_text()))
        if isinstance(node, ast.Import | ast.ImportFrom)
        for alias in node.names
    }
    assert imported == {"__future__", "collections.abc", "typing", "numpy"}  # nothing of ROS


@pytest.mark.parametrize(
    ("ros2", "ros1"),
    [
        ("lab_room", "lab_room"),
        ("lab_room_mcap", "lab_room"),
        ("lab_room_nodrift", "lab_room_nodrift"),
    ],
)
def test_ros2_maps_equal_the_ros1_references_of_the_same_drive(ros2: str, ros1: str) -> None:
    # the LDS-01 bags hold the ROS 1 bags' scans and transforms; the ROS 1 maps are what the
    # ROS 1 reference makes (test_berkeley_correct_maps checks that)
    ours = np.load(MAPS / ros2 / "map.npy", allow_pickle=False)
    theirs = np.load(ROS1_MAPS / ros1 / "map.npy", allow_pickle=False)
    assert ours.dtype == np.float64 and ours.shape == (25, 25)
    assert np.array_equal(ours, theirs)


def test_the_lds02_map_is_the_rooms(short_bag: Path) -> None:
    # the LDS-02 drive: the same room, 621 scans of 376-392 beams (NaN bins, range_min 0)
    grid = np.load(MAPS / "lab_room_lds02_mcap" / "map.npy", allow_pickle=False)
    assert (int((grid > 0).sum()), int((grid < 0).sum())) == (54, 84)
    assert grid[12, 12] == L and grid.max() == H
    assert np.count_nonzero(grid[8, 10:17] == H) >= 5  # the west wall's inner face, x = -3.5 m
    assert not grid[:5].any() and not grid[:, :5].any()  # nothing beyond the room


def test_nan_bins_are_skipped_and_a_zero_range_hits_the_sensors_voxel(
    short_bag: Path, tmp_path: Path
) -> None:
    # every scan of the LDS-02 drive's first 3 s made NaN but for one beam of 0.0 (a point
    # without a return): with range_min 0 the lab's check keeps it, a ray of length zero
    records = []
    for r in bags.read_messages(short_bag):
        if r.topic == "/scan":
            r.msg.ranges = np.full(len(r.msg.ranges), np.nan, dtype=np.float32)
            r.msg.ranges[7] = 0.0
        records.append((r.topic, r.timestamp, r.msg))
    bag = bags.write_bag(tmp_path / "zeros", records, "mcap", latched=["/tf_static"])
    run = run_berkeley_ros2(bag, REFERENCE, overrides=ONE)
    assert run.grid is not None and run.scans == 18
    expected = np.zeros((25, 25))
    value = 0.0
    for _ in range(18):
        value = min(H, value + A)
    expected[12, 12] = value  # the robot stays in voxel (12, 12) for its first 3 s
    assert np.array_equal(run.grid, expected) and value == H


# -- the correct maps ----------------------------------------------------------------------------


def test_maps_are_written_and_a_changed_value_is_found(
    short_bag: Path, tmp_path: Path, capsys
) -> None:
    folder = tmp_path / "bags"
    folder.mkdir()
    (folder / "drive").symlink_to(short_bag, target_is_directory=True)
    out = tmp_path / "maps"
    argv = ["maps", "berkeley_ros2", "--bags", str(folder), "--out", str(out)]
    assert main(argv) == 0
    assert sorted(p.name for p in out.iterdir()) == ["drive"]
    assert sorted(p.name for p in (out / "drive").iterdir()) == [
        "fine_map.png",
        "map.npy",
        "map.png",
        "replay.npz",  # the map after every scan, for the replay viewer
    ]
    grid = np.load(out / "drive" / "map.npy", allow_pickle=False)
    assert np.array_equal(grid, run_berkeley_ros2(short_bag, REFERENCE, overrides=ONE).grid)
    capsys.readouterr()
    assert main([*argv, "--check"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"{out / 'drive' / name}: same"
        for name in ("map.npy", "replay.npz", "map.png", "fine_map.png")
    ]
    grid[3, 4] = 1.0
    np.save(out / "drive" / "map.npy", grid, allow_pickle=False)
    assert main([*argv, "--check"]) == 1
    assert f"{out / 'drive' / 'map.npy'}: 1 values differ" in capsys.readouterr().out


def test_a_folder_without_rosbag2_folders_is_one_line(tmp_path: Path, capsys) -> None:
    (tmp_path / "lab_room.bag").write_bytes(b"")
    assert main(["maps", "berkeley_ros2", "--bags", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .endswith(f"{tmp_path}: no rosbag2 folders (with metadata.yaml)")
    )


def test_committed_maps_are_what_the_reference_makes(capsys) -> None:
    assert main(["maps", "berkeley_ros2", "--check"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"{MAPS / bag / name}: same"
        for bag in SHIPPED
        for name in ("map.npy", "replay.npz", "map.png", "fine_map.png")
    ]


def test_run_command_with_the_reference_gives_the_shipped_map(tmp_path: Path) -> None:
    bag = BAGS / "lab_room_lds02_mcap"
    argv = ["run", "berkeley", str(bag), "--solution", str(REFERENCE), "--out", str(tmp_path)]
    assert main([*argv, "random_downsample:=1.0"]) == 0
    shipped = np.load(MAPS / bag.name / "map.npy", allow_pickle=False)
    assert np.array_equal(np.load(tmp_path / "map.npy", allow_pickle=False), shipped)


# -- the starter it differs from -----------------------------------------------------------------

GIVEN = {
    "register_callbacks",
    "point_to_voxel",
    "voxel_center",
    "probability_to_logodds",
    "logodds_to_probability",
    "colormap",
}


def test_reference_keeps_the_starters_given_code_and_solves_the_rest() -> None:
    template = function_bodies((TEMPLATE / "mapping" / "occupancy_grid_2d.py").read_text())
    reference = function_bodies((REFERENCE / "occupancy_grid_2d.py").read_text())
    shared = {name for body, name in reference.items() if body in template}
    assert shared == GIVEN
    assert {"load_parameters", "sensor_callback", "visualize", "__init__"} <= (
        set(reference.values()) - shared
    )
    assert "_todo" not in (REFERENCE / "occupancy_grid_2d.py").read_text()


def test_reference_holds_only_what_a_student_writes_and_runs_on_the_labs_files() -> None:
    """The starter's layout (its lab6/ folder): the solved module and the core it imports; the
    lab's node script, launch file and package files come from the lab's package, as for a
    student's flat folder."""
    assert sorted(p.name for p in REFERENCE.iterdir()) == ["occupancy_grid_2d.py", "ray_updates.py"]
    package = resolve_ros2_package(REFERENCE)
    assert package.borrowed == [
        "setup.py", "mapping/__init__.py", "mapping/mapping_node.py", "launch/demo.launch.xml",
    ]  # fmt: skip
    assert package.module_file("mapping.occupancy_grid_2d") == REFERENCE / "occupancy_grid_2d.py"
    assert package.module_file("mapping.mapping_node") == TEMPLATE / "mapping" / "mapping_node.py"
    assert package.entry_point("mapping_node") == ("mapping.mapping_node", "main")
