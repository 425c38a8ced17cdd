"""Grading Berkeley lab 6 submissions end to end in the sandbox: the handout's walk and the
reference pass both checkpoints, each typical bug fails exactly the tests it should, the template
and hostile submissions get a verdict; the targeted scans hold the values the lab defines; what a
run hands back is validated before anything is graded."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from grader.berkeley.grade import (
    HINT_CLAMPING,
    HINT_POSE,
    HINT_RESOLUTION,
    BerkeleyInputs,
    BerkeleyReference,
    downsampling_band,
    launch_parameters,
)
from grader.berkeley.hints import HINT_LOG_ODDS, HINT_ONCE_PER_RAY, HINT_TRANSLATION, MISTAKES
from grader.berkeley.scenarios import SCENARIOS, write_launch_without
from grader.capture_validation import CaptureError, load_berkeley_run
from grader.classwork.class_page import grade_distribution, load_results, pass_rates
from grader.sandbox import Limits
from occugrid.cli import main
from occugrid.ros.launch import load_launch
from occugrid.sandbox_capture import BERKELEY_ATTRIBUTES, CAPTURE_FILE, RUN_FILE

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "berkeley"
HOSTILE = ROOT / "tests" / "submissions" / "berkeley_hostile"
TEMPLATE = ROOT / "student_template" / "berkeley" / "mapping"
REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"

OCCUPIED, FREE = math.log(0.7 / 0.3), math.log(0.3 / 0.7)
HIGH, LOW = math.log(0.97 / 0.03), math.log(0.03 / 0.97)
SCANS = {s.name for s in SCENARIOS}
TITLES = {f"Checkpoint 2: {s.title}": s.name for s in SCENARIOS}
MISSING = {
    f"without ~{p}"
    for p in ("x/num", "y/max", "update/free_threshold", "topics/sensor", "frames/fixed")
}
# the topics and frames under overrides advise (the checkoff never changes them)
NAMES = {"overrides/topics", "overrides/frames"}
CHECKPOINT_1 = {"defaults", "overrides"} | NAMES | MISSING
EVERYTHING = CHECKPOINT_1 | SCANS | {"downsampling", "bag"}

# student -> (checkpoint 1, checkpoint 2, the tests that fail, a hint the results must give,
# the report's pictures: three of the bag, and yours, expected (and the difference when the
# shapes agree) of every targeted scan that failed); the missing-parameter tests are advice
EXPECTED = {
    "perray_walk": (True, True, set(), None, 3),
    "reference": (True, True, set(), None, 3),
    # reads ~x_num and ~y_num (default 25): checkpoint 2's runs set those too, its maps are right
    "bug_param_not_read": (
        False,
        True,
        {"overrides", "without ~x/num"},
        "kept the launch file's default under command-line overrides: self._x_num (~x/num)",
        3,
    ),
    "bug_resolution_num_minus_1": (
        False,
        False,
        {"defaults", "overrides", *SCANS, "bag"},
        "Your resolution is (max - min) / (num - 1)",
        3 * 8 + 3,
    ),
    "bug_no_clamping": (True, False, {"saturation", "bag"}, "beyond the thresholds", 3 + 3),
    "bug_not_once_per_ray": (
        True,
        False,
        {*SCANS, "downsampling", "bag"},
        "Voxels got several updates from one ray",
        3 * 8 + 3,
    ),
    "bug_pose_ignored": (
        True,
        False,
        {"ray_at_45_degrees", "rotated_robot", "bag"},
        "Your rays start at the origin of the fixed frame",
        3 * 2 + 3,
    ),
    "bug_sin_cos_swapped": (
        True,
        False,
        SCANS - {"ray_at_45_degrees"} | {"bag"},
        MISTAKES["SinCosSwapped"],
        3 * 7 + 3,
    ),
    "bug_position_not_added": (
        True,
        False,
        {"ray_at_45_degrees", "rotated_robot", "bag"},
        HINT_TRANSLATION,
        3 * 2 + 3,
    ),
    "bug_free_drift": (
        True,
        False,
        {"rotated_robot", "saturation", "two_rays_same_voxels", "bag"},
        MISTAKES["FreeUpdateSubtracted"],
        3 * 3 + 3,
    ),
    "bug_probabilities_not_log_odds": (
        False,
        False,
        {"defaults", "overrides", *SCANS, "downsampling", "bag"},
        HINT_LOG_ODDS,
        3 * 8 + 3,
    ),
    "bug_thresholds_wrong_side": (
        True,
        False,
        {*SCANS, "downsampling", "bag"},
        MISTAKES["ThresholdsWrongSide"],
        3 * 8 + 3,
    ),
    # KeyError on a missing parameter: advice only, checkpoint 1 passes
    "get_param_without_has_param": (True, True, MISSING, None, 3),
    # a walk of 0.75-voxel steps misses one staircase voxel at 45 degrees, the bag within
    # tolerance: advice; whole-voxel steps miss five, and the bag is out of tolerance
    "walk_coarse_step": (True, True, {"ray_at_45_degrees"}, None, 3 + 3),
    "walk_whole_voxel_step": (True, False, {"ray_at_45_degrees", "bag"}, None, 3 + 3),
    "bug_numpy1_import": (False, False, EVERYTHING, None, 0),
    "template": (False, False, EVERYTHING - {"without ~update/free_threshold"}, None, 0),
}
# the hints each known submission's results give, all of them
HINTS = {
    "bug_param_not_read": ["These kept the launch file's default under command-line overrides"],
    "bug_resolution_num_minus_1": [HINT_RESOLUTION],
    "bug_no_clamping": [HINT_CLAMPING],
    "bug_not_once_per_ray": [HINT_ONCE_PER_RAY],
    "bug_pose_ignored": [HINT_POSE["pose"]],
    "bug_sin_cos_swapped": [MISTAKES["SinCosSwapped"]],
    "bug_position_not_added": [MISTAKES["PositionNotAdded"]],
    "bug_free_drift": [MISTAKES["FreeUpdateSubtracted"]],
    "bug_probabilities_not_log_odds": [HINT_LOG_ODDS],
    "bug_thresholds_wrong_side": [MISTAKES["ThresholdsWrongSide"]],
}


def key(test_name: str) -> str:
    """A short name for a test of the results: 'defaults', 'without ~x/num', a scan, ..."""
    if test_name in TITLES:
        return TITLES[test_name]
    name = test_name.split(": ", 1)[1]
    if name.startswith("parameters with"):
        return "defaults"
    if name.startswith("parameters under overrides"):
        return "overrides"
    if name.startswith(("topics under overrides", "frames under overrides")):
        return f"overrides/{name.split()[0]}"
    if name.startswith("Initialize() returns False without "):
        return name.removeprefix("Initialize() returns False ")
    if name == "random_downsample honoured":
        return "downsampling"
    assert name.endswith(": map within tolerance"), test_name
    return "bag"


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Ten seconds of the lab room: every typical bug shows on it."""
    bag = tmp_path_factory.mktemp("bags") / "lab_short.bag"
    assert main(["sim", "berkeley", "--duration", "10", "--out", str(bag)]) == 0
    return bag


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("reference-cache")


@pytest.fixture(scope="module")
def class_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The handout's walk as a whole package, the reference's package, the template as shipped
    and each typical bug as one occupancy_grid_2d.py."""
    folder = tmp_path_factory.mktemp("class")
    shutil.copytree(TEMPLATE, folder / "perray_walk" / "mapping")
    shutil.copy(KNOWN / "perray_walk.py", folder / "perray_walk/mapping/src/occupancy_grid_2d.py")
    shutil.copytree(REFERENCE, folder / "reference")
    shutil.copytree(TEMPLATE, folder / "template")
    for name in EXPECTED:
        if name not in ("perray_walk", "reference", "template"):
            shutil.copy(KNOWN / f"{name}.py", folder / f"{name}.py")
    return folder


@pytest.fixture(scope="module")
def graded_class(class_folder: Path, short_bag: Path, cache: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("graded")
    args = ["grade-all", "berkeley", str(class_folder), "--out", str(out), "--bags", str(short_bag)]
    assert main([*args, "--cache", str(cache), "--jobs", "2", "--similarity"]) == 0
    return out


def _gradebook(out: Path) -> dict[str, tuple[str, str]]:
    with (out / "grades.csv").open() as handle:
        return {
            r["student"]: (r["checkpoint_1"], r["checkpoint_2"]) for r in csv.DictReader(handle)
        }


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def test_known_submissions_get_their_checkpoints(graded_class: Path) -> None:
    assert _gradebook(graded_class) == {
        name: (_yes(one), _yes(two)) for name, (one, two, *_) in EXPECTED.items()
    }


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_submission_fails_exactly_its_tests(graded_class: Path, name: str) -> None:
    one, two, failing, hint, images = EXPECTED[name]
    results = json.loads((graded_class / name / "results.json").read_text())
    assert results["extra_data"]["checkpoints"] == {"1": one, "2": two}
    assert results["extra_data"]["bags"] == {"lab_short": "fail" if "bag" in failing else "pass"}
    tests = results["tests"]
    assert sorted(key(t["name"]) for t in tests) == sorted(EVERYTHING)
    advice = {key(t["name"]) for t in tests if t["extra_data"]["role"] == "advice"}
    coarse = {"ray_at_45_degrees"} if name == "walk_coarse_step" else set()
    assert advice == MISSING | NAMES | coarse
    for test in tests:
        assert set(test) == {
            *("name", "score", "max_score", "status", "output", "visibility", "extra_data")
        }
        gating = key(test["name"]) not in advice
        assert test["max_score"] == (1.0 if gating else 0.0)
        assert test["score"] == (1.0 if gating and test["status"] == "passed" else 0.0)
        assert test["visibility"] == "visible"
    assert {key(t["name"]) for t in tests if t["status"] == "failed"} == failing
    assert results["score"] == len(EVERYTHING - advice) - len(failing - advice)
    if hint:
        assert hint in results["output"]
        assert hint in "\n".join(t["output"] for t in tests if t["status"] == "failed")
    report = (graded_class / name / "report.html").read_text()
    for checkpoint, passed in (("1", one), ("2", two)):
        assert f"Checkpoint {checkpoint} {'passed' if passed else 'not passed'}" in report
    assert report.count("data:image/png;base64,") == images


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_submission_gets_the_hints_of_its_mistakes_and_no_other(
    graded_class: Path, name: str
) -> None:
    results = json.loads((graded_class / name / "results.json").read_text())
    hints = [
        line.removeprefix("  hint: ")
        for line in results["output"].splitlines()
        if line.startswith("  hint: ")
    ]
    expected = HINTS.get(name, [])
    assert len(hints) == len(expected)
    assert all(hint.startswith(start) for hint, start in zip(hints, expected, strict=True))


def test_get_param_raising_keyerror_passes_checkpoint_1_with_advice(graded_class: Path) -> None:
    folder = graded_class / "get_param_without_has_param"
    results = json.loads((folder / "results.json").read_text())
    assert results["extra_data"]["checkpoints"] == {"1": True, "2": True}
    missing = next(t for t in results["tests"] if key(t["name"]) == "without ~x/num")
    assert (missing["score"], missing["max_score"], missing["status"]) == (0.0, 0.0, "failed")
    assert missing["output"].splitlines() == [
        "Initialize() raised KeyError: '/mapper/x/num' when ~x/num was not set: check "
        "rospy.has_param('~x/num') first and return False when it is missing.",
        "Advice, not counted for the checkpoint: the checkoff asks that demo.launch runs without "
        "parameter errors and that each loaded parameter is right, not that Initialize() returns "
        "False when one is missing (rospy.get_param raising KeyError does not fail a checkoff).",
    ]
    assert (
        "  advice (not counted): Checkpoint 1: Initialize() returns False without ~x/num"
        in results["output"].splitlines()
    )
    report = (folder / "report.html").read_text()
    assert report.count("<td class='role'>advice</td>") == 7  # the five, topics and frames
    assert report.count("<td class='role'>gating (1 point)</td>") == len(EVERYTHING) - 7
    assert "12 of 12 gating tests passed" in report


def test_an_instructors_roles_make_the_missing_parameter_tests_gate_again(
    short_bag: Path, cache: Path, tmp_path: Path, capsys
) -> None:
    roles = tmp_path / "strict.json"
    roles.write_text(json.dumps({"berkeley": [{"tests": "missing/*", "role": "gating"}]}))
    out = tmp_path / "graded"
    args = ["grade", "berkeley", str(KNOWN / "get_param_without_has_param.py"), "--out", str(out)]
    args += ["--bags", str(short_bag), "--cache", str(cache), "--roles", str(roles)]
    assert main(args) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["extra_data"]["checkpoints"] == {"1": False, "2": True}
    assert results["score"] == len(EVERYTHING - NAMES) - 5
    # the instructor's rule matches missing/* only: the topics and frames still advise
    advice = {key(t["name"]) for t in results["tests"] if t["extra_data"]["role"] == "advice"}
    assert advice == NAMES
    assert "  failed: Checkpoint 1: Initialize() returns False without ~x/num" in (
        capsys.readouterr().out.splitlines()
    )


def test_a_name_numpy_2_removed_is_named_with_the_numpy_the_kit_runs(graded_class: Path) -> None:
    results = json.loads((graded_class / "bug_numpy1_import" / "results.json").read_text())
    defaults = next(t for t in results["tests"] if key(t["name"]) == "defaults")
    line = defaults["output"].splitlines()[0]
    assert line.startswith(
        "Initialize() never ran: importing occupancy_grid_2d.py failed: "
        "/solution/occupancy_grid_2d.py:17 in <module>: ImportError: cannot import name 'Tester' "
        "from 'numpy.testing' ("
    )
    assert line.endswith(
        f"); numpy.testing.Tester does not exist in numpy {np.__version__}, which the kit runs "
        "(code written for numpy 1.x may use names numpy 2 removed): use its numpy 2 "
        "replacement, expected True."
    )


def test_the_template_says_which_todo_is_missing(graded_class: Path) -> None:
    results = json.loads((graded_class / "template" / "results.json").read_text())
    tests = {key(t["name"]): t["output"] for t in results["tests"]}
    assert tests["defaults"].splitlines()[0] == (
        "Initialize() raised AttributeError: 'OccupancyGrid2d' object has no attribute "
        "'_sensor_topic', expected True."
    )
    assert "self._x_num = not set: expected 25 (~x/num)" in tests["defaults"]
    assert "self._random_downsample" not in tests["defaults"]  # the skeleton reads it already
    assert (
        "(fill the TODOs in LoadParameters: self._sensor_topic is set under 'Topics')"
        in (tests["ray_along_x"])
    )


def test_a_wrong_value_names_the_attribute_and_its_source(graded_class: Path) -> None:
    results = json.loads((graded_class / "bug_resolution_num_minus_1" / "results.json").read_text())
    defaults = next(t for t in results["tests"] if key(t["name"]) == "defaults")
    assert defaults["output"] == (
        "self._x_res = 0.8333333333333334: expected 0.8 ((~x/max - ~x/min) / ~x/num)\n"
        "self._y_res = 0.8333333333333334: expected 0.8 ((~y/max - ~y/min) / ~y/num)\n"
        "Your resolution is (max - min) / (num - 1): the num voxels span [min, max], so each is "
        "(max - min) / num wide (self._x_res = (self._x_max - self._x_min) / self._x_num)."
    )


def test_no_clamping_shows_the_saturated_voxels(graded_class: Path) -> None:
    results = json.loads((graded_class / "bug_no_clamping" / "results.json").read_text())
    saturation = next(t for t in results["tests"] if key(t["name"]) == "saturation")
    lines = saturation["output"].splitlines()
    assert lines[1] == "9 voxels differ from the expected log-odds:"
    assert lines[2] == "  voxel (12, 20): expected +3.4761, got +5.0838"


def test_grade_all_resumes_without_redoing_finished_students(
    graded_class: Path, class_folder: Path, short_bag: Path, cache: Path, capsys
) -> None:
    before = (graded_class / "grades.csv").read_text()
    stamp = (graded_class / "reference" / "results.json").stat().st_mtime_ns
    (graded_class / "bug_no_clamping" / "results.json").unlink()
    args = ["grade-all", "berkeley", str(class_folder), "--out", str(graded_class)]
    assert main([*args, "--bags", str(short_bag), "--cache", str(cache)]) == 0
    everyone = len(EXPECTED)
    assert f"{everyone - 1} of {everyone} students already graded; grading the other 1" in (
        capsys.readouterr().out
    )
    assert (graded_class / "reference" / "results.json").stat().st_mtime_ns == stamp
    assert (graded_class / "grades.csv").read_text() == before


# -- the grader's own inputs -------------------------------------------------------------------


def test_targeted_scans_hold_the_values_the_lab_defines(cache: Path) -> None:
    inputs = BerkeleyInputs()
    references = BerkeleyReference(REFERENCE, cache, Limits())
    runs = references.runs(inputs.scenario_specs())
    grids = {name: run.grid for name, run in runs.items()}
    assert all(g is not None and g.shape == (40, 40) for g in grids.values())

    def values(name: str) -> dict[tuple[int, int], float]:
        grid = grids[name]
        assert grid is not None
        return {(int(i), int(j)): float(grid[i, j]) for i, j in np.argwhere(grid != 0)}

    along_x = {(ii, 20): FREE for ii in range(20, 30)} | {(30, 20): OCCUPIED}
    assert values("ray_along_x") == pytest.approx(along_x, abs=1e-12)
    for skipped in ("nan_rays", "beyond_range_max", "below_range_min"):
        assert values(skipped) == pytest.approx(along_x, abs=1e-12)
    # 45 degrees, half a voxel off the corners: a staircase (20, 20), (21, 20), (21, 21), ...
    stairs = [(20 + (k + 1) // 2, 20 + k // 2) for k in range(16)]
    assert values("ray_at_45_degrees") == pytest.approx(
        dict.fromkeys(stairs, FREE) | {(28, 28): OCCUPIED}, abs=1e-12
    )
    rotated = (
        {(14, jj): FREE for jj in range(23, 29)}
        | {(ii, 22): FREE for ii in range(10, 14)}
        | {(14, 22): 2 * FREE, (14, 29): OCCUPIED, (9, 22): OCCUPIED}
    )
    assert values("rotated_robot") == pytest.approx(rotated, abs=1e-12)
    # 8 hits of (15, 20), then 6 misses of it on the way to (12, 20)
    assert values("saturation") == pytest.approx(
        {(ii, 20): LOW for ii in (13, 14, 16, 17, 18, 19, 20)}
        | {(12, 20): HIGH, (15, 20): HIGH + 6 * FREE},
        abs=1e-12,
    )
    assert values("two_rays_same_voxels") == pytest.approx(
        {(20, jj): 2 * FREE for jj in range(20, 25)} | {(20, 25): 2 * OCCUPIED}, abs=1e-12
    )
    assert len(list(cache.glob("berkeley-*"))) >= len(SCENARIOS)  # cached for the next grading


def test_downsampling_band_is_the_central_999_permille_of_the_binomial() -> None:
    low, high = downsampling_band(480, 0.3)
    assert (low, high) == (112, 178)
    pmf = [math.comb(480, k) * 0.3**k * 0.7 ** (480 - k) for k in range(481)]
    assert sum(pmf[:low]) <= 0.0005 < sum(pmf[: low + 1])
    assert sum(pmf[high + 1 :]) <= 0.0005 < sum(pmf[high:])


def test_a_launch_file_without_a_parameter_lacks_only_that_one(tmp_path: Path) -> None:
    launch = TEMPLATE / "launch" / "demo.launch"
    reduced = write_launch_without(launch, "frames/fixed", tmp_path / "reduced.launch")
    full = launch_parameters()
    params = load_launch(reduced, {"x_num": "7"}, packages={"mapping": TEMPLATE}).params
    assert set(params) == {f"/mapper/{k}" for k in full} - {"/mapper/frames/fixed"}
    assert params["/mapper/x/num"] == 7
    with pytest.raises(ValueError, match="sets the parameter frames/fixed 0 times"):
        write_launch_without(reduced, "frames/fixed", tmp_path / "again.launch")


# -- what a run hands back ---------------------------------------------------------------------


def _good_run(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    record = {
        "failure": "",
        "message": "",
        "exit_status": 0,
        "initialize": {
            "called": True,
            "result": {"type": "bool", "value": True, "pytype": "builtins.bool"},
            "raised": None,
        },
        "attributes": {
            "_x_num": {"type": "int", "value": 25, "pytype": "builtins.int"},
            "_x_res": {"type": "float", "value": 0.8, "pytype": "numpy.float64"},
        },
        "map_shape": [3, 2],
        "scans": 2,
        "callback_errors": 0,
        "first_callback_error": "",
        "marker_topic": "/vis/map",
        "notes": [],
        "callback_seconds": 0.01,
        "handed": [
            {"name": "x/num", "value": {"type": "int", "value": 40, "pytype": "builtins.int"}}
        ],
    }
    (folder / RUN_FILE).write_text(json.dumps(record))
    np.savez(folder / CAPTURE_FILE, map=np.arange(6, dtype=np.float64).reshape(3, 2))
    return folder


def _edit(folder: Path, **changes: object) -> None:
    record = json.loads((folder / RUN_FILE).read_text())
    record.update(changes)
    (folder / RUN_FILE).write_text(json.dumps(record))


def test_a_valid_run_reads_back_its_values(tmp_path: Path) -> None:
    run = load_berkeley_run(_good_run(tmp_path), BERKELEY_ATTRIBUTES)
    assert run.grid is not None and run.grid.tolist() == [[0, 1], [2, 3], [4, 5]]
    assert run.attributes["_x_num"].value == 25
    assert run.attributes["_x_res"].show() == "0.8 (numpy.float64)"
    assert run.initialize_result is not None and run.initialize_result.value is True
    # what the package's own launch set: the grader runs the reference with it
    assert {name: value.value for name, value in run.handed.items()} == {"x/num": 40}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"attributes": {"_secret": {"type": "int", "value": 1}}}, "unknown attributes"),
        ({"attributes": {"_x_num": {"type": "int", "value": [25]}}}, "cannot be list"),
        ({"attributes": {"_x_num": {"type": "int", "value": True}}}, "cannot be bool"),
        ({"map_shape": [2, 3]}, "the map is float64 (3, 2), expected float64 (2, 3)"),
        ({"map_shape": [3]}, "is not a 2-D shape"),
        ({"failure": "graded: A+"}, "unknown failure"),
        ({"scans": "2"}, "scans is str"),
        ({"handed": {"x/num": 40}}, "handed is not a list of at most 64 parameters"),
        ({"handed": [["x/num", 40]]}, "a handed parameter is list"),
        (
            {"handed": [{"name": "x/num", "value": {"type": "int", "value": [40]}}]},
            "cannot be list",
        ),
    ],
)
def test_a_malformed_run_is_refused(tmp_path: Path, changes: dict, message: str) -> None:
    folder = _good_run(tmp_path)
    _edit(folder, **changes)
    with pytest.raises(CaptureError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_berkeley_run(folder, BERKELEY_ATTRIBUTES)


def test_a_pickled_or_wrongly_typed_map_is_refused(tmp_path: Path) -> None:
    folder = _good_run(tmp_path)
    (folder / CAPTURE_FILE).unlink()
    np.savez(folder / CAPTURE_FILE, map=np.array([object()] * 6, dtype=object).reshape(3, 2))
    with pytest.raises(CaptureError, match="unreadable"):
        load_berkeley_run(folder, BERKELEY_ATTRIBUTES)
    (folder / CAPTURE_FILE).unlink()
    np.savez(folder / CAPTURE_FILE, map=np.zeros((3, 2), dtype=np.float32))
    with pytest.raises(CaptureError, match="the map is float32"):
        load_berkeley_run(folder, BERKELEY_ATTRIBUTES)
    (folder / CAPTURE_FILE).unlink()
    np.savez(folder / CAPTURE_FILE, map=np.zeros((3, 2)), extra=np.zeros(1))
    with pytest.raises(CaptureError, match=r"holds \['extra', 'map'\]"):
        load_berkeley_run(folder, BERKELEY_ATTRIBUTES)


# -- hostile submissions -----------------------------------------------------------------------


def _sandbox_processes(marker: str) -> list[str]:
    """Processes of the sandbox uids whose command line names `marker`."""
    left = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            status = Path("/proc", pid, "status").read_text()
            cmdline = Path("/proc", pid, "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        uid = int(next(line for line in status.splitlines() if line.startswith("Uid:")).split()[1])
        if 61000 <= uid < 61100 and marker in cmdline:
            left.append(pid)
    return left


def test_hostile_submissions_each_get_a_verdict(
    short_bag: Path, cache: Path, tmp_path: Path, capsys
) -> None:
    folder = tmp_path / "hostile"
    folder.mkdir()
    for name in ("never_returns", "crashes_in_callback"):
        shutil.copy(HOSTILE / f"{name}.py", folder / f"{name}.py")
    out = tmp_path / "out"
    bag = tmp_path / f"hostile_{os.getpid()}.bag"  # a name only this grading's processes carry
    shutil.copy(short_bag, bag)
    (tmp_path / "hidden").mkdir()
    shutil.copy(short_bag, tmp_path / "hidden" / "hidden_lab.bag")
    args = ["grade-all", "berkeley", str(folder), "--out", str(out), "--bags", str(bag)]
    args += ["--hidden", str(tmp_path / "hidden"), "--cache", str(cache)]
    assert main([*args, "--jobs", "2"]) == 0  # the default limits, each run's its own
    assert _gradebook(out) == {"never_returns": ("no", "no"), "crashes_in_callback": ("yes", "no")}
    never = json.loads((out / "never_returns" / "results.json").read_text())
    outputs = {key(t["name"]): t for t in never["tests"]}
    # the runs that end at Initialize finish before the first callback that hangs
    assert {k for k, t in outputs.items() if t["status"] == "passed"} == MISSING
    # each checkpoint's process stops at its first hanging callback, and runs nothing after it
    hung = {
        "defaults": "the first SensorCallback of run parameters_defaults did not end within 20 s",
        "ray_along_x": "the first SensorCallback of run ray_along_x did not end within 20 s",
    }
    for name in EVERYTHING - CHECKPOINT_1 | {"defaults", "overrides"}:
        first = "defaults" if name in CHECKPOINT_1 else "ray_along_x"
        said = hung[first] if name == first else f"not run: {hung[first]}"
        assert outputs[name]["output"].endswith(said), name
    for name in NAMES:  # the override run's advice parts: the same line, then the advice's why
        assert outputs[name]["output"].splitlines()[0].endswith(hung["defaults"]), name
    crash = json.loads((out / "crashes_in_callback" / "results.json").read_text())
    visibility = {t["name"].split(": ")[1]: t["visibility"] for t in crash["tests"]}
    assert visibility[bag.stem] == "visible" and visibility["hidden_lab"] == "after_published"
    assert crash["extra_data"]["bags"] == {bag.stem: "fail", "hidden_lab": "fail"}
    along_x = next(t for t in crash["tests"] if key(t["name"]) == "ray_along_x")
    # its map (unknown everywhere) replays: the last line says how to see it
    *detail, viewer = along_x["output"].splitlines()
    assert detail[-1] == "SensorCallback raised on 1 scans: RuntimeError: the sensor callback broke"
    assert viewer.endswith("open check/viewers/ray_along_x.html in a browser.")
    assert _sandbox_processes(bag.name) == []


def test_class_report_counts_checkpoints_and_each_checkpoint_test(graded_class: Path) -> None:
    results = load_results(graded_class, sorted(EXPECTED))
    both = sum(one and two for one, two, *_ in EXPECTED.values())
    first = sum(one and not two for one, two, *_ in EXPECTED.values())
    second = sum(two and not one for one, two, *_ in EXPECTED.values())
    assert second == 1  # bug_param_not_read: its maps are measured with ~x_num set as well
    assert grade_distribution("berkeley", results) == [
        ("both checkpoints", both),
        ("checkpoint 1 only", first),
        ("checkpoint 2 only", second),
        ("neither checkpoint", len(EXPECTED) - both - first - second),
    ]
    rates = pass_rates(results)
    assert sorted(key(name) for name, _, _ in rates) == sorted(EVERYTHING)
    for name, passed, of in rates:
        assert name.startswith(("Checkpoint 1: ", "Checkpoint 2: ")), name
        assert of == len(EXPECTED)
        assert passed == sum(key(name) not in failing for _, _, failing, *_ in EXPECTED.values())
    page = (graded_class / "class.html").read_text()
    assert f"<p>{len(EXPECTED)} students graded.</p>" in page
    assert "compares each bag's final map, not scan by scan" in page


def test_similarity_flags_the_walks_lineage_never_the_reference_or_the_template(
    graded_class: Path,
) -> None:
    """The bug fixtures are each perray_walk with one mistake (one author's, scored 0.80 to
    1.00 against each other); the reference's vectorized walk shares nothing with them (0.00)
    and the template wrote nothing of its own."""
    with (graded_class / "similarity.csv").open() as handle:
        pairs = {frozenset((r["student_a"], r["student_b"])) for r in csv.DictReader(handle)}
    # get_param_without_has_param rewrites LoadParameters whole: it scores 0.72 to 0.86 against
    # the others, at the 0.75 threshold, where copydetect's per-process hashing may tip a pair
    # either way, so only its pairs are not pinned
    borderline = "get_param_without_has_param"
    walks = [name for name in EXPECTED if name not in ("reference", "template", borderline)]
    assert {p for p in pairs if borderline not in p} == {
        frozenset((a, b)) for k, a in enumerate(walks) for b in walks[k + 1 :]
    }
    assert all(p <= {borderline, *walks} for p in pairs)


def test_a_node_that_sleeps_at_import_is_stopped_and_checkpoint_2_not_run(
    short_bag: Path, cache: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    submission = HOSTILE / "sleeps_at_import.py"
    args = ["grade", "berkeley", str(submission), "--out", str(out), "--bags", str(short_bag)]
    assert main([*args, "--cache", str(cache)]) == 0
    tests = json.loads((out / "results.json").read_text())["tests"]
    first = (
        "the start-up of run without_x_num (importing occupancy_grid_2d.py and Initialize()) "
        "did not end within 20 s"
    )
    said = {key(t["name"]): t["output"] for t in tests}
    assert said["without ~x/num"].splitlines()[0] == f"The run gave nothing to check: {first}"
    for name in CHECKPOINT_1 - {"without ~x/num"}:
        # the missing-parameter tests are advice: their advice follows on the next line
        assert said[name].splitlines()[0].endswith(f"not run: {first}"), name
    for name in EVERYTHING - CHECKPOINT_1:
        assert said[name].endswith(f"not run: checkpoint 1's first run stopped ({first})"), name
    assert all(t["status"] == "failed" for t in tests)
