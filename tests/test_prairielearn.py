"""PrairieLearn's external grader: the image's files, and the entrypoint run as PrairieLearn runs
it (/grade/student in, /grade/results/results.json out) on known submissions, each results.json
checked against PrairieLearn's schema; a failure of the grader is `gradable: false`."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from grader.prairielearn.run import MAX_BYTES, fit, grade, prairielearn_results
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "kth"
BAG = "stage_4_short"
# PrairieLearn's keys (docs/externalGrading.md; schemas/infoQuestion.ts rejects unknown options)
RESULTS_KEYS = {"gradable", "score", "message", "output", "images", "tests", "succeeded"}
TEST_KEYS = {"name", "description", "points", "max_points", "message", "output", "images"}
OPTION_KEYS = {"image", "entrypoint", "serverFilesCourse", "timeout", "enableNetworking"}


def check_schema(results: dict[str, Any]) -> None:
    """What PrairieLearn accepts as results.json: a score in [0, 1], a boolean gradable, tests
    with numeric points and max_points (shown only when every test has both)."""
    assert set(results) <= RESULTS_KEYS, set(results) - RESULTS_KEYS
    assert isinstance(results["gradable"], bool)
    assert isinstance(results["score"], float) and 0.0 <= results["score"] <= 1.0
    assert isinstance(results["message"], str)
    for test in results["tests"]:
        assert set(test) <= TEST_KEYS, set(test) - TEST_KEYS
        assert isinstance(test["name"], str) and test["name"]
        assert isinstance(test["points"], float) and isinstance(test["max_points"], float)
        assert 0.0 <= test["points"] <= test["max_points"]
    assert len(json.dumps(results).encode()) <= MAX_BYTES


@pytest.fixture(scope="module")
def grader_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    hidden = tmp_path_factory.mktemp("hidden")
    bag = hidden / f"{BAG}.bag"
    assert main(["sim", "kth", "--stage", "4", "--duration", "3", "--out", str(bag)]) == 0
    out = tmp_path_factory.mktemp("pl") / "grader"
    args = ["prairielearn", "kth", "--out", str(out), "--hidden", str(hidden), "--only-hidden"]
    # wide: percell_c's run on the bag takes 30 s of wall clock with both cores busy
    assert main([*args, "--wall-seconds", "240", "--image", "ghcr.io/course/occugrid-kth"]) == 0
    return out


def run_entrypoint(
    folder: Path, tmp_path: Path, files: dict[str, str], python: str = sys.executable
) -> dict[str, Any]:
    """A stand-in for PrairieLearn's container: a copy of the image's source, the submission in
    /grade/student, the entrypoint run as root with the kit on its path."""
    source = tmp_path / "occugrid" / "source"
    shutil.copytree(folder / "image" / "source", source)
    grade_root = tmp_path / "grade"
    (grade_root / "student").mkdir(parents=True)
    for name, text in files.items():
        (grade_root / "student" / name).write_text(text)
    env = {
        **os.environ,
        "GRADE_ROOT": str(grade_root),
        "OCCUGRID_SOURCE": str(source),
        "OCCUGRID_PYTHON": python,
        "PYTHONPATH": str(source / "kit"),  # as the Dockerfile's setup.sh installs it
    }
    done = subprocess.run(
        ["bash", str(folder / "image" / "entrypoint")],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads((grade_root / "results" / "results.json").read_text())


def test_the_folder_holds_the_images_files_and_the_questions_options(grader_folder: Path) -> None:
    image = grader_folder / "image"
    assert (image / "entrypoint").stat().st_mode & 0o777 == 0o755
    assert "@TIME_BUDGET@" not in (image / "entrypoint").read_text()
    assert 'BUDGET="${OCCUGRID_TIME_BUDGET:-360}"' in (image / "entrypoint").read_text()
    dockerfile = (image / "Dockerfile").read_text()
    assert "RUN AUTOGRADER_ROOT=/occugrid bash /occugrid/source/setup.sh" in dockerfile
    source = image / "source"
    # the Gradescope zip's staged files, unpacked: the same kit, reference, bags and cache
    for name in (
        "autograder.json",
        "setup.sh",
        "kit/grader/prairielearn/run.py",
        "kit/grader/gradescope/run.py",
        "reference_solution/kth/mapping.py",
        f"hidden/{BAG}.bag",
    ):
        assert (source / name).is_file(), name
    assert [p.name for p in (source / "reference-cache").glob("*/*")] == ["Mapping"]
    info = json.loads((grader_folder / "info.json").read_text())
    assert info == {
        "gradingMethod": "External",
        "externalGradingOptions": {
            "image": "ghcr.io/course/occugrid-kth",
            "entrypoint": "/occugrid/entrypoint",
            "timeout": 360,
            "enableNetworking": False,
        },
    }
    assert set(info["externalGradingOptions"]) <= OPTION_KEYS


def test_a_c_submission_scores_one_with_every_criterions_points(
    grader_folder: Path, tmp_path: Path
) -> None:
    results = run_entrypoint(
        grader_folder, tmp_path, {"mapping.py": (KNOWN / "percell_c.py").read_text()}
    )
    check_schema(results)
    assert results["gradable"] is True
    assert results["score"] == 1.0
    assert [(t["points"], t["max_points"]) for t in results["tests"]] == [(1.0, 1.0)] * 4
    assert results["tests"][0]["name"] == f"{BAG}: occupied cells (E)"
    assert results["message"].startswith("DD2410 Mapping: grade C (tolerance 0 pixels)")


def test_an_e_submission_scores_its_fraction_of_the_points(
    grader_folder: Path, tmp_path: Path
) -> None:
    results = run_entrypoint(
        grader_folder, tmp_path, {"mapping.py": (KNOWN / "e_only.py").read_text()}
    )
    check_schema(results)
    assert results["gradable"] is True
    assert results["score"] == 0.25  # the E criterion of four
    assert "Your map has no free space." in results["tests"][1]["message"]


def test_a_submission_without_mapping_py_is_graded_zero_with_the_reason(
    grader_folder: Path, tmp_path: Path
) -> None:
    results = run_entrypoint(grader_folder, tmp_path, {"notes.txt": "I forgot the file"})
    check_schema(results)
    assert results["gradable"] is True  # the student's own mistake: a grade, not a fault
    assert results["score"] == 0.0
    assert "mapping.py" in results["message"]


def test_a_grader_that_cannot_start_leaves_a_not_gradable_results_json(
    grader_folder: Path, tmp_path: Path
) -> None:
    python = str(tmp_path / "no-such-python")
    results = run_entrypoint(grader_folder, tmp_path, {"mapping.py": "x = 1\n"}, python=python)
    check_schema(results)
    assert results["gradable"] is False
    assert results["message"].startswith(
        "The grader could not grade this submission (the kit is not installed)"
    )
    assert "was the image built from its Dockerfile" in results["output"]


def test_a_grader_bug_is_not_gradable_with_the_traceback(tmp_path: Path) -> None:
    source = tmp_path / "source"  # no autograder.json: the image was built wrong, not the student
    source.mkdir()
    (tmp_path / "student").mkdir()
    results = grade(source, tmp_path / "student")
    check_schema(results)
    assert results["gradable"] is False
    assert results["score"] == 0.0
    assert "costs you nothing" in results["message"]
    assert "FileNotFoundError" in results["output"]


def test_points_and_score_come_from_the_gradescope_tests() -> None:
    graded = {
        "score": 3.0,
        "output": "grade E",
        "tests": [
            {"name": "a", "score": 2.0, "max_score": 2.0, "output": "ok"},
            {"name": "b", "score": 1.0, "max_score": 2.0, "output": "half"},
            {"name": "advice", "score": 0.0, "max_score": 0.0, "output": "a hint"},
        ],
    }
    results = prairielearn_results(graded)
    check_schema(results)
    assert results["score"] == 0.75
    assert [(t["name"], t["points"], t["max_points"]) for t in results["tests"]] == [
        ("a", 2.0, 2.0),
        ("b", 1.0, 2.0),
        ("advice", 0.0, 0.0),
    ]


def test_a_results_json_over_a_megabyte_is_cut_to_fit() -> None:
    tests = [
        {"name": f"t{k}", "score": 0.0, "max_score": 1.0, "output": "x" * 4000} for k in range(400)
    ]
    results = prairielearn_results({"output": "", "tests": tests})
    assert len(json.dumps(results).encode()) > MAX_BYTES
    text = fit(results)
    assert len(text.encode()) <= MAX_BYTES
    check_schema(json.loads(text))
