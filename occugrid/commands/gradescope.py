"""`occugrid gradescope`: build the autograder zip an instructor uploads to Gradescope.

The zip holds the reference solution and the hidden bags: it is for Gradescope, never for
students.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from occugrid import paths
from occugrid.commands.grade import HIDDEN_ENV, kth_bags, kth_limits
from occugrid.errors import OccugridError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "gradescope",
        help="build the Gradescope autograder zip (instructors)",
        description=(
            "Write the zip to upload as a Gradescope programming assignment's autograder: "
            "setup.sh (installs bubblewrap and the kit on Gradescope's Ubuntu image) and "
            "run_autograder (grades /autograder/submission into "
            "/autograder/results/results.json, the student's code in the kit's sandbox as an "
            "unprivileged uid, and writes a results.json with score 0 and the reason when "
            "anything fails) at its root, with the kit, the reference solution, the bags and "
            "the reference's runs on them under /autograder/source. Gradescope grades each "
            "submission in its own container."
        ),
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    kth = labs.add_parser(
        "kth",
        help="DD2410 Mapping: grades E, C or F",
        description=(
            "Build the DD2410 autograder: graded on the public bags (or --bags) and the hidden "
            "bags of --hidden, as `occugrid grade kth` grades; the reference's runs are made "
            "now and shipped in the zip. Prints the timeout to set on Gradescope."
        ),
    )
    kth.add_argument("--out", type=Path, required=True, help="the zip to write (autograder.zip)")
    kth.add_argument(
        "--bags",
        type=Path,
        action="append",
        default=None,
        help="a bag or a folder of *.bag to grade on (repeatable; default: the kit's public "
        "bags/kth)",
    )
    kth.add_argument(
        "--hidden",
        type=Path,
        default=None,
        help=f"a folder of hidden bags to grade on as well; their tests show once grades are "
        f"published (default: ${HIDDEN_ENV} if set)",
    )
    kth.add_argument(
        "--only-hidden",
        action="store_true",
        help="grade on the hidden bags alone, not on the public ones",
    )
    kth.add_argument(
        "--reference", type=Path, default=None, help="reference mapping.py (default: the kit's)"
    )
    kth.add_argument(
        "--tolerance",
        type=int,
        default=0,
        help="differing pixels allowed per map (default 0, as the course graded)",
    )
    kth.add_argument(
        "--wall-seconds", type=float, default=None, help="wall-clock limit of one run per bag"
    )
    kth.add_argument("--cpu-seconds", type=float, default=None, help="CPU limit of one run per bag")
    kth.set_defaults(func=gradescope_kth_command)


def gradescope_kth_command(args: argparse.Namespace) -> int:
    reference = args.reference or paths.reference_solution("kth")
    from grader.gradescope.build import build_autograder  # noqa: PLC0415  # keeps --help fast

    bags, hidden = kth_bags(args)
    if args.only_hidden:
        if not hidden:
            msg = "--only-hidden needs hidden bags: give --hidden DIR"
            raise OccugridError(msg)
        bags = [bag for bag in bags if bag.stem in hidden]
    if not hidden:
        print(
            "note: no hidden bags (--hidden DIR): a submission made to fit the public bags "
            "would pass; make some with `occugrid sim kth --hidden N --out DIR`"
        )
    print(f"running the reference on {len(bags)} bag(s) for the zip's cache ...")
    built = build_autograder(
        args.out,
        kit=paths.kit_root(),
        bags=bags,
        hidden=hidden,
        reference=reference,
        tolerance=args.tolerance,
        limits=kth_limits(args),
    )
    size = built.path.stat().st_size
    print(f"wrote {built.path} ({built.files} files, {size / 1e6:.1f} MB)")
    print(f"  public bags: {', '.join(built.bags) or 'none'}")
    print(f"  hidden bags: {', '.join(built.hidden) or 'none'}")
    minutes = -(-built.time_budget_seconds // 60)
    print(
        f"Upload it as the assignment's autograder; set its timeout to at least {minutes} "
        "minutes (every bag's run at its wall-clock limit)."
    )
    return 0
