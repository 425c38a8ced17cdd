"""`occugrid grade`: grade one submission in the sandbox against the reference (instructors)."""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path
from typing import TYPE_CHECKING

from occugrid import paths
from occugrid.errors import OccugridError

if TYPE_CHECKING:
    from grader.sandbox import Limits

HIDDEN_ENV = "OCCUGRID_HIDDEN_BAGS"


def add_kth_grading_arguments(parser: argparse.ArgumentParser) -> None:
    """The options `grade kth` and `grade-all kth` share."""
    parser.add_argument(
        "--bags",
        type=Path,
        action="append",
        default=None,
        help="a bag or a folder of *.bag to grade on (repeatable; default: the kit's public "
        "bags/kth plus the hidden bags of --hidden)",
    )
    parser.add_argument(
        "--hidden",
        type=Path,
        default=None,
        help=f"a folder of hidden bags (made by `occugrid sim kth --hidden`); their tests stay "
        f"hidden until grades are published (default: ${HIDDEN_ENV} if set)",
    )
    parser.add_argument(
        "--reference", type=Path, default=None, help="reference mapping.py (default: the kit's)"
    )
    parser.add_argument(
        "--tolerance",
        type=int,
        default=0,
        help="differing pixels allowed per map (default 0, as the course graded)",
    )
    parser.add_argument(
        "--cache",
        type=Path,
        default=None,
        help="folder to keep the reference's runs in between gradings (default: a temporary one)",
    )
    parser.add_argument(
        "--wall-seconds", type=float, default=None, help="wall-clock limit of one run per bag"
    )
    parser.add_argument(
        "--cpu-seconds", type=float, default=None, help="CPU limit of one run per bag"
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "grade",
        help="grade one submission against the reference, in a sandbox",
        description=(
            "Grade one submission: replay every bag through it and through the reference, each "
            "in its own sandboxed process, compare pixel by pixel, and write DIR/results.json "
            "(Gradescope's schema; the grade in extra_data.grade) and DIR/report.html (diff "
            "images and hints). Exit status 0 whatever the grade."
        ),
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    kth = labs.add_parser(
        "kth",
        help="DD2410 Mapping: grade E, C or F",
        description=(
            "Grade a DD2410 mapping.py (or a folder holding it). E: the occupied cells are "
            "right on every bag. C: also the map with free space, every update and the "
            "inflated map. F otherwise."
        ),
    )
    kth.add_argument("submission", type=Path, help="the student's mapping.py or its folder")
    kth.add_argument("--out", type=Path, required=True, help="folder for results and report")
    add_kth_grading_arguments(kth)
    kth.set_defaults(func=grade_kth_command)


def kth_bags(args: argparse.Namespace) -> tuple[list[Path], frozenset[str]]:
    """The bags to grade on, and the names of the hidden ones."""
    bags: list[Path] = []
    for given in args.bags or [paths.bags_dir("kth")]:
        bags.extend(_bag_files(given))
    hidden_dir = args.hidden or (Path(os.environ[HIDDEN_ENV]) if HIDDEN_ENV in os.environ else None)
    hidden: list[Path] = _bag_files(hidden_dir) if hidden_dir else []
    names = [b.stem for b in bags + hidden]
    if len(set(names)) != len(names):
        msg = f"two bags share a name: {sorted(names)}; rename one"
        raise OccugridError(msg)
    return bags + hidden, frozenset(b.stem for b in hidden)


def _bag_files(path: Path) -> list[Path]:
    if path.is_dir():
        found = sorted(path.glob("*.bag"))
        if not found:
            msg = f"{path}: no .bag files"
            raise OccugridError(msg)
        return found
    if not path.exists():
        msg = f"{path}: no such bag or folder"
        raise OccugridError(msg)
    return [path]


def kth_limits(args: argparse.Namespace) -> Limits:
    """The default sandbox limits with the command line's changes."""
    from grader.sandbox import Limits  # noqa: PLC0415  # keeps --help fast

    changes = {}
    if args.wall_seconds is not None:
        changes["wall_seconds"] = args.wall_seconds
    if args.cpu_seconds is not None:
        changes["cpu_seconds"] = args.cpu_seconds
    return dataclasses.replace(Limits(), **changes)


def grade_kth_command(args: argparse.Namespace) -> int:
    from grader.kth import ReferenceRuns, grade_kth  # noqa: PLC0415
    from grader.report import write_kth_report  # noqa: PLC0415
    from grader.results import kth_results, summary, write_json_atomically  # noqa: PLC0415

    bags, hidden = kth_bags(args)
    limits = kth_limits(args)
    reference = args.reference or paths.reference_solution("kth")
    references = ReferenceRuns(reference, args.cache, limits)
    grade = grade_kth(
        args.submission, bags, references, tolerance=args.tolerance, hidden=hidden, limits=limits
    )
    args.out.mkdir(parents=True, exist_ok=True)
    report = write_kth_report(grade, args.out / "report.html")
    results = write_json_atomically(kth_results(grade), args.out / "results.json")
    print(summary(grade))
    print(f"wrote {results}")
    print(f"wrote {report}")
    return 0
