"""The class's roster: the LMS's own export (Canvas's gradebook CSV, Moodle's grade export, any
CSV with a header row), matched to the submission folders by one of its columns.

A submission folder's name must equal the roster key column (`--roster-key`, Canvas's
`SIS Login ID` by default) of exactly one row. Everything wrong with a roster (no such file or
column, a blank or repeated key, no folder matching any row) is found here, before any grading,
and raised as one line that says how to fix it. It reads the roster; it never writes it.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

from occugrid.errors import OccugridError

DEFAULT_KEY = "SIS Login ID"
# Canvas's gradebook export has this second row (its first cell, with leading spaces); so may a
# roster that is a Canvas export: it is not a student
POINTS_POSSIBLE = "Points Possible"


class RosterError(OccugridError):
    """A roster cannot be read or does not name the class's submissions."""


@dataclass(frozen=True)
class Roster:
    """A roster's rows in its order, keyed by the column submissions are named by."""

    path: Path
    key: str
    columns: list[str]
    rows: dict[str, dict[str, str]]  # key -> the row's cells by column


@dataclass(frozen=True)
class Match:
    """Which roster students handed something in and which submissions the roster lacks."""

    roster: Roster
    submitted: list[str] = field(default_factory=list)  # roster keys with a submission
    missing: list[str] = field(default_factory=list)  # roster keys without one
    unlisted: list[str] = field(default_factory=list)  # submissions without a roster row

    def lines(self) -> list[str]:
        """What an instructor must hear about the match, one line each."""
        said = []
        if self.missing:
            said.append(
                f"{len(self.missing)} students of {self.roster.path.name} handed nothing in: "
                + ", ".join(self.missing)
            )
        if self.unlisted:
            said.append(
                f"{len(self.unlisted)} submissions match no {self.roster.key!r} of "
                f"{self.roster.path.name}: " + ", ".join(self.unlisted)
            )
        return said


def _dialect(sample: str) -> type[csv.Dialect] | csv.Dialect:
    try:
        return csv.Sniffer().sniff(sample, delimiters=",;\t")
    except csv.Error:  # one column, or too little text to tell: Canvas and Moodle write commas
        return csv.excel


def read_roster(path: Path, key: str = DEFAULT_KEY) -> Roster:
    """The roster at `path` keyed by its column `key`; raises RosterError with what to fix."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        msg = f"--roster {path}: no such file; give the roster your LMS exported (a CSV file)"
        raise RosterError(msg) from None
    except UnicodeDecodeError:
        msg = f"--roster {path}: not UTF-8 text; export the roster again as CSV (UTF-8)"
        raise RosterError(msg) from None
    table = list(csv.reader(text.splitlines(), _dialect(text[:4096])))
    if not table or not any(table[0]):
        msg = f"--roster {path}: empty; give the roster your LMS exported, its header row first"
        raise RosterError(msg)
    columns = [c.strip() for c in table[0]]
    if key not in columns:
        msg = (
            f"--roster {path}: no column {key!r} (its columns: {', '.join(columns)}); give the "
            "column that holds the submission folders' names with --roster-key"
        )
        raise RosterError(msg)
    rows: dict[str, dict[str, str]] = {}
    where: dict[str, int] = {}
    for number, cells in enumerate(table[1:], start=2):
        if not any(c.strip() for c in cells) or cells[0].strip().startswith(POINTS_POSSIBLE):
            continue
        row = dict(zip(columns, (c.strip() for c in cells), strict=False))
        name = row.get(key, "")
        if not name:
            msg = f"--roster {path}: row {number} has no {key!r}; fill it in or remove the row"
            raise RosterError(msg)
        if name in rows:
            msg = (
                f"--roster {path}: {name!r} is in rows {where[name]} and {number}; a "
                f"{key!r} must name one student: remove one row or choose another --roster-key"
            )
            raise RosterError(msg)
        rows[name] = row
        where[name] = number
    if not rows:
        msg = f"--roster {path}: no students under its header row"
        raise RosterError(msg)
    return Roster(path, key, columns, rows)


def match(roster: Roster, submissions: list[str]) -> Match:
    """The roster against the submissions' names; raises RosterError when none matches."""
    names = set(submissions)
    submitted = [k for k in roster.rows if k in names]
    if not submitted:
        example = next(iter(roster.rows))
        msg = (
            f"--roster {roster.path}: no submission folder is named as a {roster.key!r} of it "
            f"(it has {example!r}, the folders {sorted(names)[0]!r}); give the column that holds "
            "the folders' names with --roster-key"
        )
        raise RosterError(msg)
    missing = [k for k in roster.rows if k not in names]
    unlisted = sorted(names - set(roster.rows))
    return Match(roster, submitted, missing, unlisted)
