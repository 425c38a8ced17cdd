"""`occugrid gradescope`: build the autograder zip an instructor uploads to Gradescope.

The zip holds the reference solution and the hidden bags: it is for Gradescope, never for
students.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occugrid import paths
from occugrid.commands.grade import (
    HIDDEN_ENV,
    add_berkeley_launch_argument,
    add_berkeley_tolerance_arguments,
    add_kth_map_arguments,
    add_kth_tolerance_argument,
    add_roles_argument,
    berkeley_bags,
    berkeley_tolerances,
    grading_roles,
    kth_bags,
    kth_limits,
    kth_setup,
)
from occugrid.errors import OccugridError


@dataclass(frozen=True)
class LabCommand:
    """What differs between the labs' subcommands."""

    help: str
    grades: str  # how the lab grades, for the description
    bags_help: str
    hidden_help: str
    reference_help: str
    runs: str  # what one wall-clock limit bounds
    make_hidden: str  # how to make hidden bags
    add_settings: Callable[[argparse.ArgumentParser], None]
    bags: Callable[[argparse.Namespace], tuple[list[Path], frozenset[str]]]
    settings: Callable[[argparse.Namespace], dict[str, float | str]]


def _add_kth_settings(parser: argparse.ArgumentParser) -> None:
    add_kth_tolerance_argument(parser)
    add_kth_map_arguments(parser)


def _kth_settings(args: argparse.Namespace) -> dict[str, float | str]:
    # the map of one's own and its topics, as JSON: the container's grading and the reference's
    # runs cached in the zip get the same KthSetup
    return {
        "tolerance": args.tolerance,
        "update_check": args.update_check,
        "setup": kth_setup(args).to_json(),
    }


def _berkeley_settings(args: argparse.Namespace) -> dict[str, float | str]:
    tolerance, sign = berkeley_tolerances(args)
    return {"tolerance": tolerance, "sign_tolerance": sign}


def _add_berkeley_settings(parser: argparse.ArgumentParser) -> None:
    add_berkeley_tolerance_arguments(parser)
    add_berkeley_launch_argument(parser)


LABS = {
    "kth": LabCommand(
        help="DD2410 Mapping: grades E, C or F",
        grades="the DD2410 autograder: graded on the public bags (or --bags) and the hidden "
        "bags of --hidden, as `occugrid grade kth` grades",
        bags_help="a bag or a folder of *.bag to grade on (repeatable; default: the kit's public "
        "bags/kth)",
        hidden_help=f"a folder of hidden bags to grade on as well; their tests show once grades "
        f"are published (default: ${HIDDEN_ENV} if set)",
        reference_help="reference mapping.py (default: the kit's)",
        runs="one run per bag",
        make_hidden="occugrid sim kth --hidden N --out DIR",
        add_settings=_add_kth_settings,
        bags=kth_bags,
        settings=_kth_settings,
    ),
    "berkeley": LabCommand(
        help="Berkeley lab 6: checkpoints 1 (parameters) and 2 (the map)",
        grades="the Berkeley lab 6 autograder: checkpoint 1 (the parameters) and checkpoint 2 "
        "(targeted scans, random_downsample, the map on the public bags, or --bags, and the "
        "hidden bags of --hidden), as `occugrid grade berkeley` grades",
        bags_help="a bag (.bag file or ROS2 bag folder) or a folder of them to grade the map on "
        "(repeatable; default: the kit's public bags/berkeley/*.bag, not the ROS2 copy of "
        "lab_room.bag)",
        hidden_help="a folder of hidden bags (made by `occugrid sim berkeley --seed S`) to grade "
        "on as well; their tests show once grades are published",
        reference_help="the reference mapping package or occupancy_grid_2d.py (default: the kit's)",
        runs="each checkpoint's run",
        make_hidden="occugrid sim berkeley --seed S --out DIR/hidden_1.bag",
        add_settings=_add_berkeley_settings,
        bags=berkeley_bags,
        settings=_berkeley_settings,
    ),
    "berkeley_ros2": LabCommand(
        help="Berkeley lab 6 in its ROS 2 form (rclpy, demo.launch.xml): checkpoints 1 and 2",
        grades="the Berkeley lab 6 autograder for the ROS 2 form: checkpoint 1 (the "
        "parameters, each declared under the launch's name) and checkpoint 2 (targeted scans, "
        "random_downsample, the map on the public rosbag2 bags, or --bags, and the hidden bags "
        "of --hidden) against reference_solution/berkeley_ros2/mapping, as `occugrid grade "
        "berkeley_ros2` grades",
        bags_help="a bag (ROS2 bag folder or .bag file) or a folder of them to grade the map on "
        "(repeatable; default: the kit's public bags/berkeley_ros2)",
        hidden_help="a folder of hidden bags (made by `occugrid sim berkeley --ros 2 --seed S`) "
        "to grade on as well; their tests show once grades are published",
        reference_help="the ROS 2 reference mapping package (default: the kit's)",
        runs="each checkpoint's run",
        make_hidden="occugrid sim berkeley --ros 2 --seed S --out DIR/hidden_1",
        add_settings=_add_berkeley_settings,
        bags=lambda args: berkeley_bags(args, 2),
        settings=_berkeley_settings,
    ),
}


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
    for lab, command in LABS.items():
        sub = labs.add_parser(
            lab,
            help=command.help,
            description=(
                f"Build {command.grades}; the reference's runs are made now and shipped in the "
                "zip. Prints the timeout to set on Gradescope."
            ),
        )
        add_autograder_arguments(sub, command)
        sub.set_defaults(func=gradescope_command)


def add_autograder_arguments(
    parser: argparse.ArgumentParser,
    command: LabCommand,
    out_help: str = "the zip to write (autograder.zip)",
) -> None:
    """The options of both labs' subcommands, with each lab's help and settings."""
    parser.add_argument("--out", type=Path, required=True, help=out_help)
    parser.add_argument("--bags", type=Path, action="append", default=None, help=command.bags_help)
    parser.add_argument("--hidden", type=Path, default=None, help=command.hidden_help)
    parser.add_argument(
        "--only-hidden",
        action="store_true",
        help="grade on the hidden bags alone, not on the public ones",
    )
    parser.add_argument("--reference", type=Path, default=None, help=command.reference_help)
    command.add_settings(parser)
    add_roles_argument(parser)
    parser.add_argument(
        "--wall-seconds", type=float, default=None, help=f"wall-clock limit of {command.runs}"
    )
    parser.add_argument(
        "--cpu-seconds", type=float, default=None, help=f"CPU limit of {command.runs}"
    )


def autograder_inputs(args: argparse.Namespace) -> dict[str, Any]:
    """build_autograder's keyword arguments from the command line (gradescope and prairielearn
    build the same staged source)."""
    from grader.berkeley.grade import bag_name  # noqa: PLC0415  # keeps --help fast

    command = LABS[args.lab]
    reference = args.reference or paths.reference_solution(args.lab)
    bags, hidden = command.bags(args)
    if args.only_hidden:
        if not hidden:
            msg = "--only-hidden needs hidden bags: give --hidden DIR"
            raise OccugridError(msg)
        bags = [bag for bag in bags if bag_name(bag) in hidden]
    if not hidden:
        print(
            "note: no hidden bags (--hidden DIR): a submission made to fit the public bags "
            f"would pass; make some with `{command.make_hidden}`"
        )
    print(f"running the reference on {len(bags)} bag(s) for the cache ...")
    return {
        "kit": paths.kit_root(),
        "bags": bags,
        "hidden": hidden,
        "reference": reference,
        "settings": command.settings(args),
        "limits": kth_limits(args),
        "roles": grading_roles(args),
        **({"launch": args.launch} if getattr(args, "launch", None) is not None else {}),
    }


def gradescope_command(args: argparse.Namespace) -> int:
    from grader.gradescope.build import build_autograder  # noqa: PLC0415  # keeps --help fast

    command = LABS[args.lab]
    built = build_autograder(args.out, args.lab, **autograder_inputs(args))
    size = built.path.stat().st_size
    print(f"wrote {built.path} ({built.files} files, {size / 1e6:.1f} MB)")
    print(f"  public bags: {', '.join(built.bags) or 'none'}")
    print(f"  hidden bags: {', '.join(built.hidden) or 'none'}")
    minutes = -(-built.time_budget_seconds // 60)
    print(
        f"Upload it as the assignment's autograder; set its timeout to at least {minutes} "
        f"minutes (every sandboxed run at its wall-clock limit: {command.runs})."
    )
    return 0
