"""The ROS 2 Berkeley lab's known submissions (tests/submissions/berkeley_ros2/) as `occugrid run
berkeley` runs them on the first 20 s of the lab-room drive (100 scans, numpy seed 0): each one's
map (occupied and free voxel counts), the node.log lines about the parameters its node and the
launch file do not share, the one-line error of the ones that crash; and, for each with a ROS 1
twin in tests/submissions/berkeley/, the same map from the ROS 1 form of the same drive."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.testing
import pytest

from occugrid import bags
from occugrid.assignments.berkeley import BerkeleyRun, run_berkeley
from occugrid.assignments.berkeley_ros2 import Ros2Run, run_berkeley_ros2
from occugrid.errors import NodeError, SubmissionError

ROOT = Path(__file__).resolve().parents[1]
SUBMISSIONS = ROOT / "tests" / "submissions" / "berkeley_ros2"
ROS1_SUBMISSIONS = ROOT / "tests" / "submissions" / "berkeley"
REFERENCE = ROOT / "reference_solution" / "berkeley_ros2" / "mapping"
SEC = 1_000_000_000
DRIVE_SECONDS = 20
HIGH = math.log(0.97 / 0.03)  # the occupied threshold in log-odds; the free one is -HIGH
ROLL_PITCH = "Robot roll/pitch too large."

# submission -> (occupied, free) voxels of its map of the drive
MAPS = {
    "perray_walk": (28, 37),
    "reference": (28, 38),
    "declare_value": (28, 37),  # declares through the return value: the walk's map
    "bug_sin_cos_swapped": (51, 17),
    "bug_no_clamping": (29, 36),
    "bug_not_once_per_ray": (13, 52),
    "bug_pose_ignored": (46, 24),
    "bug_position_not_added": (39, 22),
    "bug_resolution_num_minus_1": (27, 29),
    "bug_thresholds_wrong_side": (25, 40),
    "bug_free_drift": (34, 13),
    "bug_probabilities_not_log_odds": (65, 0),
    "bug_quaternion_xyzw": (52, 31),
    "walk_coarse_step": (29, 36),
    "walk_whole_voxel_step": (31, 31),
    # the launch's value never reaches the node: the walk's map on the node's own defaults
    "bug_param_not_read": (28, 37),
    "bug_sensor_topic_name": (28, 37),
    "declares_x_num": (105, 589),  # its 100 x 100 grid
}
SHAPES = {"declares_x_num": (100, 100)}  # the others: the launch's 25 x 25
# submission -> (launch parameters the node never declared, declared ones the launch never set)
PARAMETERS = {
    "declares_x_num": (
        ["x/max", "x/min", "x/num", "y/max", "y/min", "y/num"],
        {"x_num": 100, "x_min": -10.0, "x_max": 10.0, "y_num": 100, "y_min": -10.0, "y_max": 10.0},
    ),
    "bug_param_not_read": (["x/num", "y/num"], {"x_num": 25, "y_num": 25}),
    "bug_sensor_topic_name": (["topics/sensor"], {"sensor_topic": "/scan"}),
}
# the ROS 2 submissions with a ROS 1 form of the same code in tests/submissions/berkeley/
TWINS = (
    "perray_walk",
    "bug_sin_cos_swapped",
    "bug_no_clamping",
    "bug_not_once_per_ray",
    "bug_pose_ignored",
    "bug_position_not_added",
    "bug_resolution_num_minus_1",
    "bug_thresholds_wrong_side",
    "bug_free_drift",
    "bug_probabilities_not_log_odds",
    "bug_param_not_read",
    "walk_coarse_step",
    "walk_whole_voxel_step",
)


class Drive(NamedTuple):
    ros1: Path
    ros2: Path


def _first_seconds(source: Path, target: Path, fmt: bags.BagFormat) -> Path:
    """The first DRIVE_SECONDS of a shipped bag's /scan, /tf and /tf_static, as `fmt` (ROS 2:
    /scan offered as the lidar offers it, SensorDataQoS)."""
    records = list(bags.read_messages(source, ["/scan", "/tf", "/tf_static"]))
    end = records[0].timestamp + DRIVE_SECONDS * SEC
    kept = [(r.topic, r.timestamp, r.msg) for r in records if r.timestamp < end]
    qos = None if fmt == "ros1" else {"/scan": bags.SENSOR_DATA_QOS}
    return bags.write_bag(target, kept, fmt, latched=["/tf_static"], qos=qos)


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Drive:
    """The drive of bags/berkeley/lab_room.bag and bags/berkeley_ros2/lab_room (the same
    messages but for header seq), cut to its first 20 s in each form (ROS 2: mcap)."""
    folder = tmp_path_factory.mktemp("drive")
    return Drive(
        _first_seconds(ROOT / "bags" / "berkeley" / "lab_room.bag", folder / "lab.bag", "ros1"),
        _first_seconds(ROOT / "bags" / "berkeley_ros2" / "lab_room", folder / "lab", "mcap"),
    )


def submission(name: str) -> Path:
    if name == "reference":
        return REFERENCE
    folder = SUBMISSIONS / name
    return folder if folder.is_dir() else SUBMISSIONS / f"{name}.py"


@pytest.fixture(scope="module")
def ros2_run(drive: Drive) -> Callable[[str], Ros2Run]:
    """A known ROS 2 submission's run of the drive with the lab's launch file, once each."""
    runs: dict[str, Ros2Run] = {}

    def run(name: str) -> Ros2Run:
        if name not in runs:
            runs[name] = run_berkeley_ros2(drive.ros2, submission(name), seed=0)
        return runs[name]

    return run


def counts(grid: np.ndarray) -> tuple[int, int]:
    return int((grid > 0).sum()), int((grid < 0).sum())


def kit_lines(run: Ros2Run) -> list[str]:
    """node.log's lines of the kit about the parameters (not the node's own)."""
    return [line for line in run.log_text().splitlines() if line.startswith("[WARN] [occugrid]")]


def numpy_message(name: str) -> str:
    """What numpy 2 says of a name it removed."""
    with pytest.raises(AttributeError) as caught:
        getattr(np, name)
    return str(caught.value)


# -- the maps ------------------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:overflow encountered in exp")  # the lab's colormap, unclamped
@pytest.mark.parametrize("name", sorted(MAPS))
def test_each_known_submission_maps_the_drive(
    ros2_run: Callable[[str], Ros2Run], name: str
) -> None:
    run = ros2_run(name)
    assert run.scans == 100
    assert run.grid is not None and run.grid.shape == SHAPES.get(name, (25, 25))
    assert counts(run.grid) == MAPS[name]
    assert run.callback_errors == []
    undeclared, unset = PARAMETERS.get(name, ([], {}))
    assert (run.undeclared, run.unset) == (undeclared, unset)


@pytest.mark.filterwarnings("ignore:overflow encountered in exp")
@pytest.mark.parametrize("name", TWINS)
def test_ros2_form_makes_its_ros1_twins_map_of_the_same_drive(
    ros2_run: Callable[[str], Ros2Run], drive: Drive, name: str
) -> None:
    ros1 = run_berkeley(drive.ros1, ROS1_SUBMISSIONS / f"{name}.py", seed=0)
    ros2 = ros2_run(name)
    assert ros1.grid is not None and ros2.grid is not None
    assert ros1.scans == ros2.scans == 100
    assert np.array_equal(ros1.grid, ros2.grid)


def test_bugs_make_maps_other_than_the_walks(ros2_run: Callable[[str], Ros2Run]) -> None:
    walk = ros2_run("perray_walk").grid
    same = [
        name
        for name in MAPS
        if name.startswith("bug_") and np.array_equal(ros2_run(name).grid, walk)  # type: ignore[arg-type]
    ]
    assert same == ["bug_param_not_read", "bug_sensor_topic_name"]  # on the launch's defaults


@pytest.mark.filterwarnings("ignore:overflow encountered in exp")
def test_unclamped_and_wrong_side_updates_go_past_the_thresholds(
    ros2_run: Callable[[str], Ros2Run],
) -> None:
    unclamped = ros2_run("bug_no_clamping").grid
    wrong_side = ros2_run("bug_thresholds_wrong_side").grid
    walk = ros2_run("perray_walk").grid
    assert unclamped is not None and wrong_side is not None and walk is not None
    assert unclamped.max() > 10 * HIGH and unclamped.min() < -100 * HIGH
    # max() for occupied, min() for free: the first update of a voxel jumps past its threshold
    assert np.abs(wrong_side[wrong_side != 0]).min() == pytest.approx(HIGH)
    assert walk.max() == pytest.approx(HIGH) and walk.min() == pytest.approx(-HIGH)


def test_probabilities_for_log_odds_leave_no_voxel_free(
    ros2_run: Callable[[str], Ros2Run],
) -> None:
    grid = ros2_run("bug_probabilities_not_log_odds").grid
    assert grid is not None
    # update/free 0.3 is added as +0.3, and max(0.03, ...) never stops it
    assert grid.min() == 0.0 and grid.max() > 10 * HIGH


# -- the quaternion ------------------------------------------------------------------------------


def test_quaternion_in_xyzw_order_warns_of_roll_and_pitch_and_turns_the_map(
    ros2_run: Callable[[str], Ros2Run],
) -> None:
    bug, walk = ros2_run("bug_quaternion_xyzw"), ros2_run("perray_walk")
    warnings = [r.text for r in bug.log if r.level == "WARN"]
    assert warnings == [ROLL_PITCH] * 84  # of 100 scans: where the heading is beyond 0.1 rad
    assert [r for r in walk.log if r.level == "WARN"] == []
    assert bug.grid is not None and walk.grid is not None
    assert not np.array_equal(bug.grid, walk.grid)


# -- parameters the node and the launch file do not share ----------------------------------------


def test_grid_declared_under_the_arg_names_ignores_the_command_line(
    ros2_run: Callable[[str], Ros2Run], drive: Drive
) -> None:
    name = "bug_param_not_read"
    run = run_berkeley_ros2(drive.ros2, submission(name), overrides={"x_num": "50"}, seed=0)
    assert run.grid is not None and run.grid.shape == (25, 25)
    assert np.array_equal(run.grid, ros2_run(name).grid)  # type: ignore[arg-type]
    assert run.notes == ["the map's shape is (25, 25), the launch file's x/num, y/num are (50, 25)"]
    assert kit_lines(run) == [
        "[WARN] [occugrid]: the launch file (demo.launch.xml) sets parameter 'x/num' = 50, which "
        "the node never declares: rclpy ignores it (declare it under this name to use it)",
        "[WARN] [occugrid]: the launch file (demo.launch.xml) sets parameter 'y/num' = 25, which "
        "the node never declares: rclpy ignores it (declare it under this name to use it)",
        "[WARN] [occugrid]: the node declares parameter 'x_num', which the launch file "
        "(demo.launch.xml) does not set: it ran with its default 25",
        "[WARN] [occugrid]: the node declares parameter 'y_num', which the launch file "
        "(demo.launch.xml) does not set: it ran with its default 25",
    ]
    ros1 = run_berkeley(drive.ros1, ROS1_SUBMISSIONS / f"{name}.py", overrides={"x_num": "50"})
    assert np.array_equal(ros1.grid, run.grid)  # type: ignore[arg-type]
    assert ros1.notes == run.notes


def test_sensor_topic_declared_under_the_arg_name_runs_on_the_nodes_default(
    ros2_run: Callable[[str], Ros2Run], drive: Drive, tmp_path: Path
) -> None:
    assert kit_lines(ros2_run("bug_sensor_topic_name")) == [
        "[WARN] [occugrid]: the launch file (demo.launch.xml) sets parameter 'topics/sensor' = "
        "'/scan', which the node never declares: rclpy ignores it (declare it under this name to "
        "use it)",
        "[WARN] [occugrid]: the node declares parameter 'sensor_topic', which the launch file "
        "(demo.launch.xml) does not set: it ran with its default '/scan'",
    ]
    # the drive with its scans on /scan_filtered, and the launch told so
    renamed = [
        ("/scan_filtered" if r.topic == "/scan" else r.topic, r.timestamp, r.msg)
        for r in bags.read_messages(drive.ros2)
    ]
    bag = bags.write_bag(tmp_path / "filtered", renamed, "mcap", latched=["/tf_static"],
                         qos={"/scan_filtered": bags.SENSOR_DATA_QOS})  # fmt: skip
    topic = {"sensor_topic": "/scan_filtered"}
    walk = run_berkeley_ros2(bag, submission("perray_walk"), overrides=topic, seed=0)
    assert walk.scans == 100 and np.array_equal(walk.grid, ros2_run("perray_walk").grid)  # type: ignore[arg-type]
    bug = run_berkeley_ros2(bag, submission("bug_sensor_topic_name"), overrides=topic, seed=0)
    assert bug.scans == 0
    assert bug.grid is not None and not bug.grid.any()
    assert (
        "the node subscribes to /scan (sensor_msgs/LaserScan), which the bag does not carry (its "
        "LaserScan topics: /scan_filtered)"
    ) in bug.notes


# -- the ones that crash -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "error", "line", "missing"),
    [
        (
            "bug_numpy1_import",
            SubmissionError,
            "importing the submission failed: {source}:16 in <module>: ImportError: cannot import "
            "name 'Tester' from 'numpy.testing' ({numpy_testing})",
            "numpy.testing.Tester",
        ),
        # run_berkeley_ros2 alone runs it as it is; `occugrid run` and the sandbox resolve np.float_
        (
            "numpy1_names",
            NodeError,
            "the node crashed before spinning: {source}:38 in __init__: AttributeError: {float_}",
            "numpy.float_",
        ),
    ],
)
def test_numpy_1x_code_fails_with_the_kits_numpy_note_as_in_ros1(
    drive: Drive, name: str, error: type[Exception], line: str, missing: str
) -> None:
    source = submission(name)
    with pytest.raises(error) as caught:
        run_berkeley_ros2(drive.ros2, source)
    note = (
        f"{missing} does not exist in numpy {np.__version__}, which the kit runs (code written "
        "for numpy 1.x may use names numpy 2 removed): use its numpy 2 replacement"
    )
    first = line.format(
        source=source, numpy_testing=numpy.testing.__file__, float_=numpy_message("float_")
    )
    assert str(caught.value) == f"{first}; {note}"
    with pytest.raises(error) as ros1:
        run_berkeley(drive.ros1, ROS1_SUBMISSIONS / f"{name}.py")
    assert str(ros1.value).endswith(f"; {note}")


def test_get_parameter_without_declaring_stops_the_node_in_load_parameters(
    drive: Drive,
) -> None:
    source = submission("bug_get_without_declare")
    with pytest.raises(NodeError) as caught:
        run_berkeley_ros2(drive.ros2, source)
    assert str(caught.value) == (
        f"the node crashed before spinning: {source}:49 in load_parameters: "
        "ParameterNotDeclaredException: Invalid access to undeclared parameter(s): x/num"
    )
    run: BerkeleyRun = caught.value.run  # type: ignore[attr-defined]
    assert run.scans == 0
    log = run.log_text()
    assert "Traceback (most recent call last):" in log
    assert f'File "{source}", line 49, in load_parameters' in log
