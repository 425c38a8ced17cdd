"""Grading DD2410 submissions end to end: known submissions get their grades, hostile ones a
verdict, the class gradebook is resumable. Runs in the real sandbox (bubblewrap when present)."""

from __future__ import annotations

import csv
import json
import os
import shutil
import socket
from pathlib import Path

import pytest

from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "kth"
HOSTILE = ROOT / "tests" / "submissions" / "kth_hostile"

# submission -> (grade, a hint the report must give)
EXPECTED = {
    "correct_c": ("C", None),
    "e_only": ("E", "no free space"),
    "round_instead_of_int": ("F", "round()"),
    "yaw_ignored": ("F", "leaves out the robot's yaw"),
    "range_max_inclusive": ("F", "readings equal to range_max"),
    "interleaved": ("E", "beam by beam"),
    "strict_inflation": ("E", "strict disc"),
    "stale_update": ("E", None),
    "template": ("F", None),
}


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three seconds of stage 4: short, yet every known mistake shows on it."""
    bag = tmp_path_factory.mktemp("bags") / "stage_4_short.bag"
    assert main(["sim", "kth", "--stage", "4", "--duration", "3", "--out", str(bag)]) == 0
    return bag


@pytest.fixture(scope="module")
def class_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("class")
    for name in EXPECTED:
        source = {
            "correct_c": KNOWN / "percell_c.py",
            "template": ROOT / "student_template" / "kth" / "mapping.py",
        }.get(name, KNOWN / f"{name}.py")
        (folder / name).mkdir()
        shutil.copy(source, folder / name / "mapping.py")
    return folder


@pytest.fixture(scope="module")
def graded_class(class_folder: Path, short_bag: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("graded")
    args = ["grade-all", "kth", str(class_folder), "--out", str(out), "--bags", str(short_bag)]
    assert main([*args, "--jobs", "2"]) == 0
    return out


def _grades(out: Path) -> dict[str, str]:
    with (out / "grades.csv").open() as handle:
        return {row["student"]: row["grade"] for row in csv.DictReader(handle)}


def test_known_submissions_get_their_grades(graded_class: Path) -> None:
    assert _grades(graded_class) == {name: grade for name, (grade, _) in EXPECTED.items()}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_results_follow_gradescope_schema_and_carry_hints(graded_class: Path, name: str) -> None:
    results = json.loads((graded_class / name / "results.json").read_text())
    grade, hint = EXPECTED[name]
    assert results["extra_data"]["grade"] == grade
    assert len(results["tests"]) == 4
    for test in results["tests"]:
        assert set(test) == {
            *("name", "score", "max_score", "status", "output", "visibility", "extra_data")
        }
        assert test["extra_data"]["role"] == "gating"
        assert test["status"] == ("passed" if test["score"] == test["max_score"] else "failed")
    assert results["score"] == sum(t["score"] for t in results["tests"])
    assert results["score"] == {"C": 4, "E": None, "F": None}[grade] or grade != "C"
    outputs = "\n".join(t["output"] for t in results["tests"])
    if hint:
        assert hint in outputs
    report = (graded_class / name / "report.html").read_text()
    assert f"Grade {grade}" in report
    assert report.count("data:image/png;base64,") == 9


def test_stale_update_names_the_scan_and_cell(graded_class: Path) -> None:
    results = json.loads((graded_class / "stale_update" / "results.json").read_text())
    updates = next(t for t in results["tests"] if t["name"].endswith("map updates (C)"))
    assert updates["output"].startswith("scan 0: the update says -1 at cell (")


def test_grade_all_resumes_without_redoing_finished_students(
    graded_class: Path, class_folder: Path, short_bag: Path, capsys
) -> None:
    before = (graded_class / "grades.csv").read_text()
    stamp = (graded_class / "e_only" / "results.json").stat().st_mtime_ns
    (graded_class / "yaw_ignored" / "results.json").unlink()
    args = ["grade-all", "kth", str(class_folder), "--out", str(graded_class)]
    assert main([*args, "--bags", str(short_bag)]) == 0
    assert "8 of 9 students already graded; grading the other 1" in capsys.readouterr().out
    assert (graded_class / "e_only" / "results.json").stat().st_mtime_ns == stamp
    assert (graded_class / "grades.csv").read_text() == before


# -- hostile submissions ----------------------------------------------------------------------

HOSTILE_EXPECTED = {
    "never_returns": ("F", "its first update_map call did not end within 20 s"),
    "sleeps_at_import": (
        "F",
        "its start-up (importing mapping.py and building Mapping(...)) did not end within 20 s",
    ),
    "allocates": ("F", "MemoryError"),
    "os_exit": ("F", "exited before the end of the replay"),
    "system_exit_at_import": ("F", "it exited during its start-up (importing mapping.py"),
    "crashes_midrun": ("F", "the fifth scan broke me"),
    "floods_output": ("E", None),
    "fakes_results": ("F", "0 extra"),
    "monkeypatches": ("F", None),
    "opens_socket": ("E", None),
    "leaves_daemon": ("E", None),
    "forks_many": ("E", None),
    "nonsense_types": ("F", "update_map returned a str as the map on scan 0"),
}


def _sandbox_processes(marker: str) -> list[str]:
    """Processes of the sandbox uids (61000 and up) whose command line names `marker`: a forked
    child keeps its parent's command line, so this finds every leftover of one grading."""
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


def test_hostile_submissions_each_get_a_verdict(short_bag: Path, tmp_path: Path) -> None:
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    os.environ["OCCUGRID_TEST_PORT"] = str(listener.getsockname()[1])  # the sandbox clears env
    folder = tmp_path / "hostile"
    folder.mkdir()
    for name in HOSTILE_EXPECTED:
        shutil.copy(HOSTILE / f"{name}.py", folder / f"{name}.py")
    out = tmp_path / "out"
    bag = tmp_path / f"hostile_{os.getpid()}.bag"  # a name only this grading's processes carry
    shutil.copy(short_bag, bag)
    args = ["grade-all", "kth", str(folder), "--out", str(out), "--bags", str(bag)]
    # the limits are the defaults: each bag's follow from the reference's time on it
    status = main([*args, "--jobs", "2"])
    listener.close()
    assert status == 0
    assert _grades(out) == {name: grade for name, (grade, _) in HOSTILE_EXPECTED.items()}
    for name, (_, reason) in HOSTILE_EXPECTED.items():
        results = json.loads((out / name / "results.json").read_text())
        assert results["extra_data"]["grade"] == HOSTILE_EXPECTED[name][0]
        if reason:
            assert reason in "\n".join(t["output"] for t in results["tests"]), name
    # nothing the submissions wrote was taken for the grader's own files
    assert json.loads((out / "fakes_results" / "results.json").read_text())["score"] < 4
    assert _sandbox_processes(bag.name) == []


def test_searching_the_file_system_finds_no_reference(short_bag: Path, tmp_path: Path) -> None:
    """Its search at import takes as long as the machine is slow: its start-up limit is wide."""
    out = tmp_path / "out"
    submission = HOSTILE / "snoops_for_reference.py"
    args = ["grade", "kth", str(submission), "--out", str(out), "--bags", str(short_bag)]
    assert main([*args, "--startup-seconds", "900"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["extra_data"]["grade"] == "F"
    occupied = next(t for t in results["tests"] if t["name"].endswith("occupied cells (E)"))
    assert "0 extra" in occupied["output"]


STUCK = {
    "sleeps_at_import": (
        "its start-up (importing mapping.py and building Mapping(...)) did not end within 20 s"
    ),
    "never_returns": "its first update_map call did not end within 20 s",
    "system_exit_at_import": (
        "it exited during its start-up (importing mapping.py or building Mapping(...)) without "
        "handing back its maps (exit status 0): does the code call exit() or os._exit()?"
    ),
}


def test_a_submission_stuck_before_its_first_callback_skips_its_other_bags(
    short_bag: Path, tmp_path: Path
) -> None:
    bags = tmp_path / "bags"
    bags.mkdir()
    for name in ("a", "b", "c"):
        shutil.copy(short_bag, bags / f"{name}.bag")
    folder = tmp_path / "class"
    folder.mkdir()
    for name in [*STUCK, "nonsense_types"]:
        shutil.copy(HOSTILE / f"{name}.py", folder / f"{name}.py")
    out = tmp_path / "out"
    args = ["grade-all", "kth", str(folder), "--out", str(out), "--bags", str(bags)]
    assert main([*args, "--jobs", "2"]) == 0
    # a first callback that returns nonsense returned: every bag is run, and says so itself
    results = json.loads((out / "nonsense_types" / "results.json").read_text())
    said = {t["name"].split(": ")[0]: t["output"] for t in results["tests"]}
    assert set(said) == {"a", "b", "c"}
    for output in said.values():
        assert "update_map returned a str as the map on scan 0" in output
        assert "not run" not in output
    for name, reason in STUCK.items():
        results = json.loads((out / name / "results.json").read_text())
        said = {t["name"].split(": ")[0]: t["output"] for t in results["tests"]}
        skipped = f"not run: on a the run stopped before its first callback returned ({reason})"
        assert said == {
            "a": f"The run gave nothing to compare: {reason}",
            "b": f"The run gave nothing to compare: {skipped}",
            "c": f"The run gave nothing to compare: {skipped}",
        }, name
