"""`occugrid sim`: record the kit's own bags from simulated worlds (DD2410 stages and random
worlds; the Berkeley lab room)."""

from __future__ import annotations

import argparse
import secrets
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from occugrid.commands.grade import add_kth_map_arguments, kth_setup
from occugrid.errors import SimError

if TYPE_CHECKING:
    from occugrid.assignments.kth import KthSetup
    from occugrid.sim import record_berkeley
    from occugrid.sim.record import RecordSummary
    from occugrid.sim.worlds import World


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sim",
        help="record bags from simulated worlds",
        description="Record bags of a simulated robot mapping a simulated world.",
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    kth = labs.add_parser(
        "kth",
        help="DD2410 Mapping: a TurtleBot3 Burger in a 4.5 m arena with a second robot",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Record a bag like the DD2410 course's Gazebo bags: /scan (90 beams, 10 Hz), /odom\n"
            "(30 Hz, the true pose), /tf (odom -> base_footprint) and latched /tf_static, with a\n"
            "second robot driving a loop as a moving obstacle and one short odometry gap (the\n"
            "course's runner skips the 1-3 scans it leaves without odometry). The same world,\n"
            "seed and duration always give a byte-identical bag."
        ),
        epilog=(
            "examples:\n"
            "  occugrid sim kth --all --out bags/kth          the kit's four stage bags\n"
            "  occugrid sim kth --stage 3 --seed 7 --out s3.bag\n"
            "  occugrid sim kth --random-seed 1234 --out hidden.bag --preview\n"
            "  occugrid sim kth --hidden 4 --out hidden_kth    fresh hidden stages and maps\n"
        ),
    )
    world = kth.add_mutually_exclusive_group(required=True)
    world.add_argument("--stage", type=int, choices=(1, 2, 3, 4), help="one of the kit's stages")
    world.add_argument(
        "--random-seed",
        type=int,
        metavar="S",
        help="a fresh random world made from S (for hidden bags)",
    )
    world.add_argument(
        "--all",
        action="store_true",
        help="the four stages with the kit's committed seeds, as OUT/stage_1.bag .. stage_4.bag",
    )
    world.add_argument(
        "--hidden",
        type=int,
        metavar="N",
        help=(
            "N fresh random worlds as OUT/hidden_1.bag .. hidden_N.bag, with the reference's "
            "correct maps in OUT/correct_maps/ (give the folder to `occugrid grade --hidden`; "
            "never to students). Seeds from --seed, or fresh ones, printed"
        ),
    )
    kth.add_argument(
        "--reference",
        type=Path,
        default=None,
        help="with --hidden: the reference mapping.py for the maps (default: the kit's)",
    )
    kth.add_argument(
        "--seed",
        type=int,
        metavar="S",
        help=(
            "seed of the robots' routes, noise and timing (default: the stage's committed seed, "
            "or the --random-seed)"
        ),
    )
    kth.add_argument("--duration", type=float, metavar="SEC", help="seconds to record (default 60)")
    kth.add_argument(
        "--out",
        type=Path,
        required=True,
        help="the bag to write (a folder with --all); must not exist",
    )
    kth.add_argument(
        "--format",
        choices=("ros1", "mcap"),
        default="ros1",
        help="ros1: a .bag file (default); mcap: a ROS2 bag folder",
    )
    kth.add_argument(
        "--preview", action="store_true", help="also write a PNG of the world and paths"
    )
    # the topics the recorder writes its scans and odometry on, as `run kth` reads them; the
    # map options shape --hidden's correct maps
    add_kth_map_arguments(kth, laser_frame=False)
    kth.set_defaults(func=sim_kth_command)
    _register_berkeley(labs)


def _register_berkeley(labs: argparse._SubParsersAction) -> None:
    berkeley = labs.add_parser(
        "berkeley",
        help="C106A lab 6: a TurtleBot3 Burger driven by teleop round a lab room",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Record a bag like one from the Berkeley lab's real TurtleBot3: a person drives it\n"
            "round an 8 m lab room with the teleop keys and back to the start, then turns once\n"
            "on the spot. /scan (LDS-01: 360 beams, 5 Hz, 0.0 for no return), /odom (wheel\n"
            "odometry that drifts, 30 Hz), /tf (odom -> base_footprint, the same estimate),\n"
            "latched /tf_static, and /ground_truth (the true pose, 10 Hz). The same seed,\n"
            "duration and drift always give a byte-identical bag."
        ),
        epilog=(
            "examples:\n"
            "  occugrid sim berkeley --all --out bags/berkeley --preview   the kit's bags\n"
            "  occugrid sim berkeley --seed 7 --out hidden.bag\n"
            "  occugrid sim berkeley --hidden 3 --out hidden_berkeley   fresh hidden drives\n"
            "  occugrid sim berkeley --drift 0 --duration 20 --format mcap --out short\n"
            "  occugrid sim berkeley --ros 2 --all --out bags/berkeley_ros2 --preview\n"
            "  occugrid sim berkeley --ros 2 --lidar lds02 --storage mcap --out lds02\n"
            "\n"
            "--ros 2 records the TurtleBot3 as ROS 2 Humble's bringup does, into a rosbag2\n"
            "folder: the same topics and frames, headers without seq, /scan offered best effort\n"
            "(SensorDataQoS), /tf_static transient local; --lidar lds02 swaps in the LDS-02\n"
            "(a scan a revolution, about 380 beams, range_min 0, range_max 100, NaN where no\n"
            "point fell). See bags/berkeley_ros2/README.md."
        ),
    )
    berkeley.add_argument(
        "--all",
        action="store_true",
        help=(
            "the kit's bags with the committed seed: OUT/lab_room.bag, the same as ROS2 mcap "
            "in OUT/lab_room_mcap, and OUT/lab_room_nodrift.bag with perfect odometry; with "
            "--ros 2 the four folders of bags/berkeley_ros2 (lab_room, lab_room_mcap, "
            "lab_room_nodrift, lab_room_lds02_mcap)"
        ),
    )
    berkeley.add_argument(
        "--seed",
        type=int,
        metavar="S",
        help="seed of the drive, noise and timing (default: the committed seed)",
    )
    berkeley.add_argument(
        "--hidden",
        type=int,
        metavar="N",
        help=(
            "N fresh drives round the room as OUT/hidden_1.bag .. hidden_N.bag (seeds S+1 .. "
            "S+N of --seed, or of a random S it prints): give the folder to `occugrid grade "
            "berkeley --hidden`; the grader runs the reference on them, so no maps are made"
        ),
    )
    berkeley.add_argument(
        "--duration",
        type=float,
        metavar="SEC",
        help="seconds to record (default: the whole drive and 1 s at rest, about 100-145 s)",
    )
    berkeley.add_argument(
        "--drift",
        type=float,
        metavar="F",
        help="the odometry's errors, times the kit's default (default 1; 0: perfect odometry)",
    )
    berkeley.add_argument(
        "--out",
        type=Path,
        required=True,
        help="the bag to write (a folder with --all); must not exist",
    )
    berkeley.add_argument(
        "--format",
        choices=("ros1", "mcap"),
        help="ros1: a .bag file (default); mcap: a ROS2 bag folder",
    )
    berkeley.add_argument(
        "--ros",
        type=int,
        choices=(1, 2),
        default=1,
        help="1: the ROS 1 lab's robot (default); 2: the TurtleBot3 on ROS 2 Humble, a rosbag2",
    )
    berkeley.add_argument(
        "--storage",
        choices=("sqlite3", "mcap"),
        help="with --ros 2: the rosbag2 storage, sqlite3 (Humble's default) or mcap (Jazzy's)",
    )
    berkeley.add_argument(
        "--lidar",
        choices=("lds01", "lds02"),
        help="with --ros 2: the TurtleBot3's LDS-01 (default) or LDS-02",
    )
    berkeley.add_argument(
        "--preview",
        action="store_true",
        help="also write a PNG of the room with the true (blue) and odometry (red) paths",
    )
    berkeley.set_defaults(func=sim_berkeley_command)


def sim_kth_command(args: argparse.Namespace) -> int:
    from occugrid.sim import record, worlds  # noqa: PLC0415  # keeps --help fast

    duration = record.KTH_DURATION if args.duration is None else args.duration
    if duration <= 0:
        msg = f"--duration must be positive, got {duration:g}"
        raise SimError(msg)
    setup = kth_setup(args)  # a bad topic or map option fails before anything is written
    if args.all:
        if args.seed is not None:
            msg = "--all uses the committed seeds; give --stage N to choose a seed"
            raise SimError(msg)
        suffix = ".bag" if args.format == "ros1" else ""
        jobs = [
            (worlds.kth_stage(n), seed, args.out / f"stage_{n}{suffix}")
            for n, seed in sorted(record.KTH_STAGE_SEEDS.items())
        ]
        existing = [str(path) for _, _, path in jobs if path.exists()]
        if existing:
            msg = f"{', '.join(existing)}: exist already; remove them or choose another --out"
            raise SimError(msg)
        args.out.mkdir(parents=True, exist_ok=True)
    elif args.hidden is not None:
        return _hidden_stages(args, duration, setup)
    elif args.stage is not None:
        seed = record.KTH_STAGE_SEEDS[args.stage] if args.seed is None else args.seed
        jobs = [(worlds.kth_stage(args.stage), seed, args.out)]
    else:
        seed = args.random_seed if args.seed is None else args.seed
        jobs = [(worlds.random_world(args.random_seed), seed, args.out)]
    for world, seed, path in jobs:
        summary = record.record_kth_bag(
            world, seed, duration, path, args.format, progress=_progress(path),
            scan_topic=setup.scan_topic, odom_topic=setup.odom_topic,
        )  # fmt: skip
        _report(summary)
        if args.preview:
            _write_preview(world, seed, path)
    return 0


def _hidden_stages(args: argparse.Namespace, duration: float, setup: KthSetup) -> int:
    """Fresh random worlds and seeds, recorded, with their correct maps beside them."""
    from occugrid import paths  # noqa: PLC0415
    from occugrid.commands.maps import make_kth_maps  # noqa: PLC0415
    from occugrid.sim import record, worlds  # noqa: PLC0415

    reference = args.reference or paths.reference_solution("kth")
    base = _hidden_folder(args, "stage")
    for k in range(1, args.hidden + 1):
        seed = base + k
        bag = args.out / f"hidden_{k}.bag"
        summary = record.record_kth_bag(
            worlds.random_world(seed), seed, duration, bag, progress=_progress(bag),
            scan_topic=setup.scan_topic, odom_topic=setup.odom_topic,
        )  # fmt: skip
        _report(summary)
        maps = args.out / "correct_maps" / bag.stem
        for path in make_kth_maps(bag, reference, maps, setup, mistakes=False):
            print(f"wrote {path}")
    return 0


def _hidden_folder(args: argparse.Namespace, what: str) -> int:
    """Checks --hidden N (at least one, ROS1, a new or empty --out), makes the folder and returns
    the base seed: --seed, or a random one it prints to keep."""
    if args.hidden < 1:
        msg = f"--hidden needs at least one {what}, got {args.hidden}"
        raise SimError(msg)
    if args.format not in (None, "ros1"):
        msg = f"--hidden writes ROS1 bags (the grader's format for hidden {what}s)"
        raise SimError(msg)
    if args.out.exists() and any(args.out.iterdir()):
        msg = f"{args.out}: exists and is not empty; choose a new folder for hidden {what}s"
        raise SimError(msg)
    base = args.seed if args.seed is not None else secrets.randbelow(2**31)
    print(f"hidden {what}s from seed {base} (keep it to remake them)")
    args.out.mkdir(parents=True, exist_ok=True)
    return base


def _progress(path: Path) -> Callable[[float], None] | None:
    if not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        end = "\n" if fraction >= 1.0 else ""
        print(f"\rrecording {path} {100 * fraction:3.0f}%", end=end, file=sys.stderr, flush=True)

    return show


def _report(summary: RecordSummary) -> None:
    path = summary.path
    size = sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir() else path.stat().st_size
    print(
        f"wrote {path} ({summary.world}, seed {summary.seed}, {summary.duration:g} s, "
        f"{size / 1e6:.1f} MB)"
    )
    for topic, (msgtype, count) in summary.topics.items():
        print(f"  {topic:<11} {msgtype:<27} {count:>5} messages")
    print(
        "  scans without odometry within 0.01 s (the course's runner skips them): "
        f"{summary.scans_without_odom}"
    )


def _write_preview(world: World, seed: int, bag: Path) -> None:
    from occugrid.sim import preview, record  # noqa: PLC0415

    scenario = record.kth_scenario(world, seed)
    png = bag.with_suffix(".png") if bag.suffix == ".bag" else bag.parent / f"{bag.name}.png"
    preview.save_preview(png, world, [scenario.robot.loop, scenario.other.loop])
    print(f"wrote {png}")


def sim_berkeley_command(args: argparse.Namespace) -> int:
    from occugrid.sim import record_berkeley  # noqa: PLC0415  # keeps --help fast

    if args.duration is not None and not args.duration > 0:
        msg = f"--duration must be positive, got {args.duration:g}"
        raise SimError(msg)
    if args.all and args.hidden is not None:
        msg = "--all records the kit's committed bags; --hidden fresh ones: give one of them"
        raise SimError(msg)
    _check_ros_flags(args)
    if args.all:
        given = [
            flag
            for flag, value in (
                ("--seed", args.seed),
                ("--duration", args.duration),
                ("--drift", args.drift),
                ("--format", args.format),
                ("--storage", args.storage),
                ("--lidar", args.lidar),
            )
            if value is not None
        ]
        if given:
            msg = f"--all records the kit's committed bags; drop {', '.join(given)}"
            raise SimError(msg)
        seed = record_berkeley.BERKELEY_SEED
        jobs = (
            [
                # a preview of each drive: the mcap bags drive as their sqlite3 twins
                (args.out / name, seed, fmt, drift, lidar, fmt == "sqlite3")
                for name, fmt, drift, lidar in record_berkeley.ROS2_BAGS
            ]
            if args.ros == 2
            else [
                (args.out / "lab_room.bag", seed, "ros1", 1.0, "lds01", True),
                (args.out / "lab_room_mcap", seed, "mcap", 1.0, "lds01", False),
                (args.out / "lab_room_nodrift.bag", seed, "ros1", 0.0, "lds01", True),
            ]
        )
        existing = [str(path) for path, *_ in jobs if path.exists()]
        if existing:
            msg = f"{', '.join(existing)}: exist already; remove them or choose another --out"
            raise SimError(msg)
        args.out.mkdir(parents=True, exist_ok=True)
    elif args.hidden is not None:
        jobs = _hidden_drives(args)
    else:
        seed = record_berkeley.BERKELEY_SEED if args.seed is None else args.seed
        drift = 1.0 if args.drift is None else args.drift
        fmt = (args.storage or "sqlite3") if args.ros == 2 else (args.format or "ros1")
        jobs = [(args.out, seed, fmt, drift, args.lidar or "lds01", True)]
    scenarios: dict[int, record_berkeley.Scenario] = {}
    for path, seed, fmt, drift, lidar, preview in jobs:
        if seed not in scenarios:
            scenarios[seed] = record_berkeley.berkeley_scenario(seed)
        scenario = scenarios[seed]
        summary = record_berkeley.record_berkeley_bag(
            seed,
            path,
            fmt,
            duration=args.duration,
            drift=drift,
            progress=_progress(path),
            scenario=scenario,
            ros=args.ros,
            lidar=lidar,
        )
        _report_berkeley(summary)
        if args.preview and preview:
            png = (
                path.with_suffix(".png")
                if path.suffix == ".bag"
                else path.parent / f"{path.name}.png"
            )
            record_berkeley.save_preview(png, scenario, args.duration, drift)
            print(f"wrote {png}")
    return 0


def _check_ros_flags(args: argparse.Namespace) -> None:
    """--storage and --lidar belong to --ros 2, --format to ROS 1, --hidden to ROS 1."""
    if args.ros == 2:
        if args.format is not None:
            msg = "--format is for ROS 1 recordings; with --ros 2 give --storage sqlite3|mcap"
            raise SimError(msg)
        if args.hidden is not None:
            msg = (
                "--hidden records ROS 1 bags (the grader's format for hidden drives); drop --ros 2"
            )
            raise SimError(msg)
        return
    for flag, value in (("--storage", args.storage), ("--lidar", args.lidar)):
        if value is not None:
            msg = f"{flag} is for ROS 2 recordings: add --ros 2"
            raise SimError(msg)


def _hidden_drives(args: argparse.Namespace) -> list[tuple[Path, int, str, float, str, bool]]:
    """The jobs of --hidden N: fresh seeds, ROS1 bags in an empty folder."""
    base = _hidden_folder(args, "drive")
    drift = 1.0 if args.drift is None else args.drift
    return [
        (args.out / f"hidden_{k}.bag", base + k, "ros1", drift, "lds01", True)
        for k in range(1, args.hidden + 1)
    ]


def _report_berkeley(summary: record_berkeley.RecordSummary) -> None:
    path = summary.path
    size = sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir() else path.stat().st_size
    print(
        f"wrote {path} (lab_room, seed {summary.seed}, {summary.duration:.1f} s, "
        f"drift {summary.drift:g}, {summary.lidar.upper().replace('LDS', 'LDS-')}, "
        f"{size / 1e6:.1f} MB)"
    )
    for topic, (msgtype, count) in summary.topics.items():
        print(f"  {topic:<14} {msgtype:<27} {count:>5} messages")
    errors = summary.errors
    print(
        f"  odometry off the truth by at most {errors.max_position:.2f} m and "
        f"{errors.max_heading:.1f} deg; at the end {errors.final_position:.2f} m and "
        f"{errors.final_heading:.1f} deg"
    )
