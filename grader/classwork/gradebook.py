"""The class's grades as a file an LMS imports as it is: Canvas's gradebook CSV, Moodle's grade
import (the format of Moodle's own export), or a plain CSV, from the results.json files
`grade-all` wrote.

The formats are the LMSs' own (../shared/facts/gradebook.md): Canvas's header is exactly
`Student,ID,SIS User ID,SIS Login ID,Section` and one column `Title (id)`, with a
`Points Possible` row, and no other column, since Canvas turns any unknown one into a new
assignment. A roster student without a submission gets a row with no score; a submission that
was not gradable (the machine's fault, not the student's) gets no score either, never a zero.
It reads results.json files only and never writes into the graded folders.
"""

from __future__ import annotations

import csv
import io
import json
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grader.classwork.roster import Match, RosterError
from occugrid.errors import OccugridError

FORMATS = ("canvas", "moodle", "csv")
CANVAS_INFO = ("Student", "ID", "SIS User ID", "SIS Login ID", "Section")
# Canvas's importer reads an assignment column as `Title (id)` (lib/gradebook_importer.rb)
CANVAS_ASSIGNMENT = re.compile(r"\A(.*)\s\((\d+)\)\Z")
MOODLE_INFO = ("First name", "Last name", "ID number", "Institution", "Department", "Email address")
MOODLE_DOWNLOADED = "Last downloaded from this course"
TITLES = {"kth": "DD2410 Mapping", "berkeley": "Berkeley lab 6"}


class GradebookError(OccugridError):
    """A gradebook cannot be written from the folder as asked."""


@dataclass(frozen=True)
class Entry:
    """One student's line of the gradebook: `score` is None when there is none to give."""

    student: str
    status: str  # graded, not_gradable, or missing (on the roster, nothing handed in)
    score: float | None
    verdict: dict[str, str]  # kth: {"grade": "C"}; berkeley: {"checkpoint_1": "yes", ...}
    reason: str = ""


def graded_folders(out: Path) -> dict[str, dict[str, Any]]:
    """Each student's results.json in grade-all's folder `out`, by the student's folder name."""
    if not out.is_dir():
        msg = f"{out}: not a folder; give the --out folder of `occugrid grade-all`"
        raise GradebookError(msg)
    found = {}
    for path in sorted(out.glob("*/results.json")):
        try:
            found[path.parent.name] = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            msg = f"{path}: not readable JSON ({exc}); grade that student again with grade-all"
            raise GradebookError(msg) from exc
    if not found:
        msg = f"{out}: no <student>/results.json in it; grade the class with `occugrid grade-all`"
        raise GradebookError(msg)
    return found


def class_lab(results: dict[str, dict[str, Any]], out: Path) -> str:
    """The lab the class was graded in, as its results.json files say."""
    labs = {r.get("extra_data", {}).get("lab", "kth") for r in results.values()}
    if len(labs) != 1:
        msg = f"{out}: results of several labs ({', '.join(sorted(labs))}); export one lab a time"
        raise GradebookError(msg)
    return labs.pop()


def points_possible(results: dict[str, dict[str, Any]]) -> float:
    """The assignment's points: what a graded submission's tests are worth together."""
    return max(
        (sum(float(t.get("max_score", 0.0)) for t in r.get("tests", [])) for r in results.values()),
        default=0.0,
    )


def entry(lab: str, student: str, results: dict[str, Any] | None) -> Entry:
    """A student's gradebook line from their results.json (None: handed nothing in)."""
    if results is None:
        return Entry(student, "missing", None, {}, "no submission")
    extra = results.get("extra_data", {})
    status = extra.get("status", "graded")
    if status != "graded":
        return Entry(student, status, None, {}, str(extra.get("status_reason", "")))
    if lab == "kth":
        verdict = {"grade": str(extra.get("grade", "F"))}
    else:
        checkpoints = extra.get("checkpoints", {})
        verdict = {f"checkpoint_{k}": "yes" if checkpoints.get(k) else "no" for k in ("1", "2")}
    return Entry(student, status, float(results.get("score", 0.0)), verdict)


def entries(lab: str, results: dict[str, dict[str, Any]], matched: Match | None) -> list[Entry]:
    """The gradebook's lines: the roster's students in its order, else every graded folder."""
    names = list(matched.roster.rows) if matched is not None else list(results)
    return [entry(lab, name, results.get(name)) for name in names]


def _points(value: float | None) -> str:
    return "" if value is None else f"{value:g}"


def _csv_text(rows: list[list[str]]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(rows)
    return buffer.getvalue()


def canvas_assignment(assignment: str | None, matched: Match | None) -> str:
    """The assignment column, checked as Canvas's importer reads it, and against a Canvas
    gradebook given as the roster (a column it lacks would become a new assignment)."""
    if assignment is None or not CANVAS_ASSIGNMENT.match(assignment):
        msg = (
            f"--assignment {assignment!r}: give the assignment as Canvas names its gradebook "
            'column, "Title (id)", e.g. "Mapping (12345)" (the id ends the assignment\'s URL)'
        )
        raise GradebookError(msg)
    if matched is not None:
        columns = matched.roster.columns
        theirs = [c for c in columns if CANVAS_ASSIGNMENT.match(c)]
        if columns[:1] == ["Student"] and theirs and assignment not in theirs:
            msg = (
                f"--assignment {assignment!r}: not a column of the Canvas gradebook "
                f"{matched.roster.path} (its assignments: {', '.join(theirs)}); Canvas would "
                "make it a new assignment"
            )
            raise RosterError(msg)
    return assignment


def canvas_csv(lines: list[Entry], matched: Match | None, assignment: str, top: float) -> str:
    """Canvas's gradebook CSV: the five info columns, the assignment, Points Possible."""
    rows = [[*CANVAS_INFO, assignment], ["    Points Possible", "", "", "", "", _points(top)]]
    for line in lines:
        cells = matched.roster.rows[line.student] if matched is not None else {}
        info = [cells.get(c, "") for c in CANVAS_INFO]
        if not any(info[1:4]):  # no Canvas id of any kind: Canvas matches the SIS Login ID
            info = [info[0] or line.student, "", "", line.student, info[4]]
        rows.append([*info, _points(line.score)])
    return _csv_text(rows)


def moodle_csv(lines: list[Entry], matched: Match | None, item: str) -> str:
    """Moodle's grade export format: the user's fields, one grade item, the export's date."""
    today = time.strftime("%Y-%m-%d %H:%M")  # read by no importer: a date without commas
    rows = [[*MOODLE_INFO, item, MOODLE_DOWNLOADED]]
    for line in lines:
        if matched is not None:
            cells = matched.roster.rows[line.student]
            # Moodle's export called the last name "Surname" before 3.11
            cells = {"Last name": cells.get("Surname", ""), **cells}
            info = [cells.get(c, "") for c in MOODLE_INFO]
        else:
            info = ["", "", line.student, "", "", ""]
        rows.append([*info, _points(line.score), today])
    return _csv_text(rows)


def plain_csv(lab: str, lines: list[Entry], top: float) -> str:
    """One row per student: status, verdict, score, points possible, why there is no score."""
    verdicts = ["grade"] if lab == "kth" else ["checkpoint_1", "checkpoint_2"]
    rows = [["student", "status", *verdicts, "score", "max_score", "reason"]]
    for line in lines:
        verdict = [line.verdict.get(v, "") for v in verdicts]
        rows.append(
            [line.student, line.status, *verdict, _points(line.score), _points(top), line.reason]
        )
    return _csv_text(rows)


def write_gradebook_file(
    kind: str, out: Path, target: Path, matched: Match | None, assignment: str | None
) -> tuple[Path, list[Entry]]:
    """Write `kind`'s gradebook of grade-all's folder `out` to `target` (atomically)."""
    results = graded_folders(out)
    lab = class_lab(results, out)
    top = points_possible(results)
    lines = entries(lab, results, matched)
    if kind == "canvas":
        text = canvas_csv(lines, matched, canvas_assignment(assignment, matched), top)
    elif kind == "moodle":
        text = moodle_csv(lines, matched, assignment or f"Assignment: {TITLES[lab]} (Real)")
    else:
        text = plain_csv(lab, lines, top)
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{target.name}.partial")
    partial.write_text(text, encoding="utf-8")
    partial.replace(target)
    return target, lines
