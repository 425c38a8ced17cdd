"""`occugrid info BAG`: what a bag (or a CARMEN log) holds (topics, TF tree, scans, odometry)
and whether each lab can run on it, with which arguments; `--json` for scripts, `--preview PNG`
for a picture."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "info",
        help="what a bag holds and whether each lab can run on it",
        description=(
            "Describe a ROS1 or ROS2 bag as rosbag info / ros2 bag info do, plus what the labs "
            "need: topics with types, counts and rates, duration; the TF tree (each frame's "
            "parent, static or dynamic, its topic, first and last stamps) and its conflicts; "
            "each LaserScan topic's geometry and no-returns; each odometry topic's path; and "
            "for each lab whether it can run on the bag and the command that would. A CARMEN "
            "log is described as the bag `occugrid import carmen` would write of it, with its "
            "lines by kind and the import command."
        ),
    )
    parser.add_argument(
        "bag", type=Path, help="a ROS1 .bag, a ROS2 bag folder or .mcap file, or a CARMEN log"
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument(
        "--preview",
        type=Path,
        default=None,
        metavar="PNG",
        help=(
            "also draw the scan endpoints placed through TF in the fixed frame (else at the "
            "odometry poses), with the sensor's path: shows whether frames and angles are right"
        ),
    )
    parser.set_defaults(func=info_command)


def info_command(args: argparse.Namespace) -> int:
    from occugrid.baginfo import describe, preview_points, text_lines  # noqa: PLC0415
    from occugrid.render import save_png, scatter_figure  # noqa: PLC0415

    info = describe(args.bag)
    if args.json:
        print(json.dumps(info.to_dict(), indent=2))
    else:
        for line in text_lines(info):
            print(line)
    if args.preview is not None:
        points, path, title = preview_points(args.bag, info)
        save_png(scatter_figure(points, path, title), args.preview)
        if not args.json:
            print(f"wrote {args.preview}")
    return 0
