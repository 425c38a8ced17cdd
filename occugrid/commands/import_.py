"""`occugrid import`: bring recordings of other formats in as bags (CARMEN logs: the classic
real-robot 2-D datasets). The bag appears whole or not at all."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from occugrid.errors import BagError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "import",
        help="turn a recording of another format into a bag (CARMEN logs)",
        description="Turn a recording of another format into a ROS 1 or ROS 2 bag.",
    )
    kinds = parser.add_subparsers(dest="kind", metavar="FORMAT", required=True)
    carmen = kinds.add_parser(
        "carmen",
        help="a CARMEN log (.clf, .log, optionally .gz or .bz2): Intel, Freiburg 079, MIT, ACES",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Turn a CARMEN log (FLASER/RLASER, ROBOTLASER1, ODOM, PARAM lines; .clf or .log,\n"
            "plain, gzip or bzip2) into a bag: /scan (FLASER, ROBOTLASER1) and /rear_scan\n"
            "(RLASER) as LaserScans in frames laser and rear_laser, the front scan 180 degrees\n"
            "from -90 degrees counter-clockwise; /odom and /tf (odom -> base_footprint) at each\n"
            "scan's stamp from the odometry pose on its own line (so a log with SLAM-corrected\n"
            "poses maps with them); the laser's offset from that pose on latched /tf_static\n"
            "(base_footprint -> base_link -> laser). Readings at the sensor's max-range code\n"
            "become +inf (no return); stamps that run backwards are repaired, the file order\n"
            "kept. Prints what it wrote and a summary: scans, duration, repaired stamps, path\n"
            "length."
        ),
        epilog=(
            "examples:\n"
            "  occugrid import carmen intel.clf.bz2 --out intel.bag\n"
            "  occugrid import carmen fr079.clf.bz2 --out fr079 --ros 2 --storage sqlite3\n"
        ),
    )
    carmen.add_argument("log", type=Path, help="the CARMEN log")
    carmen.add_argument(
        "--out",
        type=Path,
        required=True,
        help="the bag to write: a .bag file (ROS 1) or a folder (ROS 2); must not exist",
    )
    carmen.add_argument(
        "--ros", type=int, choices=(1, 2), default=1, help="ROS version of the bag (default 1)"
    )
    carmen.add_argument(
        "--storage",
        choices=("mcap", "sqlite3"),
        default=None,
        help="storage of a ROS 2 bag (default mcap; sqlite3 is Humble's default)",
    )
    carmen.add_argument(
        "--max-range",
        type=float,
        default=None,
        metavar="M",
        help="readings of M metres or more are no returns (default: the log's max-range code, "
        "its largest reading when 1%% of the scans read it: 81.83 on the Intel log)",
    )
    carmen.set_defaults(func=import_carmen_command)


def import_carmen_command(args: argparse.Namespace) -> int:
    from occugrid import bags, carmen  # noqa: PLC0415  # keeps --help fast
    from occugrid.replay import progress  # noqa: PLC0415

    out: Path = args.out
    if args.storage is not None and args.ros != 2:
        msg = f"--storage {args.storage} is for ROS 2 bags; add --ros 2"
        raise BagError(msg)
    if args.max_range is not None and not args.max_range > 0:
        msg = f"--max-range must be a positive distance in metres, got {args.max_range:g}"
        raise BagError(msg)
    if out.exists():
        msg = f"{out}: exists already; remove it or choose another output path"
        raise BagError(msg)
    fmt = "ros1" if args.ros == 1 else (args.storage or "mcap")
    log = carmen.read_log(args.log)
    conversion = carmen.convert(log, args.max_range)
    partial = out.with_name(f".{out.name}.partial")
    _remove(partial)
    records = conversion.records
    try:
        bags.write_bag(
            partial,
            progress(records, len(records), f"writing {out.name}", unit="msg"),
            fmt,
            latched=["/tf_static"],
            # a lidar driver offers its scans as SensorDataQoS (ROS 2 only: ROS 1 has no QoS)
            qos=dict.fromkeys(conversion.scans, bags.SENSOR_DATA_QOS),
        )
        partial.rename(out)
    finally:
        _remove(partial)
    for note in conversion.notes:
        print(f"note: {note}")
    for line in conversion.summary(args.log):
        print(line)
    print(f"wrote {out} ({'ROS 1' if fmt == 'ros1' else f'ROS 2, {fmt}'})")
    return 0


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
