"""grade-all's class.html: the tables hold the class's numbers, and every plot loads in a real
browser (headless Chromium; skipped where none is installed)."""

from __future__ import annotations

import csv
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from grader.classwork.class_page import (
    class_report_html,
    first_wrong_scans,
    grade_distribution,
    hint_counts,
    histogram,
    load_results,
    pass_rates,
    slowest,
)
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "kth"
CLASS = {
    "ann": KNOWN / "percell_c.py",
    "ben": KNOWN / "e_only.py",
    "cat": KNOWN / "yaw_ignored.py",
    "dan": KNOWN / "percell_c.py",  # a copy of ann's
    "eve": ROOT / "student_template" / "kth" / "mapping.py",
}
YAW_HINT = "leaves out the robot's yaw"


@pytest.fixture(scope="module")
def graded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("class_report")
    bag = base / "stage_4_short.bag"
    assert main(["sim", "kth", "--stage", "4", "--duration", "3", "--out", str(bag)]) == 0
    folder = base / "class"
    folder.mkdir()
    for name, source in CLASS.items():
        shutil.copy(source, folder / f"{name}.py")
    out = base / "out"
    args = ["grade-all", "kth", str(folder), "--out", str(out), "--bags", str(bag)]
    assert main([*args, "--jobs", "2", "--similarity"]) == 0
    return out


def _results(out: Path) -> dict:
    return load_results(out, list(CLASS))


def test_grade_distribution_counts_each_grade(graded: Path) -> None:
    assert grade_distribution("kth", _results(graded)) == [("C", 2), ("E", 1), ("F", 2)]


def test_pass_rates_count_each_bag_criterion(graded: Path) -> None:
    assert pass_rates(_results(graded)) == [
        ("stage_4_short: occupied cells (E)", 3, 5),
        ("stage_4_short: map with free space (C)", 2, 5),
        ("stage_4_short: map updates (C)", 4, 5),  # only e_only's empty updates are wrong
        ("stage_4_short: inflated map (C)", 2, 5),
    ]


def test_hints_are_counted_per_student(graded: Path) -> None:
    counts = dict(hint_counts(_results(graded)))
    assert sum(c for h, c in counts.items() if YAW_HINT in h) == 1
    assert sum(c for h, c in counts.items() if "no free space" in h) == 2  # ben and eve


def test_first_wrong_scan_is_recorded_for_each_failing_student(graded: Path) -> None:
    results = _results(graded)
    assert first_wrong_scans(results) == {"stage_4_short": [0, 0, 0]}  # ben, cat, eve
    per_student = {s: r["extra_data"]["first_wrong_scan"] for s, r in results.items()}
    assert per_student["ann"] == per_student["dan"] == {"stage_4_short": None}


def test_histogram_bins_cover_zero_to_the_last_scan() -> None:
    assert histogram([0, 0, 3]) == [("0", 2), ("1", 0), ("2", 0), ("3", 1)]
    assert histogram([0, 5, 19, 25], bins=10) == [
        ("0-2", 1),
        ("3-5", 1),
        ("6-8", 0),
        ("9-11", 0),
        ("12-14", 0),
        ("15-17", 0),
        ("18-20", 1),
        ("21-23", 0),
        ("24-26", 1),
    ]


def test_slowest_lists_callback_time_highest_first(graded: Path) -> None:
    results = _results(graded)
    rows = slowest(results, n=5)
    assert [t for _, t in rows] == sorted((t for _, t in rows), reverse=True)
    assert {s for s, _ in rows[:3]} == {"ann", "cat", "dan"}  # the per-cell C solutions
    assert [s for s, _ in rows[3:]] == ["ben", "eve"]  # endpoints only; the template's stubs
    assert all(t == results[s]["extra_data"]["callback_seconds"] for s, t in rows)


def test_class_html_shows_tables_and_the_copied_pair(graded: Path) -> None:
    page = (graded / "class.html").read_text()
    assert "<p>5 students graded.</p>" in page
    assert "<tr><td>C</td><td class='n'>2</td></tr>" in page
    row = "<tr><td>stage_4_short: occupied cells (E)</td><td class='n'>3</td><td class='n'>5</td>"
    assert row in page
    assert page.count("data:image/png;base64,") == 3  # grades, pass rates, one bag's histogram
    assert "<tr><td>0</td><td class='n'>3</td></tr>" in page  # the histogram's table
    # dan copied ann; cat's yaw_ignored is percell_c with one mistake: the same lineage
    assert "'>ann</a></td><td>dan</td><td>1.00</td><td>1.00</td></tr>" in page
    assert page.count("<a href='similarity.html#pair-") == 3
    with (graded / "similarity.csv").open() as handle:
        pairs = {(r["student_a"], r["student_b"]) for r in csv.DictReader(handle)}
    assert pairs == {("ann", "dan"), ("ann", "cat"), ("cat", "dan")}


def test_berkeley_class_report_rates_each_checkpoint_test() -> None:
    def results(cp1: bool, cp2: bool, hints: list[str]) -> dict:
        tests = [
            {
                "name": "Checkpoint 1: parameters (launch defaults)",
                "status": "passed" if cp1 else "failed",
            },
            {
                "name": "Checkpoint 2: lab_room.bag: map within tolerance",
                "status": "passed" if cp2 else "failed",
            },
        ]
        extra = {"checkpoints": {"1": cp1, "2": cp2}, "hints": hints, "callback_seconds": 1.0}
        return {"tests": tests, "extra_data": extra}

    klass = {
        "a": results(True, True, []),
        "b": results(True, False, ["clamp", "clamp"]),
        "c": results(False, False, ["clamp"]),
    }
    assert grade_distribution("berkeley", klass) == [
        ("both checkpoints", 1),
        ("checkpoint 1 only", 1),
        ("checkpoint 2 only", 0),
        ("neither checkpoint", 1),
    ]
    assert pass_rates(klass) == [
        ("Checkpoint 1: parameters (launch defaults)", 2, 3),
        ("Checkpoint 2: lab_room.bag: map within tolerance", 1, 3),
    ]
    page = class_report_html("berkeley", klass)
    assert "<tr><td>clamp</td><td class='n'>2</td></tr>" in page
    assert "compares each bag's final map, not scan by scan" in page


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (apt-get install chromium)")
def test_every_image_of_class_html_loads_in_headless_chromium(graded: Path, tmp_path: Path) -> None:
    command = [
        str(CHROMIUM),
        "--headless",
        "--no-sandbox",  # root in a container has no user namespace for Chromium's own sandbox
        "--disable-gpu",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--virtual-time-budget=10000",
        "--dump-dom",
        (graded / "class.html").as_uri(),
    ]
    dom = subprocess.run(command, capture_output=True, text=True, timeout=300, check=True).stdout
    found = re.search(r'<body data-images="(\d+)/(\d+)"', dom)
    assert found, dom[:500]
    assert found.groups() == ("3", "3")
