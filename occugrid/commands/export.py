"""`occugrid export canvas|moodle|csv DIR --out FILE`: grade-all's grades as an LMS gradebook.

Only parses the command line; the formats are `grader.classwork.gradebook`, the roster
`grader.classwork.roster`. Reads results.json files; never grades or runs anything.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from grader.classwork.roster import DEFAULT_KEY, Match, match, read_roster


def add_roster_arguments(parser: argparse.ArgumentParser) -> None:
    """--roster and --roster-key, as grade-all and export share them."""
    parser.add_argument(
        "--roster",
        type=Path,
        metavar="FILE",
        help=(
            "the class's roster as the LMS exports it (Canvas: its gradebook CSV; Moodle: its "
            "grade export; any CSV with a header row): each submission folder is matched to the "
            "row whose --roster-key column equals its name; students without a submission and "
            "submissions without a row are listed"
        ),
    )
    parser.add_argument(
        "--roster-key",
        default=DEFAULT_KEY,
        metavar="COLUMN",
        help=f"the roster's column holding the submission folders' names (default {DEFAULT_KEY!r})",
    )


def roster_match(args: argparse.Namespace, names: list[str]) -> Match | None:
    """The roster given with --roster matched to `names`, or None without one; raises one
    line for a roster that cannot be used, before any work."""
    if args.roster is None:
        return None
    return match(read_roster(args.roster, args.roster_key), names)


def check_roster(args: argparse.Namespace, names: list[str]) -> None:
    """Before any grading: a roster that cannot be used stops here with one line; who handed
    nothing in and which submissions the roster lacks are printed."""
    matched = roster_match(args, names)
    for line in matched.lines() if matched is not None else []:
        print(line)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export",
        help="write grade-all's grades as a gradebook the LMS imports (Canvas, Moodle, CSV)",
        description=(
            "Read every DIR/<student>/results.json that `occugrid grade-all` wrote and write "
            "FILE: `canvas` a gradebook CSV for Canvas's Grades > Import (its columns Student, "
            "ID, SIS User ID, SIS Login ID, Section, the assignment given as --assignment "
            '"Title (id)", and a Points Possible row); `moodle` the format of Moodle\'s grade '
            "export, for Grades > Import > CSV file (map ID number or Email address to the "
            "user); `csv` one row per student with status, verdict, score and points "
            "possible. A submission that was not gradable gets no score, never a zero. With "
            "--roster, every roster student has a row (no score when nothing was handed in) "
            "and the identity cells come from the roster."
        ),
    )
    parser.add_argument("format", choices=("canvas", "moodle", "csv"), help="the gradebook's kind")
    parser.add_argument("folder", type=Path, metavar="DIR", help="grade-all's --out folder")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE", help="the file to write")
    parser.add_argument(
        "--assignment",
        metavar="TITLE",
        help=(
            'canvas: the assignment\'s gradebook column, "Title (id)" (required; the id ends '
            "the assignment's URL); moodle: the grade item's column (default "
            '"Assignment: <lab> (Real)")'
        ),
    )
    add_roster_arguments(parser)
    parser.set_defaults(func=export_command)


def export_command(args: argparse.Namespace) -> int:
    from grader.classwork.gradebook import (  # noqa: PLC0415
        canvas_assignment,
        graded_folders,
        write_gradebook_file,
    )

    if args.format == "canvas":
        canvas_assignment(args.assignment, None)  # a bad title is said before anything is read
    matched = roster_match(args, list(graded_folders(args.folder)))
    path, lines = write_gradebook_file(args.format, args.folder, args.out, matched, args.assignment)
    if matched is not None:
        for line in matched.lines():
            print(line)
    unscored = [line for line in lines if line.status == "not_gradable"]
    if unscored:
        print(
            f"{len(unscored)} not gradable, left without a score (regrade them): "
            + ", ".join(line.student for line in unscored)
        )
    print(f"wrote {path} ({len(lines)} students)")
    return 0
