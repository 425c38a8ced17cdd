"""Grading a Berkeley package as it runs: its own launch file (ROS 2: demo.launch.xml, else
demo.launch.py, run in the sandbox) and console_scripts entry point, the values its launch hands
the node in either form (the reference gets the same), a misnamed parameter costing checkpoint
1's tests only, topics and frames under overrides advising, the course's launch names
(`--launch`: the 2026-03 starter, on grade and in the Gradescope zip), and a broken launch file
failing that submission's tests with one line while the class goes on.

The known submissions are under tests/submissions/berkeley_ros2/ and tests/submissions/berkeley/
(packages written as a hurried student writes them); the bag is a 5-second drive
(`berkeley_bags.drive_records`)."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest
from autograder_root import run_autograder, unpack
from berkeley_bags import drive_records, write

from grader.berkeley.grade import BerkeleyGrade, BerkeleyInputs, BerkeleyReference, grade_berkeley
from grader.berkeley.hints import HINT_ONCE_PER_RAY
from grader.berkeley.scenarios import SCENARIOS
from grader.sandbox import Limits
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "berkeley_ros2" / "mapping"
KNOWN = ROOT / "tests" / "submissions" / "berkeley_ros2"
LAUNCH_2026 = ROOT / "tests" / "fixtures" / "berkeley_ros2" / "demo_2026_03.launch.xml"
LIMITS = Limits(wall_seconds=300, startup_seconds=20, first_callback_seconds=20)
GRID = [f"declared/{a}/{k}" for a in ("x", "y") for k in ("num", "min", "max")]
SCANS = [f"scan/{s.name}" for s in SCENARIOS]
OWN_LAUNCH = (
    "Graded with your package's own launch file (launch/demo.launch.xml) and the console_scripts "
    "entry point its node names, as the course's checkoff runs it."
)
OWN_LAUNCH_ROS1 = (
    "Graded with your package's own launch file (launch/demo.launch) and the script its node "
    "names, as the course's checkoff runs it."
)


@pytest.fixture(scope="module")
def inputs() -> BerkeleyInputs:
    return BerkeleyInputs(ros=2)


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The module's reference cache, as `--cache` lays it out (ROS 2's under berkeley_ros2/):
    the command-line gradings below reuse the reference's runs the others made."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def reference(cache: Path) -> BerkeleyReference:
    return BerkeleyReference(REFERENCE, cache / "berkeley_ros2", LIMITS, ros=2)


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write(tmp_path_factory.mktemp("bags") / "drive.bag", drive_records())


def _grade(
    submission: Path,
    inputs: BerkeleyInputs,
    reference: BerkeleyReference,
    bags: list[Path] | None = None,
) -> BerkeleyGrade:
    return grade_berkeley(submission, bags or [], reference, inputs, limits=LIMITS)


def _failed(grade: BerkeleyGrade) -> list[str]:
    return [r.test_id for r in grade.results if not r.passed]


def test_entry_point_named_mapper_with_a_matching_launch_passes_both_checkpoints(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(KNOWN / "entry_point_mapper", inputs, reference)
    assert _failed(grade) == []
    assert grade.checkpoints == {"1": True, "2": True}
    assert grade.notes == [OWN_LAUNCH]


def test_launch_changing_a_default_is_graded_by_the_values_it_hands_the_node(
    inputs: BerkeleyInputs, reference: BerkeleyReference, drive: Path
) -> None:
    grade = _grade(KNOWN / "launch_changes_default", inputs, reference, [drive])
    assert _failed(grade) == []
    assert grade.checkpoints == {"1": True, "2": True}
    defaults = next(r for r in grade.results if r.test_id == "parameters/defaults")
    rows = {row.expected.attribute: row.expected.value for row in defaults.rows}
    assert (rows["_x_num"], rows["_y_num"], rows["_x_res"]) == (40, 40, 0.5)
    bag = next(r for r in grade.results if r.test_id == "bag/drive")
    # the reference ran with the launch's 40 x 40 grid too: the maps compare like with like
    assert bag.mine is not None and bag.right is not None
    assert bag.mine.shape == bag.right.shape == (40, 40)
    assert grade.notes == [
        OWN_LAUNCH,
        "Your launch file changes the course's defaults (x/num 25 -> 40, y/num 25 -> 40): graded "
        "with the values it hands your node, and the reference ran with them too.",
    ]


def test_x_num_declared_for_x_slash_num_costs_checkpoint_1_only(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(KNOWN / "declares_x_num", inputs, reference)
    assert _failed(grade) == ["parameters/defaults", "parameters/overrides", *GRID]
    assert grade.checkpoints == {"1": False, "2": True}
    declared = next(r for r in grade.results if r.test_id == "declared/x/num")
    assert declared.detail == (
        "The launch file passes 'x/num' (25) but the node declares 'x_num' (default 100): "
        "rclpy ignores 'x/num' and the node ran with 100; declare 'x/num'."
    )
    # the same node default as the launch's value: invisible under the defaults, still a test
    x_min = next(r for r in grade.results if r.test_id == "declared/x/min")
    assert x_min.declared_as == "x_min" and x_min.role == "gating"
    said = [n for n in grade.notes if n.startswith("Your node declares")]
    assert said == [
        "Your node declares 'x_num' for 'x/num', 'x_min' for 'x/min', 'x_max' for 'x/max', "
        "'y_num' for 'y/num', 'y_min' for 'y/min', 'y_max' for 'y/max': checkpoint 1's "
        "declared/* tests count that; checkpoint 2's runs handed the launch's values under your "
        "names as well, so the map tests measure your mapping."
    ]


def test_x_num_declared_with_a_walk_not_once_per_ray_fails_both_checkpoints(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(KNOWN / "declares_x_num_not_once_per_ray", inputs, reference)
    failed = _failed(grade)
    assert failed[: 2 + len(GRID)] == ["parameters/defaults", "parameters/overrides", *GRID]
    assert "scan/ray_along_x" in failed and "scan/two_rays_same_voxels" in failed
    assert grade.checkpoints == {"1": False, "2": False}
    assert HINT_ONCE_PER_RAY in grade.hints
    scan = next(r for r in grade.results if r.test_id == "scan/ray_along_x")
    assert not scan.detail.startswith("The map has shape")  # measured on the launch's grid


def test_topics_and_frames_declared_under_other_names_are_advice(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(KNOWN / "declares_topic_names", inputs, reference)
    advice = ["declared/frames/fixed", "declared/frames/sensor", "declared/topics/vis"]
    advice += ["declared/topics/sensor", "parameters/overrides/topics"]
    advice.append("parameters/overrides/frames")
    assert sorted(_failed(grade)) == sorted(advice)
    assert {r.test_id: r.role for r in grade.results if r.test_id in advice} == dict.fromkeys(
        advice, "advice"
    )
    sensor = next(r for r in grade.results if r.test_id == "declared/topics/sensor")
    assert sensor.declared_as == "sensor_topic"
    # the override run (sensor_topic:=/scan_alt) still shows the node keeps /scan: advice, as
    # the checkoff never changes a topic from the command line; the grid's overrides gate
    topics = next(r for r in grade.results if r.test_id == "parameters/overrides/topics")
    assert topics.name == (
        "Checkpoint 1: topics under overrides (sensor_topic:=/scan_alt vis_topic:=/vis/alt)"
    )
    assert topics.detail.splitlines()[:2] == [
        "self._sensor_topic = '/scan': expected '/scan_alt' (topics/sensor)",
        "self._vis_topic = '/vis/map': expected '/vis/alt' (topics/vis)",
    ]
    frames = next(r for r in grade.results if r.test_id == "parameters/overrides/frames")
    assert frames.detail.splitlines()[0] == (
        "self._sensor_frame = 'base_link': expected 'base_footprint' (frames/sensor)"
    )
    overridden = next(r for r in grade.results if r.test_id == "parameters/overrides")
    assert overridden.passed and overridden.role == "gating"
    assert overridden.detail == (
        "load_parameters() returned True; the 13 attributes of the grid, the update constants "
        "and random_downsample hold the values the command line set, and the map has shape "
        "(50, 40)."
    )
    assert grade.checkpoints == {"1": True, "2": True}


def test_package_without_a_launch_file_runs_with_the_courses(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(KNOWN / "no_launch_file", inputs, reference)
    assert _failed(grade) == []
    assert grade.checkpoints == {"1": True, "2": True}
    assert grade.notes == []


def test_a_python_launch_file_is_found_as_ros2_launch_finds_demo_launch_py(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    # no demo.launch.xml: its demo.launch.py runs (in the sandbox) exec 'mapper' with y_num 30
    grade = _grade(KNOWN / "launch_py", inputs, reference)
    assert _failed(grade) == []
    assert grade.checkpoints == {"1": True, "2": True}
    defaults = next(r for r in grade.results if r.test_id == "parameters/defaults")
    rows = {row.expected.attribute: row.expected.value for row in defaults.rows}
    assert (rows["_x_num"], rows["_y_num"]) == (25, 30)
    assert grade.notes == [
        OWN_LAUNCH.replace("demo.launch.xml", "demo.launch.py"),
        "Your launch file changes the course's defaults (y/num 25 -> 30): graded with the "
        "values it hands your node, and the reference ran with them too.",
    ]


@pytest.mark.parametrize(
    ("package", "line"),
    [
        (
            "two_launch_files",
            "/solution/mapping: 2 launch files named demo.launch.xml (demo.launch.xml, "
            "launch/demo.launch.xml); ros2 launch refuses to choose: keep one",
        ),
        (
            "launch_does_not_parse",
            "/solution/mapping/launch/demo.launch.xml:49: malformed XML: mismatched tag (column 3)",
        ),
        (
            "launch_includes_outside",
            "/solution/mapping/launch/demo.launch.xml: includes /solution/mapping/launch/../../"
            "shared/turtlebot_defaults.launch.xml, which is outside the package "
            "(/solution/mapping): the grader runs the package's own files only",
        ),
        (
            "launch_py_raises",
            "/solution/mapping/launch/demo.launch.py:41: generate_launch_description() raised "
            "NameError: name 'LaunchConfiguraton' is not defined",
        ),
        (
            "launch_exec_missing",
            "/solution/mapping/setup.py: no console_scripts entry point 'mapping_node.py' (the "
            "launch file's exec=); it has: mapping_node (ROS 2 runs the console script: "
            'exec="mapping_node")',
        ),
    ],
)
def test_a_broken_launch_file_fails_every_test_with_one_line_naming_it(
    inputs: BerkeleyInputs, reference: BerkeleyReference, package: str, line: str
) -> None:
    grade = _grade(KNOWN / package, inputs, reference)
    assert all(not r.passed for r in grade.results)
    assert grade.checkpoints == {"1": False, "2": False}
    assert all(line in r.detail for r in grade.results), [r.detail for r in grade.results]


def test_2026_03_starters_solved_twin_grades_c_with_its_launch_on_the_command_line(
    tmp_path: Path, cache: Path, drive: Path
) -> None:
    out = tmp_path / "out"
    args = ["grade", "berkeley_ros2", str(KNOWN / "solved_2026_03.py"), "--out", str(out)]
    args += [
        "--launch",
        str(LAUNCH_2026),
        "--bags",
        str(drive),
    ]
    assert main([*args, "--cache", str(cache)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["extra_data"]["checkpoints"] == {"1": True, "2": True}
    ids = [t["extra_data"]["id"] for t in results["tests"]]
    assert "declared/x_num_param" in ids and "declared/x/num" not in ids
    declared = next(t for t in results["tests"] if t["extra_data"]["id"] == "declared/x_num_param")
    assert declared["output"].startswith("The node declares 'x_num_param' (INTEGER)")


def test_gradescope_zip_built_with_the_2026_03_launch_gives_its_solved_twin_full_marks(
    tmp_path: Path, drive: Path
) -> None:
    out = tmp_path / "autograder.zip"
    args = ["gradescope", "berkeley_ros2", "--out", str(out), "--launch", str(LAUNCH_2026)]
    args += ["--bags", str(drive), "--wall-seconds", "300"]
    assert main(args) == 0
    root = unpack(
        out, tmp_path / "root", {"occupancy_grid_2d.py": (KNOWN / "solved_2026_03.py").read_text()}
    )
    config = json.loads((root / "source" / "autograder.json").read_text())
    assert config["launch"] == "course_launch/demo_2026_03.launch.xml"
    shipped = root / "source" / config["launch"]
    assert shipped.read_bytes() == LAUNCH_2026.read_bytes()
    results = run_autograder(root)
    assert results["extra_data"]["checkpoints"] == {"1": True, "2": True}
    assert [t["status"] for t in results["tests"]] == ["passed"] * 29
    assert results["score"] == 23.0
    ids = [t["extra_data"]["id"] for t in results["tests"]]
    assert "declared/x_num_param" in ids and "declared/x/num" not in ids


def test_gradescope_of_the_ros1_form_refuses_a_launch_file_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [
        "gradescope",
        "berkeley",
        "--out",
        str(tmp_path / "a.zip"),
        "--launch",
        str(LAUNCH_2026),
    ]
    assert main(args) == 2
    assert capsys.readouterr().err.strip() == (
        f"occugrid: error: {LAUNCH_2026}: --launch grades the ROS 2 form of the lab "
        "(berkeley_ros2), not berkeley"
    )
    assert not (tmp_path / "a.zip").exists()


def test_grade_all_of_a_mixed_class_gives_each_package_its_own_checkpoints(
    tmp_path: Path, cache: Path, drive: Path
) -> None:
    class_dir = tmp_path / "class"
    for name in ("entry_point_mapper", "declares_x_num", "launch_exec_missing"):
        shutil.copytree(KNOWN / name, class_dir / name)
    out = tmp_path / "out"
    args = ["grade-all", "berkeley_ros2", str(class_dir), "--out", str(out), "--jobs", "2"]
    args += ["--bags", str(drive)]
    assert main([*args, "--cache", str(cache)]) == 0
    checkpoints = {
        name: json.loads((out / name / "results.json").read_text())["extra_data"]["checkpoints"]
        for name in ("entry_point_mapper", "declares_x_num", "launch_exec_missing")
    }
    assert checkpoints == {
        "entry_point_mapper": {"1": True, "2": True},
        "declares_x_num": {"1": False, "2": True},
        "launch_exec_missing": {"1": False, "2": False},
    }
    with (out / "grades.csv").open() as f:
        rows = {r["student"]: (r["checkpoint_1"], r["checkpoint_2"]) for r in csv.DictReader(f)}
    assert rows == {
        "entry_point_mapper": ("yes", "yes"),
        "declares_x_num": ("no", "yes"),
        "launch_exec_missing": ("no", "no"),
    }


@pytest.fixture(scope="module")
def reference1(tmp_path_factory: pytest.TempPathFactory) -> BerkeleyReference:
    folder = tmp_path_factory.mktemp("cache1")
    return BerkeleyReference(ROOT / "reference_solution" / "berkeley" / "mapping", folder, LIMITS)


def test_ros1_package_whose_launch_runs_a_script_named_mapper_passes_both_checkpoints(
    reference1: BerkeleyReference,
) -> None:
    package = ROOT / "tests" / "submissions" / "berkeley" / "script_named_mapper"
    grade = _grade(package, BerkeleyInputs(ros=1), reference1)
    assert _failed(grade) == []
    assert grade.checkpoints == {"1": True, "2": True}
    assert grade.notes == [OWN_LAUNCH_ROS1]


def test_ros1_launch_changing_a_default_is_graded_by_the_values_it_hands_the_node(
    reference1: BerkeleyReference, drive: Path
) -> None:
    package = ROOT / "tests" / "submissions" / "berkeley" / "launch_changes_default"
    grade = _grade(package, BerkeleyInputs(ros=1), reference1, [drive])
    # the missing/* runs leave each parameter out of the package's own launch: Initialize()
    # returns False without it, as it does without it in the course's
    assert _failed(grade) == []
    assert grade.checkpoints == {"1": True, "2": True}
    missing = [r.test_id for r in grade.results if r.test_id.startswith("missing/")]
    assert missing == [
        "missing/x/num",
        "missing/y/max",
        "missing/update/free_threshold",
        "missing/topics/sensor",
        "missing/frames/fixed",
    ]
    defaults = next(r for r in grade.results if r.test_id == "parameters/defaults")
    rows = {row.expected.attribute: row.expected.value for row in defaults.rows}
    assert (rows["_x_num"], rows["_y_num"], rows["_x_res"]) == (40, 40, 0.5)
    bag = next(r for r in grade.results if r.test_id == "bag/drive")
    assert bag.mine is not None and bag.right is not None
    assert bag.mine.shape == bag.right.shape == (40, 40)
    assert grade.notes == [
        OWN_LAUNCH_ROS1,
        "Your launch file changes the course's defaults (x/num 25 -> 40, y/num 25 -> 40): graded "
        "with the values it hands your node, and the reference ran with them too.",
    ]
