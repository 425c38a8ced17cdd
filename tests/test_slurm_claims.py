"""How Slurm array tasks share a round's students (grader.classwork.executors.grade_claimed): each
takes its own chunk, then the students no task has started, each by an O_EXCL claim in the
student's folder; what each came to goes to the task's outcomes file as JSON lines. Stand-in
graders of the kit's side, run in this process as two tasks would run one after the other
(tests/test_grade_all_executors.py grades a class on the real single-node Slurm)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from grader.classwork import executors
from grader.classwork.executors import (
    CLAIM,
    GradingPlan,
    _new_outcomes,
    claim,
    grade_claimed,
    outcomes_file,
    read_claim,
)

CALLS: list[str] = []


def counting_grader(args: argparse.Namespace):
    """A grader that writes a C for everyone and remembers whom it graded."""

    def grade(submission: Path, folder: Path, slot: int) -> str:
        CALLS.append(submission.parent.name)
        results = {"score": 4.0, "tests": [], "extra_data": {"lab": "kth", "grade": "C"}}
        (folder / "results.json").write_text(json.dumps(results))
        return "C"

    return grade


@pytest.fixture
def round_of(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A round of students a..d in two chunks, its work file, and a way to run a task of it."""
    CALLS.clear()
    monkeypatch.setattr(executors, "_graders", {})
    work = []
    for name in "abcd":
        (tmp_path / "class" / name).mkdir(parents=True)
        (tmp_path / "class" / name / "mapping.py").write_text("")
        work.append((name, tmp_path / "class" / name / "mapping.py", tmp_path / "out" / name))
    work_file = tmp_path / "submitit" / "work-0.json"
    work_file.parent.mkdir()
    work_file.write_text(json.dumps([[s, str(p), str(f)] for s, p, f in work]))
    plan = GradingPlan("kth", f"{__name__}:counting_grader", argparse.Namespace(), retries=0)

    def run(index: int, chunk: list) -> list:
        monkeypatch.setenv("SLURM_ARRAY_JOB_ID", "7")
        monkeypatch.setenv("SLURM_ARRAY_TASK_ID", str(index))
        return grade_claimed(plan, chunk, str(work_file))

    return work, work_file, run


def test_a_task_done_with_its_chunk_takes_over_the_students_no_task_started(round_of) -> None:
    work, work_file, run = round_of
    outcomes = run(0, work[:2])
    assert [(o.student, o.status, o.verdict) for o in outcomes] == [
        ("a", "graded", "C"),
        ("b", "graded", "C"),
        ("c", "graded", "C"),
        ("d", "graded", "C"),
    ]
    assert CALLS == ["a", "b", "c", "d"]
    for _, _, folder in work:
        assert read_claim(folder)["task"] == "7_0"
        assert json.loads((folder / "results.json").read_text())["extra_data"]["grade"] == "C"
    lines = outcomes_file(work_file, "7_0").read_text().splitlines()
    assert [json.loads(line)["student"] for line in lines] == ["a", "b", "c", "d"]
    # the task of c and d starts when a CPU frees: everything is taken, nothing is graded twice
    assert run(1, work[2:]) == []
    assert CALLS == ["a", "b", "c", "d"]
    assert not outcomes_file(work_file, "7_1").exists()


def test_a_student_another_task_holds_is_left_to_it_and_the_rest_is_taken_after_the_chunk(
    round_of,
) -> None:
    work, _, run = round_of
    assert claim(work[0][2], "7_0")  # task 0 is grading a
    assert not claim(work[0][2], "7_5")
    outcomes = run(1, work[2:3])  # its chunk is c: then d, then back to b (a is task 0's)
    assert [o.student for o in outcomes] == ["c", "d", "b"]
    assert read_claim(work[0][2])["task"] == "7_0"
    assert not (work[0][2] / "results.json").exists()


def test_a_graded_student_is_never_claimed_again(round_of) -> None:
    work, _, run = round_of
    run(0, work)
    (work[1][2] / CLAIM).unlink()  # the controller removes the claims when the round ends
    assert not claim(work[1][2], "7_3")
    assert run(3, work[1:2]) == []


def test_the_controller_reads_only_whole_lines_of_a_tasks_outcomes(tmp_path: Path) -> None:
    work_file = tmp_path / "work-1.json"
    said = outcomes_file(work_file, "9_0")
    line = {"student": "a", "status": "graded", "verdict": "E", "reason": "", "tries": 1, "log": []}
    text = json.dumps(line)
    said.write_text(text + "\n" + text.replace('"a"', '"b"')[:20])  # b is being written
    read: dict[Path, int] = {}
    assert [(o.student, o.verdict) for o in _new_outcomes(work_file, read)] == [("a", "E")]
    with open(said, "a") as handle:
        handle.write(text.replace('"a"', '"b"')[20:] + "\n")
    assert [o.student for o in _new_outcomes(work_file, read)] == ["b"]
    assert _new_outcomes(work_file, read) == []
    assert outcomes_file(tmp_path / "work-0.json", "9_0") != said  # rounds do not mix
    assert _new_outcomes(tmp_path / "work-0.json", {}) == []
