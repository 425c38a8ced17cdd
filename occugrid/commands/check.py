"""`occugrid check`: a student's self-check on the public bags against the shipped correct maps.

It runs the solution in the grader's sandbox and grades it by the grader's criteria; it needs no
reference solution, so it works from a student bundle.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from occugrid import paths
from occugrid.commands.grade import (
    add_berkeley_launch_argument,
    add_berkeley_ros_argument,
    add_export_argument,
    add_kth_map_arguments,
    add_startup_argument,
    add_update_check_argument,
    berkeley_bags,
    berkeley_form,
    kth_bag_files,
    kth_limits,
    kth_setup,
    unique_names,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "check",
        help="check a solution on the public bags against the correct maps (students)",
        description=(
            "Run a solution on the kit's public bags, in the same sandbox the grader uses, and "
            "compare what it makes with the shipped correct maps by the grader's criteria. "
            "Prints the verdicts (kth: E, C or F per bag; berkeley: every test of both "
            "checkpoints), the hints the grader would give, and the grade these bags would "
            "give; writes diff images and report.html. Needs no reference solution."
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
    _add_check_arguments(
        kth,
        solution="your mapping.py or its folder (default: student_template/kth/mapping.py)",
        bags="a bag or a folder of *.bag to check on (repeatable; default: the kit's bags/kth)",
        maps="folder with the correct maps, one subfolder per bag (default: correct_maps/kth)",
        run="one run per bag",
    )
    kth.add_argument(
        "--tolerance",
        type=int,
        default=0,
        help="differing pixels allowed per map (default 0, as the course grades)",
    )
    add_kth_map_arguments(kth)
    add_update_check_argument(kth)
    add_export_argument(kth)
    kth.set_defaults(func=check_kth_command)
    berkeley = labs.add_parser(
        "berkeley",
        aliases=["berkeley_ros2"],
        help="Berkeley lab 6: both checkpoints on the grader's scans and the public bags "
        "(berkeley_ros2: the lab's ROS 2 form)",
        description=(
            "Check a Berkeley lab 6 mapping package (or its occupancy_grid_2d.py) with the "
            "grader's own tests, each a run of your node in the sandbox with your package's "
            "own launch file (else the lab's demo.launch). Checkpoint 1: the attributes "
            "LoadParameters sets, with the launch defaults and with every arg overridden, and "
            "(advice, not counted) Initialize() returning False when a parameter is missing. "
            "Checkpoint 2: the grader's targeted scans voxel by voxel "
            "against correct_maps/berkeley/scenarios, random_downsample, and each public bag's "
            "map within tolerance of correct_maps/berkeley/BAG/map.npy. Writes DIR/report.html "
            "and DIR/<bag>/: map.png (yours) and map_diff.png (the correct map; light orange: "
            "yours within one update step of it, blue: more occupied by more, magenta: more "
            "free by more), and DIR/viewers/<run>.html per targeted scan and per bag: the replay "
            "viewer, your map scan by scan beside the correct one (open it in a browser; "
            "report.html links each at the scan where your map parts). Exit status 0 whatever "
            "the result. A ROS 2 package (rclpy; told "
            "from its code, --ros forces the form, berkeley_ros2 means ROS 2) runs with "
            "demo.launch.xml, on bags/berkeley_ros2 against correct_maps/berkeley_ros2, and "
            "checkpoint 1 also checks that it declares every parameter the launch passes."
        ),
    )
    _add_check_arguments(
        berkeley,
        solution="your mapping package folder or occupancy_grid_2d.py "
        "(default: student_template/berkeley/mapping)",
        bags="a bag or a folder of bags to check the map on (repeatable; default: the kit's "
        "bags/berkeley/*.bag)",
        maps="folder with the correct maps: one subfolder per bag and scenarios/ "
        "(default: correct_maps/berkeley)",
        run="each checkpoint's run",
    )
    add_berkeley_ros_argument(berkeley)
    add_berkeley_launch_argument(berkeley)
    add_export_argument(berkeley)
    # a self-check runs on public bags only: the grading commands' --hidden is never set
    berkeley.set_defaults(func=check_berkeley_command, hidden=None)


def _add_check_arguments(
    parser: argparse.ArgumentParser, *, solution: str, bags: str, maps: str, run: str
) -> None:
    """The options both labs' checks take, in each lab's words."""
    parser.add_argument("--solution", type=Path, default=None, help=solution)
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("check"),
        help="folder for the report and the images (default: ./check)",
    )
    parser.add_argument("--bags", type=Path, action="append", default=None, help=bags)
    parser.add_argument("--maps", type=Path, default=None, help=maps)
    parser.add_argument(
        "--wall-seconds", type=float, default=None, help=f"wall-clock limit of {run}"
    )
    parser.add_argument("--cpu-seconds", type=float, default=None, help=f"CPU limit of {run}")
    add_startup_argument(parser)


def check_kth_command(args: argparse.Namespace) -> int:
    from grader.kth.check import check_kth, check_summary, write_check_files  # noqa: PLC0415

    solution = args.solution or paths.template_solution("kth")
    # public bags only: never the grading commands' $OCCUGRID_HIDDEN_BAGS
    bags = unique_names(kth_bag_files(args.bags or [paths.bags_dir("kth")]))
    maps = args.maps or paths.correct_maps_dir("kth")
    grade = check_kth(
        solution,
        bags,
        maps,
        tolerance=args.tolerance,
        limits=kth_limits(args),
        setup=kth_setup(args),
        update_rule=args.update_check,
    )
    mcap = args.export == "mcap"
    written = write_check_files(grade, args.out, bags, kth_setup(args), mcap=mcap)
    print(check_summary(grade))
    print(f"wrote {written[0]} and the maps and diff images of each bag in {args.out}/<bag>/")
    _print_viewers(written)
    return 0


def check_berkeley_command(args: argparse.Namespace) -> int:
    from grader.berkeley.check import (  # noqa: PLC0415
        check_berkeley,
        check_summary,
        write_check_files,
    )
    from grader.berkeley.grade import LAB_NAME  # noqa: PLC0415

    ros = berkeley_form(args, args.solution)  # without --solution: the form's template
    solution = args.solution or paths.template_solution(LAB_NAME[ros])
    bags, _ = berkeley_bags(args, ros)
    maps = args.maps or paths.correct_maps_dir(LAB_NAME[ros])
    launch = args.launch if ros == 2 else None
    grade = check_berkeley(solution, bags, maps, limits=kth_limits(args), ros=ros, launch=launch)
    written = write_check_files(grade, args.out, mcap=args.export == "mcap")
    print(check_summary(grade))
    print(f"wrote {written[0]} and the map and diff image of each bag in {args.out}/<bag>/")
    _print_viewers(written)
    return 0


def _print_viewers(written: list[Path]) -> None:
    for viewer in (p for p in written if p.parent.name == "viewers"):
        print(
            f"wrote {viewer}: your map beside the correct one, scan by scan (open it in a browser)"
        )
