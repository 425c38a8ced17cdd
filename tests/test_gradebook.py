"""The roster and the gradebooks an LMS imports (Canvas, Moodle, CSV), from results.json files
in grade-all's layout: the exact files, and one line for each roster that cannot be used.

The results.json files here are written by hand in the grader's schema (a real class's files are
exported in test_class_page); nothing is graded, so this module is fast."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

from grader.classwork.class_page import _short, class_report_html, roster_rows
from grader.classwork.roster import RosterError, match, read_roster
from occugrid.cli import main
from occugrid.errors import MissingExtraError
from occugrid.extras import require_extra
from tests.canvas_importer import InvalidHeaderRowError, Student, read_canvas_csv

MOODLE_INFO = ["First name", "Last name", "ID number", "Institution", "Department", "Email address"]
KTH_TESTS = ["stage_1: occupied cells (E)", "stage_1: map with free space (C)"]


def kth_results(grade: str, score: float, status: str = "graded") -> dict:
    passed = {"C": 2, "E": 1, "F": 0}[grade]
    tests = [
        {"name": n, "score": 1.0 if k < passed else 0.0, "max_score": 1.0, "status": "passed"}
        if k < passed
        else {"name": n, "score": 0.0, "max_score": 1.0, "status": "failed"}
        for k, n in enumerate(KTH_TESTS)
    ]
    extra: dict = {"lab": "kth", "grade": grade, "bags": {}, "hints": []}
    if status != "graded":
        extra |= {"status": status, "status_reason": "the worker was killed (SIGKILL) 3 times"}
    return {"score": score, "tests": tests, "extra_data": extra}


@pytest.fixture
def graded(tmp_path: Path) -> Path:
    """grade-all's folder of four students: C, E, F and one not gradable."""
    out = tmp_path / "out"
    for student, results in {
        "ann": kth_results("C", 2.0),
        "ben": kth_results("E", 1.0),
        "cy": kth_results("F", 0.0),
        "dee": kth_results("F", 0.0, status="not_gradable"),
    }.items():
        (out / student).mkdir(parents=True)
        (out / student / "results.json").write_text(json.dumps(results))
    return out


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


CANVAS_ROSTER = (
    "Student,ID,SIS User ID,SIS Login ID,Section,Mapping (7),Final Score\n"
    "    Points Possible,,,,,2,\n"
    '"Ek, Ann",1,u1,ann,S1,,\n'
    '"Berg, Ben",2,u2,ben,S1,,\n'
    '"Dahl, Dee",4,u4,dee,S2,,\n'
    '"Falk, Fia",6,u6,fia,S2,,\n'
)


def export(*args: str) -> int:
    return main(["export", *args])


def test_canvas_file_without_roster_names_each_folder_as_sis_login_id(
    graded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "canvas.csv"
    assert export("canvas", str(graded), "--out", str(target), "--assignment", "Mapping (7)") == 0
    assert target.read_text(encoding="utf-8") == (
        "Student,ID,SIS User ID,SIS Login ID,Section,Mapping (7)\n"
        "    Points Possible,,,,,2\n"
        "ann,,,ann,,2\n"
        "ben,,,ben,,1\n"
        "cy,,,cy,,0\n"
        "dee,,,dee,,\n"  # not gradable: no score, never a zero
    )
    assert capsys.readouterr().out.splitlines() == [
        "1 not gradable, left without a score (regrade them): dee",
        f"wrote {target} (4 students)",
    ]


def test_canvas_file_with_roster_keeps_its_ids_and_names_the_missing_and_unlisted(
    graded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    roster = write(tmp_path / "gradebook.csv", CANVAS_ROSTER)
    target = tmp_path / "canvas.csv"
    args = ["--out", str(target), "--roster", str(roster), "--assignment", "Mapping (7)"]
    assert export("canvas", str(graded), *args) == 0
    assert target.read_text(encoding="utf-8").splitlines() == [
        "Student,ID,SIS User ID,SIS Login ID,Section,Mapping (7)",  # Final Score is not written
        "    Points Possible,,,,,2",
        '"Ek, Ann",1,u1,ann,S1,2',
        '"Berg, Ben",2,u2,ben,S1,1',
        '"Dahl, Dee",4,u4,dee,S2,',
        '"Falk, Fia",6,u6,fia,S2,',  # handed nothing in
    ]
    assert capsys.readouterr().out.splitlines()[:2] == [
        "1 students of gradebook.csv handed nothing in: fia",
        "1 submissions match no 'SIS Login ID' of gradebook.csv: cy",
    ]


def test_canvas_assignment_must_be_title_and_id_and_a_column_of_a_canvas_roster(
    graded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "canvas.csv"
    assert export("canvas", str(graded), "--out", str(target), "--assignment", "Mapping") == 2
    assert capsys.readouterr().err == (
        "occugrid: error: --assignment 'Mapping': give the assignment as Canvas names its "
        'gradebook column, "Title (id)", e.g. "Mapping (12345)" (the id ends the assignment\'s '
        "URL)\n"
    )
    roster = write(tmp_path / "gradebook.csv", CANVAS_ROSTER)
    args = ["--out", str(target), "--roster", str(roster), "--assignment", "Mapping (8)"]
    assert export("canvas", str(graded), *args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "'Mapping (8)': not a column of the Canvas gradebook" in err
    assert "(its assignments: Mapping (7))" in err
    assert not target.exists()


def test_moodle_file_has_moodles_export_columns_and_the_roster_cells(
    graded: Path, tmp_path: Path
) -> None:
    roster = write(
        tmp_path / "moodle.csv",
        "First name;Surname;ID number;Institution;Department;Email address\n"
        "Ann;Ek;ann;KTH;EECS;ann@kth.se\n"
        "Ben;Berg;ben;KTH;EECS;ben@kth.se\n"
        "Cy;Ceder;cy;KTH;EECS;cy@kth.se\n"
        "Fia;Falk;fia;KTH;EECS;fia@kth.se\n",
    )
    target = tmp_path / "moodle.csv.out"
    args = ["--out", str(target), "--roster", str(roster), "--roster-key", "ID number"]
    assert export("moodle", str(graded), *args) == 0
    rows = list(csv.reader(target.read_text(encoding="utf-8").splitlines()))
    assert [r[:-1] for r in rows] == [
        [*MOODLE_INFO, "Assignment: DD2410 Mapping (Real)"],
        ["Ann", "Ek", "ann", "KTH", "EECS", "ann@kth.se", "2"],
        ["Ben", "Berg", "ben", "KTH", "EECS", "ben@kth.se", "1"],
        ["Cy", "Ceder", "cy", "KTH", "EECS", "cy@kth.se", "0"],
        ["Fia", "Falk", "fia", "KTH", "EECS", "fia@kth.se", ""],
    ]
    assert rows[0][-1] == "Last downloaded from this course"
    assert all(re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d", r[-1]) for r in rows[1:])


def test_plain_csv_of_a_berkeley_class_has_both_checkpoints_and_the_status(
    tmp_path: Path,
) -> None:
    out = tmp_path / "out"
    for student, checkpoints, score in (("a", (True, True), 8.0), ("b", (True, False), 3.0)):
        extra = {"lab": "berkeley", "checkpoints": dict(zip(("1", "2"), checkpoints, strict=True))}
        tests = [{"name": "t", "score": score, "max_score": 8.0, "status": "passed"}]
        (out / student).mkdir(parents=True)
        results = {"score": score, "tests": tests, "extra_data": extra}
        (out / student / "results.json").write_text(json.dumps(results))
    target = tmp_path / "grades.csv"
    assert export("csv", str(out), "--out", str(target)) == 0
    assert target.read_text(encoding="utf-8") == (
        "student,status,checkpoint_1,checkpoint_2,score,max_score,reason\n"
        "a,graded,yes,yes,8,8,\n"
        "b,graded,yes,no,3,8,\n"
    )


@pytest.mark.parametrize(
    "case",
    [
        (
            "Student,ID,SIS Login ID,Section\nAnn,1,ann,A\nBen,2,ann,A\n",
            "SIS Login ID",
            "'ann' is in rows 2 and 3; a 'SIS Login ID' must name one student",
        ),
        (
            "Student,ID,SIS Login ID,Section\nAnn,1,,A\n",
            "SIS Login ID",
            "row 2 has no 'SIS Login ID'; fill it in or remove the row",
        ),
        (
            "Student,ID,Section\nAnn,1,A\n",
            "SIS Login ID",
            "no column 'SIS Login ID' (its columns: Student, ID, Section); give the column",
        ),
        (
            "Student,ID,SIS Login ID,Section\nAnn,1,u-ann,A\n",
            "SIS Login ID",
            "no submission folder is named as a 'SIS Login ID' of it (it has 'u-ann', the "
            "folders 'ann')",
        ),
    ],
    ids=["duplicate", "blank", "no-column", "matches-nothing"],
)
def test_a_roster_that_cannot_be_used_is_one_line_before_anything_is_written(
    graded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], case: tuple[str, str, str]
) -> None:
    text, key, said = case
    roster = write(tmp_path / "roster.csv", text)
    target = tmp_path / "canvas.csv"
    args = ["--out", str(target), "--roster", str(roster), "--assignment", "Mapping (7)"]
    assert export("canvas", str(graded), *args, "--roster-key", key) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"occugrid: error: --roster {roster}: ")
    assert said in err
    assert err.count("\n") == 1
    assert not target.exists()


def test_grade_all_refuses_a_duplicate_roster_before_grading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "class"
    folder.mkdir()
    (folder / "ann.py").write_text("")
    roster = write(tmp_path / "r.csv", "SIS Login ID\nann\nann\n")
    out = tmp_path / "out"
    assert main(["grade-all", "kth", str(folder), "--out", str(out), "--roster", str(roster)]) == 2
    assert "'ann' is in rows 2 and 3" in capsys.readouterr().err
    assert not out.exists()  # nothing graded, not even the reference's runs


def test_a_canvas_roster_with_semicolons_and_a_bom_is_read(tmp_path: Path) -> None:
    roster = read_roster(
        write(
            tmp_path / "r.csv",
            "\ufeffStudent;ID;SIS User ID;SIS Login ID;Section\n"
            "    Points Possible;;;;\n"
            "Ek, Ann;1;u1;ann;S1\n",
        )
    )
    assert roster.columns == ["Student", "ID", "SIS User ID", "SIS Login ID", "Section"]
    assert list(roster.rows) == ["ann"]
    assert roster.rows["ann"]["Student"] == "Ek, Ann"


def test_roster_rows_link_reports_and_only_the_viewers_that_exist(graded: Path) -> None:
    (graded / "ann" / "report.html").write_text("<html></html>")
    viewers = graded / "ann" / "viewers"
    viewers.mkdir()
    (viewers / "stage_1.html").write_text("<html></html>")
    results = json.loads((graded / "ann" / "results.json").read_text())
    results["extra_data"]["viewers"] = [
        {"run": "stage_1", "path": "viewers/stage_1.html", "first_divergence": 3},
        {"run": "stage_2", "path": "viewers/stage_2.html", "first_divergence": None},  # not there
        {"run": "evil", "path": "../../etc/passwd", "first_divergence": None},
    ]
    (graded / "ann" / "results.json").write_text(json.dumps(results))
    loaded = {s: json.loads((graded / s / "results.json").read_text()) for s in ("ann", "ben")}
    roster = read_roster(write(graded.parent / "r.csv", "SIS Login ID\nann\nben\nzed\n"))
    rows = roster_rows(graded, ["ann", "ben"], loaded, match(roster, ["ann", "ben"]))
    assert [(r.student, r.status, r.report, r.viewers) for r in rows] == [
        # a viewer opens where the maps part, as the student's report.html links it
        ("ann", "graded", "ann/report.html", [("stage_1", "ann/viewers/stage_1.html#scan=3")]),
        ("ben", "graded", "ben/results.json", []),  # no report.html was written
        ("zed", "missing", None, []),
    ]
    page = class_report_html("kth", loaded, rows=rows)
    assert (
        "<td data-sort='ann'><a href='ann/report.html'>ann</a> "
        "<small><a href='ann/viewers/stage_1.html#scan=3'>stage_1</a></small></td>"
    ) in page
    assert "passwd" not in page


def _without(monkeypatch: pytest.MonkeyPatch, missing: str) -> None:
    """As if `missing` were not installed (a student's install, without the instructor extra)."""
    import importlib.util  # noqa: PLC0415

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == missing else find_spec(name, *a),
    )


def test_a_missing_extra_is_named_with_its_pip_command(monkeypatch: pytest.MonkeyPatch) -> None:
    _without(monkeypatch, "matplotlib")
    with pytest.raises(MissingExtraError) as caught:
        require_extra("matplotlib", "grade-all's class page (its charts)")
    assert str(caught.value) == (
        "grade-all's class page (its charts) needs matplotlib, from the kit's `instructor` "
        "extra: install it with pip install -e '.[instructor]' in the kit's folder"
    )


@pytest.mark.parametrize(
    ("missing", "command"),
    [
        ("matplotlib", ["grade-all", "kth", "CLASS", "--out", "OUT"]),
        ("copydetect", ["grade-all", "kth", "CLASS", "--out", "OUT", "--similarity"]),
        ("copydetect", ["similarity", "kth", "CLASS", "--out", "OUT"]),
    ],
)
def test_a_command_without_its_extra_says_so_in_one_line_before_any_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    missing: str,
    command: list[str],
) -> None:
    folder = tmp_path / "class"
    folder.mkdir()
    (folder / "ann.py").write_text("")
    out = tmp_path / "out"
    _without(monkeypatch, missing)
    args = [str(folder) if a == "CLASS" else str(out) if a == "OUT" else a for a in command]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"needs {missing}, from the kit's `instructor` extra: install it with pip" in err
    assert not out.exists()


def test_roster_errors_are_occugrid_errors() -> None:
    assert issubclass(RosterError, Exception)
    with pytest.raises(RosterError, match="no such file"):
        read_roster(Path("/nonexistent/roster.csv"))


def test_a_students_name_with_quotes_and_markup_is_escaped_in_the_roster(tmp_path: Path) -> None:
    student = "o'neil<b>"
    (tmp_path / student).mkdir()
    (tmp_path / student / "report.html").write_text("<html></html>")
    results = {student: kth_results("C", 2.0)}
    page = class_report_html("kth", results, rows=roster_rows(tmp_path, [student], results))
    assert (
        "<td data-sort='o&#x27;neil&lt;b&gt;'><a href='o%27neil%3Cb%3E/report.html'>"
        "o&#x27;neil&lt;b&gt;</a></td>"
    ) in page
    assert "<b>" not in page  # the name's markup is shown, never made


def test_a_long_test_name_heads_its_column_by_both_ends_and_whole_in_its_tooltip() -> None:
    name = "Checkpoint 1: Initialize() returns False without ~topics/sensor"
    assert _short(name) == "CP 1: Initialize()…ithout ~topics/sensor"
    assert _short("stage_1: occupied cells (E)") == "stage_1: occupied cells (E)"
    extra = {"lab": "berkeley", "checkpoints": {"1": False, "2": False}}
    results = {
        "a": {"score": 0.0, "tests": [{"name": name, "status": "failed"}], "extra_data": extra}
    }
    page = class_report_html("berkeley", results)
    assert f"<th data-type='num' class='test' title='{name}'>{_short(name)}</th>" in page


def test_canvas_file_from_a_roster_without_canvas_ids_names_the_key_as_sis_login_id(
    graded: Path, tmp_path: Path
) -> None:
    roster = write(tmp_path / "kth.csv", "Student,Username\nAnn Ek,ann\nBen Berg,ben\n")
    target = tmp_path / "canvas.csv"
    args = ["--out", str(target), "--roster", str(roster), "--roster-key", "Username"]
    assert export("canvas", str(graded), *args, "--assignment", "Mapping (7)") == 0
    assert target.read_text(encoding="utf-8").splitlines()[2:] == [
        "Ann Ek,,,ann,,2",
        "Ben Berg,,,ben,,1",
    ]


COURSE = [
    Student(1, "Ek, Ann", "u1", "ann"),
    Student(2, "Berg, Ben", "u2", "ben"),
    Student(4, "Dahl, Dee", "u4", "dee"),
    Student(6, "Falk, Fia", "u6", "fia"),
]


def test_canvas_importer_takes_the_file_with_the_roster_as_one_assignment_and_its_points(
    graded: Path, tmp_path: Path
) -> None:
    roster = write(tmp_path / "gradebook.csv", CANVAS_ROSTER)
    target = tmp_path / "canvas.csv"
    args = ["--out", str(target), "--roster", str(roster), "--assignment", "Mapping (7)"]
    assert export("canvas", str(graded), *args) == 0
    imported = read_canvas_csv(
        target.read_text(encoding="utf-8"), COURSE, {7: "Mapping", 8: "Quiz"}
    )
    assert imported.assignments == [("Mapping", 7)]  # no new assignment created
    assert imported.points_possible == {"Mapping (7)": "2"}
    assert imported.unmatched_rows == []
    assert imported.grades == {
        "Ek, Ann": {"Mapping (7)": "2"},
        "Berg, Ben": {"Mapping (7)": "1"},
        "Dahl, Dee": {"Mapping (7)": ""},  # not gradable: no score, never a zero
        "Falk, Fia": {"Mapping (7)": ""},
    }


def test_canvas_importer_matches_a_file_without_roster_by_sis_login_id(
    graded: Path, tmp_path: Path
) -> None:
    target = tmp_path / "canvas.csv"
    assert export("canvas", str(graded), "--out", str(target), "--assignment", "Mapping (7)") == 0
    imported = read_canvas_csv(target.read_text(encoding="utf-8"), COURSE, {7: "Mapping"})
    assert imported.assignments == [("Mapping", 7)]
    # cy is in no course: Canvas reports the row as a student it cannot find
    assert imported.unmatched_rows == ["cy"]
    assert {name: cells["Mapping (7)"] for name, cells in imported.grades.items()} == {
        "Ek, Ann": "2",
        "Berg, Ben": "1",
        "Dahl, Dee": "",
    }


def test_canvas_importer_port_refuses_what_canvas_refuses() -> None:
    # the port can fail: a header without SIS Login ID before Section, and a stray column
    with pytest.raises(InvalidHeaderRowError):
        read_canvas_csv("Student,ID,SIS User ID,Section,Mapping (7)\n", COURSE, {7: "Mapping"})
    stray = "Student,ID,SIS User ID,SIS Login ID,Section,Mapping (7),Notes,Final Score\n"
    imported = read_canvas_csv(stray + '"Ek, Ann",1,u1,ann,S1,2,ok,\n', COURSE, {7: "Mapping"})
    assert imported.assignments == [("Mapping", 7), ("Notes", None)]  # Notes: a new assignment
    semicolons = "\ufeffStudent;ID;SIS User ID;SIS Login ID;Section;Mapping (7)\nX;;;fia;;1,5\n"
    imported = read_canvas_csv(semicolons, COURSE, {7: "Mapping"})
    assert imported.grades == {"Falk, Fia": {"Mapping (7)": "1,5"}}
