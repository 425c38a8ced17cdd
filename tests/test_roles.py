"""Test roles: the kit's defaults grade as the courses do (Berkeley's missing-parameter tests and
a 45-degree scan that only missed voxels are advice, every DD2410 test gates), an instructor's
file changes any test's role and points, results.json and Gradescope count only gating points,
and a malformed roles file is a one-line error."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from grader.berkeley.grade import (
    BagResult,
    BerkeleyGrade,
    MissingResult,
    ParameterResult,
    ScenarioResult,
    assign_roles,
)
from grader.berkeley.scenarios import SCENARIOS
from grader.gradescope.run import _roles
from grader.kth.compare import BagComparison, Criterion
from grader.kth.grade import BagGrade, KthGrade
from grader.results import berkeley_results, kth_results
from grader.roles import ADVICE, GATING, Role, RolesError, load_roles
from occugrid.cli import main

FORTY_FIVE = next(s for s in SCENARIOS if s.name == "ray_at_45_degrees")
FREE = float(np.log(0.3 / 0.7))


def _write(tmp_path: Path, rules: object) -> Path:
    path = tmp_path / "roles.json"
    path.write_text(json.dumps(rules))
    return path


def test_default_roles_grade_as_the_courses_checkoffs() -> None:
    roles = load_roles()
    assert roles.of("berkeley", "missing/x/num").role == ADVICE
    assert roles.of("berkeley", "parameters/defaults") == Role(GATING, 1, why=_why("*"))
    forty_five = roles.of("berkeley", "scan/ray_at_45_degrees")
    assert (forty_five.role, forty_five.missed_voxels) == (GATING, ADVICE)
    assert roles.of("berkeley", "scan/ray_along_x").missed_voxels is None
    assert roles.of("berkeley", "bag/lab_room").gating
    for criterion in ("occupied", "c_map", "updates", "inflated"):
        assert roles.of("kth", f"{criterion}/stage_1") == Role(GATING, 1, why=_why("*", "kth"))


def _why(pattern: str, lab: str = "berkeley") -> str:
    rules = json.loads(Path("grader/roles.json").read_text())[lab]
    return next(r["why"] for r in rules if r["tests"] == pattern)


def test_an_instructors_file_changes_role_and_points(tmp_path: Path) -> None:
    rules = {
        "berkeley": [
            {"tests": "missing/*", "role": "gating", "points": 0.5},
            {"tests": "bag/*", "points": 3},
        ],
        "kth": [{"tests": "inflated/*", "role": "advice"}],
    }
    roles = load_roles(_write(tmp_path, rules))
    assert roles.of("berkeley", "missing/frames/fixed") == Role(GATING, 0.5)
    assert roles.of("berkeley", "bag/hidden_1").points == 3
    assert roles.of("berkeley", "bag/hidden_1").role == GATING
    assert roles.of("kth", "inflated/stage_2").role == ADVICE
    assert roles.of("kth", "updates/stage_2").role == GATING


@pytest.mark.parametrize(
    ("rules", "message"),
    [
        ([], "expected an object with a list of rules per lab (kth, berkeley)"),
        ({"dd2411": []}, "'dd2411' is not a lab with a list of rules (kth, berkeley)"),
        ({"kth": [{"role": "advice"}]}, "kth rule 1: a rule is an object whose 'tests' is"),
        ({"kth": [{"tests": "*", "role": "bonus"}]}, "role is 'bonus', expected 'gating' or"),
        ({"kth": [{"tests": "*", "points": -1}]}, "points is -1, expected a number of at least 0"),
        ({"berkeley": [{"tests": "*"}, {"tests": "*", "weight": 2}]}, "berkeley rule 2: unknown"),
    ],
)
def test_a_malformed_roles_file_is_refused(tmp_path: Path, rules: object, message: str) -> None:
    path = _write(tmp_path, rules)
    with pytest.raises(RolesError) as caught:
        load_roles(path)
    assert str(caught.value).startswith(f"{path}: ")
    assert message in str(caught.value)


def test_a_roles_file_that_is_not_json_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    path = tmp_path / "roles.json"
    path.write_text("berkeley: missing/* advice\n")
    args = ["grade", "berkeley", "nowhere.py", "--out", str(tmp_path / "out")]
    assert main([*args, "--roles", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"occugrid: error: {path}: not JSON (")
    assert err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def _grade(*results) -> BerkeleyGrade:
    return BerkeleyGrade(
        submission=Path("s.py"),
        results=list(results),
        hints=[],
        tolerance=0.12,
        sign_tolerance=0.1,
        isolation="none",
        isolation_note="",
    )


def _forty_five(mine_value: float) -> ScenarioResult:
    """The 45-degree scan where the expected staircase voxel (21, 20) holds `mine_value`."""
    right = np.zeros((40, 40))
    right[20, 20] = right[21, 20] = FREE
    mine = right.copy()
    mine[21, 20] = mine_value
    return ScenarioResult(
        checkpoint="2",
        name="Checkpoint 2: one ray at 45 degrees",
        passed=False,
        detail="1 voxels differ",
        scenario=FORTY_FIVE,
        mine=mine,
        right=right,
    )


def _bag(passed: bool) -> BagResult:
    return BagResult(checkpoint="2", name="Checkpoint 2: b: map", passed=passed, detail="", bag="b")


def test_a_45_degree_scan_that_only_missed_voxels_is_advice_when_the_bags_pass() -> None:
    missed, bag = _forty_five(0.0), _bag(True)
    assign_roles([missed, bag], load_roles())
    assert (missed.role, bag.role) == (ADVICE, GATING)
    assert missed.detail.splitlines()[-1].startswith("Advice, not counted: your walk only missed")
    assert _grade(missed, bag).checkpoints == {"1": False, "2": True}
    # a wrong value, or a bag out of tolerance, and the scan gates as before
    for scan, bag in ((_forty_five(2 * FREE), _bag(True)), (_forty_five(0.0), _bag(False))):
        assign_roles([scan, bag], load_roles())
        assert scan.role == GATING
        assert _grade(scan, bag).checkpoints["2"] is False


def test_results_count_only_gating_points() -> None:
    defaults = ParameterResult(
        checkpoint="1", name="Checkpoint 1: defaults", passed=True, detail="", overrides={}
    )
    missing = MissingResult(
        checkpoint="1",
        name="Checkpoint 1: without ~x/num",
        passed=False,
        detail="Initialize() raised KeyError",
        parameter="x/num",
    )
    bag = _bag(True)
    assign_roles([defaults, missing, bag], load_roles())
    assert missing.detail.endswith(
        "\nAdvice, not counted for the checkpoint: " + _why("missing/*") + "."
    )
    grade = _grade(defaults, missing, bag)
    results = berkeley_results(grade)
    assert results["score"] == 2.0
    assert [(t["score"], t["max_score"], t["status"]) for t in results["tests"]] == [
        (1.0, 1.0, "passed"),
        (0.0, 0.0, "failed"),
        (1.0, 1.0, "passed"),
    ]
    assert [t["extra_data"] for t in results["tests"]] == [
        {"id": "parameters/defaults", "role": "gating"},
        {"id": "missing/x/num", "role": "advice"},
        {"id": "bag/b", "role": "gating"},
    ]
    assert results["extra_data"]["checkpoints"] == {"1": True, "2": True}
    assert "  advice (not counted): Checkpoint 1: without ~x/num" in results["output"]


def _criterion(passed: bool) -> Criterion:
    return Criterion(passed=passed, differing=0 if passed else 7, detail="")


def test_a_dd2410_criterion_made_advice_no_longer_decides_the_grade(tmp_path: Path) -> None:
    comparison = BagComparison(
        occupied=_criterion(True),
        c_map=_criterion(True),
        updates=_criterion(True),
        inflated=_criterion(False),
        missing_occupied=np.zeros((2, 2), bool),
        extra_occupied=np.zeros((2, 2), bool),
    )
    bag = BagGrade("stage_1", False, comparison=comparison)
    assert KthGrade(Path("m.py"), [bag], 0, "none", "").grade == "E"
    rules = {"kth": [{"tests": "inflated/*", "role": "advice"}]}
    lenient = KthGrade(Path("m.py"), [bag], 0, "none", "", load_roles(_write(tmp_path, rules)))
    assert lenient.grade == "C"
    results = kth_results(lenient)
    assert results["score"] == 3.0
    assert [t["max_score"] for t in results["tests"]] == [1.0, 1.0, 1.0, 0.0]
    assert results["tests"][3]["extra_data"] == {"id": "inflated/stage_1", "role": "advice"}


def test_gradescope_grades_with_the_roles_the_zip_was_built_with() -> None:
    config = {"roles": {"berkeley": [{"tests": "missing/*", "role": "gating", "points": 2}]}}
    roles = _roles(config)
    assert roles.of("berkeley", "missing/x/num") == Role(GATING, 2)
    assert roles.of("berkeley", "scan/ray_along_x") == Role(GATING, 1)
