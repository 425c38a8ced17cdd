"""`occugrid check`: a student's self-check on the public bags against the shipped correct maps.

It runs the solution in the grader's sandbox and grades it by the grader's criteria; it needs no
reference solution, so it works from a student bundle.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from occugrid import paths
from occugrid.commands.grade import kth_limits
from occugrid.errors import OccugridError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "check",
        help="check a solution on the public bags against the correct maps (students)",
        description=(
            "Run a solution on the kit's public bags, in the same sandbox the grader uses, and "
            "compare what it makes with the shipped correct maps by the grader's criteria. "
            "Prints a verdict per bag, the hints the grader would give, and the grade these "
            "bags would give; writes diff images and report.html. Needs no reference solution."
        ),
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    kth = labs.add_parser(
        "kth",
        help="DD2410 Mapping: E, C or F on the public bags",
        description=(
            "Check a DD2410 mapping.py on the public bags. Per bag: the occupied cells (E), "
            "the map with free space, every map update and the inflated map (C). Writes "
            "DIR/report.html and DIR/<bag>/: map.png and inflated_map.png (yours), "
            "occupied_diff.png, map_diff.png and inflated_diff.png (the correct map faded; "
            "magenta: occupied only in the correct map, blue: occupied only in yours, orange: "
            "any other difference). Exit status 0 whatever the grade."
        ),
    )
    kth.add_argument(
        "--solution",
        type=Path,
        default=None,
        help="your mapping.py or its folder (default: student_template/kth/mapping.py)",
    )
    kth.add_argument(
        "--out",
        type=Path,
        default=Path("check"),
        help="folder for the report and the images (default: ./check)",
    )
    kth.add_argument(
        "--bags",
        type=Path,
        action="append",
        default=None,
        help="a bag or a folder of *.bag to check on (repeatable; default: the kit's bags/kth)",
    )
    kth.add_argument(
        "--maps",
        type=Path,
        default=None,
        help="folder with the correct maps, one subfolder per bag (default: correct_maps/kth)",
    )
    kth.add_argument(
        "--tolerance",
        type=int,
        default=0,
        help="differing pixels allowed per map (default 0, as the course grades)",
    )
    kth.add_argument(
        "--wall-seconds", type=float, default=None, help="wall-clock limit of one run per bag"
    )
    kth.add_argument("--cpu-seconds", type=float, default=None, help="CPU limit of one run per bag")
    kth.set_defaults(func=check_kth_command)


def public_bags(given: list[Path]) -> list[Path]:
    """The bags named: files as they are, folders as their *.bag files (never hidden ones)."""
    bags: list[Path] = []
    for path in given:
        found = sorted(path.glob("*.bag")) if path.is_dir() else [path] if path.exists() else []
        if not found:
            msg = f"{path}: no such bag, or a folder without .bag files"
            raise OccugridError(msg)
        bags += found
    names = [b.stem for b in bags]
    if len(set(names)) != len(names):
        msg = f"two bags share a name: {sorted(names)}; rename one"
        raise OccugridError(msg)
    return bags


def check_kth_command(args: argparse.Namespace) -> int:
    from grader.check import check_kth, check_summary, write_check_files  # noqa: PLC0415

    solution = args.solution or paths.template_solution("kth")
    bags = public_bags(args.bags or [paths.bags_dir("kth")])
    maps = args.maps or paths.correct_maps_dir("kth")
    grade = check_kth(solution, bags, maps, tolerance=args.tolerance, limits=kth_limits(args))
    written = write_check_files(grade, args.out)
    print(check_summary(grade))
    print(f"wrote {written[0]} and the maps and diff images of each bag in {args.out}/<bag>/")
    return 0
