"""Canvas's gradebook importer, the part that reads a CSV file, ported line by line to Python
for the tests: instructure/canvas-lms lib/gradebook_importer.rb (commit 01c4c24), whose rules are
summed up in ../shared/facts/gradebook.md. No Canvas instance can be reached from this machine,
so the kit's Canvas files are read here as that code reads them: which header it accepts, which
columns it takes as assignments (and which it would create as new ones), the Points Possible
row, and how each row is matched to a student of the course.

What is left out is what needs the course's database beyond its students and assignments
(grading periods, custom columns, override scores, visibility, muted rows). It must never be
used by the kit itself: it is a reader for tests, not a second writer."""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass, field

RESERVED = ("Student", "LastName", "FirstName", "ID", "SIS User ID", "SIS Login ID", "Section")
NON_ASSIGNMENT = re.compile(
    "Current Score|Current Points|Current Grade|Final Score|Final Points|Final Grade"
    "|Override Score|Override Grade"
)
TITLE_AND_ID = re.compile(r"\A(.*)\s\((\d+)\)\Z", re.DOTALL)  # Assignment.title_and_id


class InvalidHeaderRowError(Exception):
    """What Canvas reports as "Invalid header row" (the import fails as a whole)."""


@dataclass(frozen=True)
class Student:
    id: int
    name: str
    sis_user_id: str = ""
    sis_login_id: str = ""


@dataclass
class Imported:
    assignments: list[tuple[str, int | None]]  # (title, id): id None = a new assignment
    points_possible: dict[str, str] = field(default_factory=dict)  # by column header
    grades: dict[str, dict[str, str]] = field(default_factory=dict)  # student -> header -> cell
    unmatched_rows: list[str] = field(default_factory=list)  # names Canvas finds no student for


def _delimiter(text: str) -> str:
    """identify_delimiter: `;` only when it splits the first lines into more, equal fields."""
    counts = {}
    for separator in (";", ","):
        sizes = {len(row) for row in csv.reader(text.splitlines()[:3], delimiter=separator)}
        counts[separator] = sizes.pop() if len(sizes) == 1 else 0
    return ";" if counts[";"] > counts[","] else ","


def _student_columns(header: list[str]) -> tuple[int, int | None, int | None]:
    """update_column_count: how many info columns lead, and where SIS User/Login ID are."""
    if not (len(header) > 3 and "Student" in header[0] and "ID" in header[1]):
        raise InvalidHeaderRowError(header[:3])
    columns, sis_user, sis_login = 3, None, None
    if re.search(r"SIS\s+Login\s+ID", header[2]):
        sis_login, columns = 2, columns + 1
    elif re.search(r"SIS\s+User\s+ID", header[2]) and re.search(r"SIS\s+Login\s+ID", header[3]):
        sis_user, sis_login = 2, 3
        after = header[4] if len(header) > 4 else ""
        columns += 2 + (1 if re.search(r"Integration\s+ID", after) else 0)
    if not re.search("Section", header[columns - 1]):
        raise InvalidHeaderRowError(header[:columns])
    return columns, sis_user, sis_login


def read_canvas_csv(text: str, students: list[Student], assignments: dict[int, str]) -> Imported:
    """The file as Canvas's importer takes it into a course of `students` and `assignments`
    (id -> title). Raises InvalidHeaderRowError where Canvas would fail the import."""
    text = text.removeprefix("\ufeff")
    rows = [
        row
        for row in csv.reader(io.StringIO(text), delimiter=_delimiter(text))
        if not re.fullmatch(r"[;, ]*", ",".join(row))  # skip_lines: /^[;, ]+$/
    ]
    header = rows[0]
    columns, sis_user, sis_login = _student_columns(header)
    by_title = {title: number for number, title in assignments.items()}
    taken = [h for h in header[columns:] if not NON_ASSIGNMENT.search(h)]
    found: list[tuple[str, int | None]] = []
    for name in taken:
        match = TITLE_AND_ID.match(name)
        number = int(match.group(2)) if match else None
        if number in assignments:
            found.append((assignments[number], number))
        elif name in by_title:  # backward compat: the exact title
            found.append((name, by_title[name]))
        else:  # Assignment.new: the import would create it
            found.append((match.group(1) if match else name, None))
    result = Imported(found)
    index = {name: header.index(name) for name in taken}
    for row in rows[1:]:
        if row and "Points Possible" in row[0]:
            result.points_possible = {n: row[i] for n, i in index.items() if i < len(row)}
            continue
        student = _match(row, students, sis_user, sis_login)
        if student is None:
            result.unmatched_rows.append(row[0])
            continue
        cells = {n: (row[i].strip() if i < len(row) else "") for n, i in index.items()}
        result.grades[student.name] = cells
    return result


def _match(
    row: list[str], students: list[Student], sis_user: int | None, sis_login: int | None
) -> Student | None:
    """process_student: by Canvas id, then SIS User ID, then SIS Login ID, then the name."""
    if row[1].strip().isdigit():
        for student in students:
            if student.id == int(row[1]):
                return student
    for column, key in ((sis_user, "sis_user_id"), (sis_login, "sis_login_id")):
        if column is not None and row[column]:
            for student in students:
                if getattr(student, key) == row[column]:
                    return student
    return next((s for s in students if s.name == row[0]), None)
