"""Grading the ROS 2 form of the Berkeley lab: the sandboxed rclpy node, checkpoint 1's
declared/NAME tests, checkpoint 2 against the ROS 2 reference, the commands telling the form
per submission, the self-check and the Gradescope zip of berkeley_ros2."""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from autograder_root import run_autograder

from grader.berkeley.check import check_berkeley
from grader.berkeley.grade import (
    BerkeleyGrade,
    BerkeleyInputs,
    BerkeleyReference,
    grade_berkeley,
)
from grader.berkeley.hints import MISTAKES
from grader.berkeley.runs import copy_solution
from grader.berkeley.scenarios import SCENARIOS
from grader.sandbox import Limits
from occugrid.cli import main
from occugrid.errors import SubmissionError

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "berkeley_ros2" / "mapping"
TEMPLATE = ROOT / "student_template" / "berkeley_ros2" / "mapping"
KNOWN = ROOT / "tests" / "submissions" / "berkeley_ros2"
HOSTILE = ROOT / "tests" / "submissions" / "berkeley_ros2_hostile"
BAG = ROOT / "bags" / "berkeley_ros2" / "lab_room"
LIMITS = Limits(wall_seconds=300, startup_seconds=20, first_callback_seconds=20)
LAUNCH_PARAMETERS = [
    "frames/fixed", "frames/sensor", "topics/vis", "topics/sensor", "x/num", "x/min", "x/max",
    "y/num", "y/min", "y/max", "update/occupied", "update/occupied_threshold", "update/free",
    "update/free_threshold", "random_downsample",
]  # fmt: skip
TEST_IDS = [
    "parameters/defaults",
    "parameters/overrides",
    "parameters/overrides/topics",
    "parameters/overrides/frames",
    *(f"declared/{name}" for name in LAUNCH_PARAMETERS),
    *(f"scan/{s.name}" for s in SCENARIOS),
    "downsampling",
    "bag/lab_room",
]


@pytest.fixture(scope="module")
def inputs() -> BerkeleyInputs:
    return BerkeleyInputs(ros=2)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> BerkeleyReference:
    return BerkeleyReference(REFERENCE, tmp_path_factory.mktemp("cache"), LIMITS, ros=2)


def _grade(
    submission: Path, inputs: BerkeleyInputs, reference: BerkeleyReference, bags: list[Path]
) -> BerkeleyGrade:
    return grade_berkeley(submission, bags, reference, inputs, limits=LIMITS)


def _verdicts(grade: BerkeleyGrade) -> dict[str, bool]:
    return {r.test_id: r.passed for r in grade.results}


def test_ros2_reference_passes_every_test_of_both_checkpoints(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(REFERENCE, inputs, reference, [BAG])
    assert [r.test_id for r in grade.results] == TEST_IDS
    assert all(_verdicts(grade).values())
    assert grade.checkpoints == {"1": True, "2": True}
    assert grade.ros == 2
    # the four declared/topics|frames/* tests and the topics and frames under overrides advise
    # (grader/roles.json): 29 tests, 23 points
    assert sum(r.points for r in grade.results if r.role == "gating") == 23.0
    declared = next(r for r in grade.results if r.test_id == "declared/x/num")
    assert declared.detail == "The node declares 'x/num' (INTEGER) and got the launch file's 25."


def test_ros2_reference_makes_the_ros1_scenario_maps_exactly(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    runs = reference.runs(inputs.scenario_specs())
    for scenario in SCENARIOS:
        shipped = np.load(ROOT / "correct_maps" / "berkeley" / "scenarios" / f"{scenario.name}.npy")
        assert np.array_equal(runs[scenario.name].grid, shipped), scenario.name


def test_node_declaring_x_num_fails_the_grid_declarations_naming_both_names(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(KNOWN / "declares_x_num", inputs, reference, [])
    failed = [test for test, ok in _verdicts(grade).items() if not ok]
    grid = [f"declared/{a}/{k}" for a in ("x", "y") for k in ("num", "min", "max")]
    # checkpoint 2's runs hand the values under the node's names too: only checkpoint 1 fails
    assert failed == ["parameters/defaults", "parameters/overrides", *grid]
    declared = next(r for r in grade.results if r.test_id == "declared/x/num")
    assert declared.declared_as == "x_num"
    assert declared.detail == (
        "The launch file passes 'x/num' (25) but the node declares 'x_num' (default 100): "
        "rclpy ignores 'x/num' and the node ran with 100; declare 'x/num'."
    )
    assert grade.checkpoints == {"1": False, "2": True}


def test_handouts_ros2_walk_passes_both_checkpoints(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(KNOWN / "perray_walk", inputs, reference, [BAG])
    assert [r.test_id for r in grade.results] == TEST_IDS
    assert grade.checkpoints == {"1": True, "2": True}


def test_ros2_sin_cos_swap_is_named_by_the_ros1_mistakes_maps(
    inputs: BerkeleyInputs, reference: BerkeleyReference, tmp_path: Path
) -> None:
    package = tmp_path / "mapping"
    shutil.copytree(KNOWN / "perray_walk" / "src" / "mapping", package)
    module = package / "mapping" / "occupancy_grid_2d.py"
    text = module.read_text()
    swapped = text.replace("np.cos(", "np.COS(").replace("np.sin(", "np.cos(")
    swapped = swapped.replace("np.COS(", "np.sin(")
    assert swapped != text
    module.write_text(swapped)
    grade = _grade(package, inputs, reference, [BAG])
    assert grade.checkpoints == {"1": True, "2": False}
    assert MISTAKES["SinCosSwapped"] in grade.hints


@pytest.mark.parametrize(
    ("fixture", "reason"),
    [
        ("raises_in_init.py", "RuntimeError: forgot to finish __init__"),
        ("never_spins.py", "start-up"),
        ("floods_the_log.py", "RuntimeError: gave up after flooding"),
    ],
)
def test_hostile_ros2_node_gets_verdicts_with_the_reason(
    fixture: str, reason: str, inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(HOSTILE / fixture, inputs, reference, [])
    assert grade.checkpoints == {"1": False, "2": False}
    defaults = grade.results[0]
    assert defaults.test_id == "parameters/defaults"
    assert reason in defaults.detail
    assert not any(r.passed for r in grade.results)


def test_ros2_node_declaring_nothing_fails_every_declared_test(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    grade = _grade(HOSTILE / "declares_nothing.py", inputs, reference, [])
    verdicts = _verdicts(grade)
    assert [t for t in verdicts if t.startswith("declared/")] == [
        f"declared/{n}" for n in LAUNCH_PARAMETERS
    ]
    assert not any(ok for t, ok in verdicts.items() if t.startswith("declared/"))
    assert verdicts["parameters/defaults"] is True  # its hard-coded values are the defaults'
    assert verdicts["parameters/overrides"] is False
    sensor = next(r for r in grade.results if r.test_id == "declared/topics/sensor")
    said, advice = sensor.detail.splitlines()
    assert said == (
        "The launch file passes 'topics/sensor' ('/scan') but the node declares no parameter "
        "of that name, nor one like it (declared and not set by the launch: none): rclpy "
        "ignores 'topics/sensor'; declare it, self.declare_parameter('topics/sensor', '/scan')."
    )
    assert advice.startswith("Advice, not counted for the checkpoint: the checkoff has students")


def test_self_check_of_reference_and_template_gives_the_grades_verdicts(
    inputs: BerkeleyInputs, reference: BerkeleyReference
) -> None:
    maps = ROOT / "correct_maps" / "berkeley_ros2"
    for solution in (REFERENCE, TEMPLATE):
        checked = check_berkeley(solution, [BAG], maps, limits=LIMITS, ros=2)
        graded = _grade(solution, inputs, reference, [BAG])
        assert _verdicts(checked) == _verdicts(graded), solution
        assert checked.checkpoints == graded.checkpoints
    assert graded.checkpoints == {"1": False, "2": False}
    defaults = graded.results[0].detail.splitlines()
    assert "self._x_num = 1: expected 25 (x/num)" in defaults
    assert "self._sensor_topic = '/todo/sensor_topic': expected '/scan' (topics/sensor)" in defaults
    assert "self._map has shape (1, 1), expected (25, 25): np.zeros((x_num, y_num))." in defaults


def test_grade_berkeley_ros2_of_the_template_exits_0_with_ros_2_results(tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = ["grade", "berkeley_ros2", str(TEMPLATE), "--out", str(out), "--bags", str(BAG)]
    assert main([*args, "--cache", str(tmp_path / "cache")]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["extra_data"]["ros"] == 2
    assert results["extra_data"]["checkpoints"] == {"1": False, "2": False}
    assert [t["extra_data"]["id"] for t in results["tests"]] == TEST_IDS
    assert "ROS 2 form" in (out / "report.html").read_text()


def test_mixed_class_grades_each_submission_against_its_own_forms_reference(
    tmp_path: Path,
) -> None:
    class_dir = tmp_path / "class"
    class_dir.mkdir()
    shutil.copytree(REFERENCE, class_dir / "ros2_student", symlinks=False)
    shutil.copytree(
        ROOT / "reference_solution" / "berkeley" / "mapping", class_dir / "ros1_student"
    )
    out = tmp_path / "out"
    bag1 = ROOT / "bags" / "berkeley" / "lab_room.bag"
    args = ["grade-all", "berkeley", str(class_dir), "--out", str(out), "--bags", str(bag1)]
    assert main(args) == 0
    ros1 = json.loads((out / "ros1_student" / "results.json").read_text())
    ros2 = json.loads((out / "ros2_student" / "results.json").read_text())
    assert ros1["extra_data"]["ros"] == 1
    assert ros2["extra_data"]["ros"] == 2
    assert ros1["extra_data"]["checkpoints"] == ros2["extra_data"]["checkpoints"]
    assert ros2["extra_data"]["checkpoints"] == {"1": True, "2": True}
    ros2_ids = [t["extra_data"]["id"] for t in ros2["tests"]]
    ros1_ids = [t["extra_data"]["id"] for t in ros1["tests"]]
    assert "declared/x/num" in ros2_ids and "declared/x/num" not in ros1_ids
    assert "missing/x/num" in ros1_ids and "missing/x/num" not in ros2_ids


def test_solution_copy_keeps_in_tree_links_and_leaves_out_links_outside(tmp_path: Path) -> None:
    package = tmp_path / "mapping"
    (package / "mapping").mkdir(parents=True)
    (package / "mapping" / "core.py").write_text("X = 1\n")
    (package / "mapping" / "alias.py").symlink_to("core.py")
    secret = tmp_path / "secret.py"
    secret.write_text("SECRET = 1\n")
    (package / "mapping" / "leak.py").symlink_to(secret)
    copy = copy_solution(package, tmp_path / "copy")
    assert (copy / "mapping" / "alias.py").read_text() == "X = 1\n"
    assert not (copy / "mapping" / "alias.py").is_symlink()
    assert not (copy / "mapping" / "leak.py").exists()
    reference_copy = copy_solution(REFERENCE, tmp_path / "reference")
    core = ROOT / "reference_solution" / "berkeley" / "mapping" / "src" / "ray_updates.py"
    assert (reference_copy / "ray_updates.py").read_bytes() == core.read_bytes()
    link = tmp_path / "link.py"
    link.symlink_to(secret)
    with pytest.raises(SubmissionError, match="the submission is a symbolic link"):
        copy_solution(link, tmp_path / "again")


def test_gradescope_zip_of_berkeley_ros2_grades_the_reference_to_full_marks(
    tmp_path: Path,
) -> None:
    zip_path = tmp_path / "autograder.zip"
    args = ["gradescope", "berkeley_ros2", "--out", str(zip_path), "--bags", str(BAG)]
    assert main([*args, "--wall-seconds", "300"]) == 0
    root = tmp_path / "root"
    with zipfile.ZipFile(zip_path) as archive:
        archive.extractall(root / "source")
        names = archive.namelist()
    # the ROS 1 reference (the mistakes' base) beside the ROS 2 one, never in the kit
    assert any(n.startswith("reference_solution/berkeley/mapping/") for n in names)
    assert "reference_solution/berkeley_ros2/mapping/ray_updates.py" in names
    assert not any(n.startswith("kit/reference_solution") for n in names)
    shutil.copytree(REFERENCE, root / "submission", symlinks=False)
    results = run_autograder(root)
    assert results["extra_data"]["ros"] == 2
    assert results["extra_data"]["checkpoints"] == {"1": True, "2": True}
    assert results["score"] == 23.0
    assert [t["status"] for t in results["tests"]] == ["passed"] * 29
