"""The ROS 2 Berkeley lab's known submissions (tests/submissions/berkeley_ros2/) graded end to end:
`grade-all berkeley` of the class in the sandbox on ten seconds of the lab room recorded as ROS 2
(each one's checkpoints, the exact tests that fail, the hints it gets; a bug with a ROS 1 twin in
tests/submissions/berkeley/ gets its twin's checkpoints and hints), `check berkeley` giving the
grader's verdicts test by test from the correct maps alone, and the Gradescope zip of the ROS 2
form grading three of them as `grade` does."""

from __future__ import annotations

import csv
import io
import json
import shutil
import zipfile
from contextlib import redirect_stdout
from pathlib import Path
from typing import Any

import pytest
from autograder_root import run_autograder
from test_grade_berkeley import EXPECTED as ROS1_EXPECTED
from test_grade_berkeley import HINTS as ROS1_HINTS

from grader.berkeley.check import check_berkeley
from grader.berkeley.grade import HINT_CLAMPING, HINT_POSE, HINT_RESOLUTION
from grader.berkeley.hints import HINT_LOG_ODDS, HINT_ONCE_PER_RAY, MISTAKES
from grader.berkeley.scenarios import SCENARIOS
from grader.sandbox import Limits
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "berkeley_ros2"
REFERENCE = ROOT / "reference_solution" / "berkeley_ros2" / "mapping"
TEMPLATE = ROOT / "student_template" / "berkeley_ros2" / "mapping"
BAG = "lab_short"
LIMITS = Limits(wall_seconds=300, startup_seconds=20, first_callback_seconds=20)

LAUNCH_PARAMETERS = (
    "frames/fixed", "frames/sensor", "topics/vis", "topics/sensor", "x/num", "x/min", "x/max",
    "y/num", "y/min", "y/max", "update/occupied", "update/occupied_threshold", "update/free",
    "update/free_threshold", "random_downsample",
)  # fmt: skip
SCANS = {f"scan/{s.name}" for s in SCENARIOS}
PARAMETERS = {"parameters/defaults", "parameters/overrides"}
DECLARED = {f"declared/{name}" for name in LAUNCH_PARAMETERS}
GRID = {f"declared/{axis}/{k}" for axis in ("x", "y") for k in ("num", "min", "max")}
NAMES = {f"declared/{name}" for name in ("frames/fixed", "frames/sensor", "topics/vis",
                                          "topics/sensor")}  # fmt: skip
# the override run's topics and frames: advice, as the declared/topics|frames/* tests
OVERRIDDEN = {"parameters/overrides/topics", "parameters/overrides/frames"}
EVERYTHING = PARAMETERS | OVERRIDDEN | DECLARED | SCANS | {"downsampling", f"bag/{BAG}"}
OVERRIDES_KEPT = "These kept the launch file's default under command-line overrides"

# student -> (checkpoint 1, checkpoint 2, the tests that fail); a walk of 0.75-voxel steps
# misses one staircase voxel at 45 degrees: advice, as in the ROS 1 form
EXPECTED: dict[str, tuple[bool, bool, set[str]]] = {
    "perray_walk": (True, True, set()),
    "reference": (True, True, set()),
    "declare_value": (True, True, set()),
    "numpy1_names": (True, True, set()),  # the sandbox resolves np.float_ as numpy 1.x did
    "walk_coarse_step": (True, True, {"scan/ray_at_45_degrees"}),
    "walk_whole_voxel_step": (True, False, {"scan/ray_at_45_degrees", f"bag/{BAG}"}),
    "bug_free_drift": (
        True,
        False,
        {"scan/rotated_robot", "scan/saturation", "scan/two_rays_same_voxels", f"bag/{BAG}"},
    ),
    "bug_no_clamping": (True, False, {"scan/saturation", f"bag/{BAG}"}),
    "bug_not_once_per_ray": (True, False, SCANS | {"downsampling", f"bag/{BAG}"}),
    "bug_pose_ignored": (
        True,
        False,
        {"scan/ray_at_45_degrees", "scan/rotated_robot", f"bag/{BAG}"},
    ),
    "bug_position_not_added": (
        True,
        False,
        {"scan/ray_at_45_degrees", "scan/rotated_robot", f"bag/{BAG}"},
    ),
    "bug_sin_cos_swapped": (True, False, SCANS - {"scan/ray_at_45_degrees"} | {f"bag/{BAG}"}),
    "bug_thresholds_wrong_side": (True, False, SCANS | {"downsampling", f"bag/{BAG}"}),
    "bug_probabilities_not_log_odds": (
        False,
        False,
        PARAMETERS | SCANS | {"downsampling", f"bag/{BAG}"},
    ),
    "bug_resolution_num_minus_1": (False, False, PARAMETERS | SCANS | {f"bag/{BAG}"}),
    # x/num and y/num declared as x_num and y_num (default 25): the defaults hold, overrides not;
    # checkpoint 2 hands the values under x_num and y_num as well, and its maps are right
    "bug_param_not_read": (
        False,
        True,
        {"parameters/overrides", "declared/x/num", "declared/y/num"},
    ),
    # topics/sensor declared as sensor_topic (default /scan): its maps are right, and the topic
    # it keeps under sensor_topic:= only advises, as the checkoff never changes it
    "bug_sensor_topic_name": (
        True,
        True,
        {"parameters/overrides/topics", "declared/topics/sensor"},
    ),
    # the whole grid declared as x_num ... (default 100 x 100): checkpoint 1's tests only
    "declares_x_num": (False, True, PARAMETERS | GRID),
    # roll is the heading: the map turns as soon as the robot does; random_downsample holds
    "bug_quaternion_xyzw": (True, False, SCANS | {f"bag/{BAG}"}),
    # the crashes: what was declared before the crash passes
    "bug_get_without_declare": (False, False, EVERYTHING - {"declared/random_downsample"}),
    "bug_int_default": (
        False,
        False,
        EVERYTHING - {"declared/random_downsample", "declared/x/num"},
    ),
    # its first sensor_callback raises: the scans of the overridden topic are not all handled
    "bug_attribute_typo": (
        False,
        False,
        PARAMETERS | {"parameters/overrides/topics"} | SCANS | {"downsampling", f"bag/{BAG}"},
    ),
    "bug_numpy1_import": (False, False, EVERYTHING),
    # the starter declares random_downsample and update/* only
    "template": (
        False,
        False,
        PARAMETERS | OVERRIDDEN | GRID | NAMES | SCANS | {"downsampling", f"bag/{BAG}"},
    ),
}
# the hints each one's results give, all of them (the start of each)
HINTS = {
    "bug_free_drift": [MISTAKES["FreeUpdateSubtracted"]],
    "bug_no_clamping": [HINT_CLAMPING],
    "bug_not_once_per_ray": [HINT_ONCE_PER_RAY],
    "bug_pose_ignored": [HINT_POSE["pose"]],
    "bug_position_not_added": [MISTAKES["PositionNotAdded"]],
    "bug_sin_cos_swapped": [MISTAKES["SinCosSwapped"]],
    "bug_thresholds_wrong_side": [MISTAKES["ThresholdsWrongSide"]],
    "bug_quaternion_xyzw": [MISTAKES["QuaternionXyzw"]],
    "bug_probabilities_not_log_odds": [HINT_LOG_ODDS],
    "bug_resolution_num_minus_1": [HINT_RESOLUTION],
    "bug_param_not_read": [f"{OVERRIDES_KEPT}: self._x_num (x/num), self._y_num (y/num)"],
    "bug_sensor_topic_name": [f"{OVERRIDES_KEPT}: self._sensor_topic (topics/sensor)"],
    "declares_x_num": [OVERRIDES_KEPT],
    "numpy1_names": ["Your code uses names numpy 2 removed: np.float_ (as np.float64)."],
}
# the ROS 2 submissions with a ROS 1 form of the same code in tests/submissions/berkeley/
TWINS = (
    "perray_walk", "bug_free_drift", "bug_no_clamping", "bug_not_once_per_ray",
    "bug_pose_ignored", "bug_position_not_added", "bug_sin_cos_swapped",
    "bug_thresholds_wrong_side", "bug_probabilities_not_log_odds", "bug_resolution_num_minus_1",
    "bug_param_not_read", "walk_coarse_step", "walk_whole_voxel_step", "bug_numpy1_import",
)  # fmt: skip
# checked with `check berkeley` too: one of each kind of verdict
CHECKED = (
    "perray_walk", "walk_coarse_step", "bug_no_clamping", "bug_sin_cos_swapped",
    "bug_quaternion_xyzw", "bug_param_not_read", "bug_sensor_topic_name", "declares_x_num",
    "numpy1_names",
)  # fmt: skip


def submission(name: str) -> Path:
    if name in ("reference", "template"):
        return REFERENCE if name == "reference" else TEMPLATE
    folder = KNOWN / name
    return folder if folder.is_dir() else KNOWN / f"{name}.py"


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding ten seconds of the lab room as ROS 2 records it (rosbag2 lab_short/)."""
    folder = tmp_path_factory.mktemp("bags")
    assert main(["sim", "berkeley", "--ros", "2", "--duration", "10",
                 "--out", str(folder / BAG)]) == 0  # fmt: skip
    return folder


@pytest.fixture(scope="module")
def graded_class(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every known ROS 2 submission, the reference and the template graded once by grade-all."""
    folder = tmp_path_factory.mktemp("class")
    for name in EXPECTED:
        source = submission(name)
        if source.is_dir():  # the reference's ray_updates.py links into the ROS 1 reference
            shutil.copytree(source, folder / name, symlinks=False)
        else:
            shutil.copy(source, folder / source.name)
    out = tmp_path_factory.mktemp("graded")
    cache = tmp_path_factory.mktemp("cache")
    args = ["grade-all", "berkeley", str(folder), "--out", str(out), "--bags", str(bags / BAG)]
    with redirect_stdout(io.StringIO()):
        assert main([*args, "--cache", str(cache), "--jobs", "2"]) == 0
    return out


def results_of(graded_class: Path, name: str) -> dict[str, Any]:
    return json.loads((graded_class / name / "results.json").read_text())


def failing(results: dict[str, Any]) -> set[str]:
    return {t["extra_data"]["id"] for t in results["tests"] if t["status"] == "failed"}


def hints_of(results: dict[str, Any]) -> list[str]:
    return [
        line.removeprefix("  hint: ")
        for line in results["output"].splitlines()
        if line.startswith("  hint: ")
    ]


def test_known_ros2_submissions_get_their_checkpoints(graded_class: Path) -> None:
    with (graded_class / "grades.csv").open() as handle:
        rows = {
            r["student"]: (r["checkpoint_1"], r["checkpoint_2"]) for r in csv.DictReader(handle)
        }
    yes = {True: "yes", False: "no"}
    assert rows == {name: (yes[one], yes[two]) for name, (one, two, _) in EXPECTED.items()}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_ros2_submission_fails_exactly_its_tests(graded_class: Path, name: str) -> None:
    one, two, failed = EXPECTED[name]
    results = results_of(graded_class, name)
    assert results["extra_data"]["ros"] == 2
    assert results["extra_data"]["checkpoints"] == {"1": one, "2": two}
    assert {t["extra_data"]["id"] for t in results["tests"]} == EVERYTHING
    assert failing(results) == failed
    advice = {
        t["extra_data"]["id"] for t in results["tests"] if t["extra_data"]["role"] == "advice"
    }
    coarse = {"scan/ray_at_45_degrees"} if name == "walk_coarse_step" else set()
    assert advice == NAMES | OVERRIDDEN | coarse
    assert results["score"] == len(EVERYTHING - advice) - len(failed - advice)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_ros2_submission_gets_the_hints_of_its_mistakes_and_no_other(
    graded_class: Path, name: str
) -> None:
    hints = hints_of(results_of(graded_class, name))
    expected = HINTS.get(name, [])
    assert len(hints) == len(expected)
    assert all(hint.startswith(start) for hint, start in zip(hints, expected, strict=True))


@pytest.mark.parametrize("name", TWINS)
def test_ros2_form_gets_its_ros1_twins_checkpoints_and_hints(graded_class: Path, name: str) -> None:
    one, two, *_ = ROS1_EXPECTED[name]
    assert EXPECTED[name][:2] == (one, two)
    hints = hints_of(results_of(graded_class, name))
    twin = ROS1_HINTS.get(name, [])
    assert len(hints) == len(twin)
    assert all(hint.startswith(start) for hint, start in zip(hints, twin, strict=True))


def test_a_name_the_launch_does_not_pass_fails_naming_the_launchs_and_the_nodes(
    graded_class: Path,
) -> None:
    results = results_of(graded_class, "bug_sensor_topic_name")
    tests = {t["extra_data"]["id"]: t["output"] for t in results["tests"]}
    # a topic's name advises (grader/roles.json): the detail says so on a line of its own
    assert tests["declared/topics/sensor"].splitlines()[0] == (
        "The launch file passes 'topics/sensor' ('/scan') but the node declares 'sensor_topic' "
        "(default '/scan'): rclpy ignores 'topics/sensor' and the node ran with '/scan'; declare "
        "'topics/sensor'."
    )


# -- the self-check ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def maps(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The correct maps of the bags as the instructor's `occugrid maps berkeley_ros2` makes them."""
    out = tmp_path_factory.mktemp("maps")
    with redirect_stdout(io.StringIO()):
        assert main(["maps", "berkeley_ros2", "--bags", str(bags), "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("name", CHECKED)
def test_self_check_gives_the_grades_verdicts_test_by_test(
    graded_class: Path, bags: Path, maps: Path, name: str
) -> None:
    checked = check_berkeley(submission(name), [bags / BAG], maps, limits=LIMITS, ros=2)
    results = results_of(graded_class, name)
    graded = {t["extra_data"]["id"]: t["status"] == "passed" for t in results["tests"]}
    assert {r.test_id: r.passed for r in checked.results} == graded
    assert checked.checkpoints == results["extra_data"]["checkpoints"]
    assert len(checked.hints) == len(HINTS.get(name, []))


# -- the Gradescope zip --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def autograder(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("zip") / "autograder.zip"
    args = ["gradescope", "berkeley_ros2", "--out", str(out), "--bags", str(bags / BAG)]
    with redirect_stdout(io.StringIO()):
        assert main([*args, "--wall-seconds", "300"]) == 0
    return out


@pytest.mark.parametrize("name", ["perray_walk", "declares_x_num", "bug_sensor_topic_name"])
def test_gradescope_zip_grades_a_ros2_submission_as_grade_does(
    autograder: Path, graded_class: Path, tmp_path: Path, name: str
) -> None:
    with zipfile.ZipFile(autograder) as archive:
        archive.extractall(tmp_path / "source")
    source = submission(name)
    if source.is_dir():  # the package's files, as a student uploads them
        package = next(p.parent for p in source.rglob("package.xml"))
        shutil.copytree(package, tmp_path / "submission")
    else:
        (tmp_path / "submission").mkdir()
        shutil.copy(source, tmp_path / "submission" / "occupancy_grid_2d.py")
    results = run_autograder(tmp_path)
    graded = results_of(graded_class, name)
    assert results["extra_data"]["ros"] == 2
    assert results["extra_data"]["checkpoints"] == graded["extra_data"]["checkpoints"]
    assert failing(results) == failing(graded) == EXPECTED[name][2]
    assert results["score"] == graded["score"]
