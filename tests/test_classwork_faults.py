"""The retry rules of grader.classwork.faults on a grader's own failures (a full disk, a lost
sandbox uid), with stand-in graders of the kit's side: no student code and no sandbox run here
(tests/test_grade_all_executors.py kills real runs and workers)."""

from __future__ import annotations

import errno
import json
from pathlib import Path

from grader.classwork.faults import grade_with_retries, read_results
from occugrid.errors import SandboxError


class FlakyGrader:
    """Fails with `error` on its first `failures` calls, then writes a C."""

    def __init__(self, failures: int, error: Exception) -> None:
        self.failures, self.error, self.calls = failures, error, 0

    def __call__(self, submission: Path, folder: Path, slot: int) -> str:
        self.calls += 1
        if self.calls <= self.failures:
            raise self.error
        (folder / "report.html").write_text("<p>Grade C</p>")
        results = {"score": 4.0, "tests": [], "extra_data": {"lab": "kth", "grade": "C"}}
        (folder / "results.json").write_text(json.dumps(results))
        return "C"


def test_a_disk_that_fills_up_once_costs_a_try_not_the_grade(tmp_path: Path) -> None:
    grade = FlakyGrader(1, OSError(errno.ENOSPC, "No space left on device"))
    outcome = grade_with_retries(grade, "kth", "ada", tmp_path / "sub", tmp_path / "ada", retries=2)
    assert (outcome.status, outcome.verdict, outcome.tries, grade.calls) == ("graded", "C", 2, 2)
    assert outcome.log[0] == "try 1: the grader failed: OSError: [Errno 28] No space left on device"
    data = read_results(tmp_path / "ada")
    assert data is not None
    assert data["extra_data"] == {"lab": "kth", "grade": "C", "status": "graded"}
    assert (tmp_path / "ada" / "report.html").read_text() == "<p>Grade C</p>"
    assert sorted(p.name for p in (tmp_path / "ada").iterdir()) == [
        "grader-error.txt",
        "report.html",
        "results.json",
    ]


def test_a_grader_that_fails_on_every_try_leaves_not_gradable_with_the_reason(
    tmp_path: Path,
) -> None:
    grade = FlakyGrader(9, SandboxError("all 64 sandbox uids are in use"))
    outcome = grade_with_retries(grade, "kth", "bo", tmp_path / "sub", tmp_path / "bo", retries=1)
    assert (outcome.status, outcome.tries, grade.calls) == ("not_gradable", 2, 2)
    data = read_results(tmp_path / "bo")
    assert data is not None
    assert data["tests"] == [] and "grade" not in data["extra_data"]
    assert data["extra_data"]["status"] == "not_gradable"
    assert data["extra_data"]["status_reason"] == (
        "2 tries failed (try 1: the grader failed: SandboxError: all 64 sandbox uids are in use; "
        "try 2: the grader failed: SandboxError: all 64 sandbox uids are in use)"
    )
    assert not list((tmp_path / "bo").glob(".try-*"))
    assert not (tmp_path / "bo" / ".running").exists()


def test_a_half_written_results_file_is_not_a_finished_student(tmp_path: Path) -> None:
    (tmp_path / "results.json").write_text('{"score": 4.0, "tests": [], "extra_da')
    assert read_results(tmp_path) is None
    (tmp_path / "results.json").write_text('{"score": 4.0, "tests": []}')  # no extra_data
    assert read_results(tmp_path) is None
    (tmp_path / "results.json").write_text('{"score": 4.0, "extra_data": {"grade": "E"}}')
    assert read_results(tmp_path) == {"score": 4.0, "extra_data": {"grade": "E"}}
