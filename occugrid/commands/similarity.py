"""`occugrid similarity`: which submissions of a class share their code (copydetect, as MOSS).

Reads the students' source text only; nothing is run. The logic is `grader.classwork.similarity`;
this module only parses the command line.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from grader.classwork.similarity import DEFAULT_THRESHOLD, find_similar, sources, write_reports
from grader.classwork.submissions import students
from occugrid.errors import OccugridError
from occugrid.extras import require_extra


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "similarity",
        help="find submissions of a class that share their code (copydetect, as MOSS)",
        description=(
            "Compare the code every student wrote (DD2410: mapping.py; Berkeley: "
            "occupancy_grid_2d.py) with every other student's, and with earlier submissions "
            "given with --against, by winnowing (the MOSS algorithm, from copydetect): names "
            "are normalized, so renamed variables and reordered functions still match, and the "
            "lab's template is left out. Writes DIR/similarity.csv (the pairs at or over the "
            "threshold, scored both ways: the fraction of a's own code found in b's, and of "
            "b's in a's) and DIR/similarity.html (those pairs side by side, the shared "
            "passages highlighted). Reads the code only; nothing is run."
        ),
    )
    parser.add_argument("lab", choices=("kth", "berkeley"), help="the lab")
    parser.add_argument("submissions", type=Path, help="folder with one entry per student")
    parser.add_argument("--out", type=Path, required=True, help="folder for the reports")
    parser.add_argument(
        "--against",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help=(
            "earlier terms' submissions or public solutions (a folder with one folder or .py "
            "file each), compared with every student; repeatable"
        ),
    )
    parser.add_argument(
        "--threshold",
        type=float,
        default=DEFAULT_THRESHOLD,
        help=(
            "flag a pair when, either way, this fraction of one's own code is found in the "
            f"other's (default {DEFAULT_THRESHOLD}; a renamed copy with its methods reordered "
            "scores 0.99 one way and 0.59-0.84 the other, the kit's independent solutions of a "
            "lab 0.14 and below)"
        ),
    )
    parser.set_defaults(func=similarity_command)


def similarity_command(args: argparse.Namespace) -> int:
    require_extra("copydetect", "occugrid similarity")
    if not 0.0 < args.threshold <= 1.0:
        msg = f"--threshold {args.threshold}: give a fraction above 0 and at most 1"
        raise OccugridError(msg)
    found, _ = sources(args.lab, students(args.submissions), earlier=False, strict=True)
    earlier = []
    names = [folder.name for folder in args.against]
    clashing = sorted({n for n in names if names.count(n) > 1})
    if clashing:  # pairs name an earlier submission by its folder: two would read the same
        msg = f"--against: several folders named {clashing[0]}; give each earlier term its own name"
        raise OccugridError(msg)
    for folder in args.against:
        if not folder.is_dir() or not any(_code_entries(folder)):
            msg = (
                f"--against {folder}: no code to compare with (expected a folder with one "
                "folder or .py file per earlier submission)"
            )
            raise OccugridError(msg)
        listed = {f"{folder.name}/{name}": path for name, path in students(folder).items()}
        earlier += sources(args.lab, listed, earlier=True, strict=True)[0]
    result = find_similar(args.lab, found, earlier, args.threshold)
    csv_path, page = write_reports(result, args.out)
    for name, why in result.skipped.items():
        print(f"left out {name}: {why}")
    print(
        f"{len(result.flagged)} of {len(result.pairs)} pairs at or over {args.threshold:.2f}: "
        f"wrote {csv_path} and {page}"
    )
    return 0


def _code_entries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*.py") if "__MACOSX" not in p.parts]
