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
    from grader.berkeley.grade import BerkeleyGrade, BerkeleyInputs, BerkeleyReference
    from grader.roles import Roles
    from grader.sandbox import Limits
    from occugrid.assignments.kth import KthSetup

HIDDEN_ENV = "OCCUGRID_HIDDEN_BAGS"


def add_run_arguments(parser: argparse.ArgumentParser, run: str) -> None:
    """The reference cache and sandbox limits, which both labs' grading commands take."""
    parser.add_argument(
        "--cache",
        type=Path,
        default=None,
        help="folder to keep the reference's runs in between gradings (default: a temporary one)",
    )
    parser.add_argument(
        "--wall-seconds",
        type=float,
        default=None,
        help=f"the most wall-clock time {run} gets (default 420; each bag's own limit is 4 "
        "times its CPU limit, within this)",
    )
    parser.add_argument(
        "--cpu-seconds",
        type=float,
        default=None,
        help=f"the most CPU time {run} gets (default 300; each bag's own limit is the "
        "start-up's and the first callback's allowances plus 600 times the reference's "
        "callback time on it, within this)",
    )
    add_startup_argument(parser)


def add_startup_argument(parser: argparse.ArgumentParser) -> None:
    """--startup-seconds of the commands that run submissions in the sandbox."""
    parser.add_argument(
        "--startup-seconds",
        type=float,
        default=None,
        help="wall-clock limit of a run's start-up (the import and the construction of the "
        "submission's class) and of its first callback, each (default 20); a submission "
        "stopped there is not run on its other bags",
    )


def add_roles_argument(parser: argparse.ArgumentParser) -> None:
    """--roles of the grading commands (grade, grade-all, gradescope), both labs."""
    parser.add_argument(
        "--roles",
        type=Path,
        default=None,
        help="a JSON file of test roles read after the kit's grader/roles.json: per lab, rules "
        '{"tests": PATTERN, "role": "gating"|"advice", "points": N} over the test ids (see '
        "docs/instructors.md); an advice test is reported with its hint and counts for "
        "nothing",
    )


def grading_roles(args: argparse.Namespace) -> Roles:
    """The kit's test roles with those of --roles on top."""
    from grader.roles import load_roles  # noqa: PLC0415  # keeps --help fast

    return load_roles(args.roles)


def add_kth_map_arguments(
    parser: argparse.ArgumentParser, *, topics: bool = True, laser_frame: bool = True
) -> None:
    """The course runner's map geometry and (with `topics`) the topics it reads and (with
    `laser_frame`) the laser frame, for a recording of one's own; `kth_setup` turns them into a
    `KthSetup`. The defaults are the course's (KTH_GEOMETRY; the numbers are spelled out here to
    keep --help fast)."""
    group = parser.add_argument_group(
        "map of your own (default: the course's)",
        "The map the runner fills and what it reads, for a recording of your own; when "
        "grading, the reference and the submission both get them.",
    )
    group.add_argument(
        "--map-frame", default=None, metavar="FRAME", help="the map's frame (default: odom)"
    )
    group.add_argument(
        "--resolution", type=float, default=None, metavar="M", help="cell size (default: 0.025)"
    )
    group.add_argument(
        "--width", type=int, default=None, metavar="CELLS", help="cells along x (default: 300)"
    )
    group.add_argument(
        "--height", type=int, default=None, metavar="CELLS", help="cells along y (default: 300)"
    )
    group.add_argument(
        "--origin",
        type=float,
        nargs=2,
        default=None,
        metavar=("X", "Y"),
        help="world position of cell (0, 0)'s corner (default: -3.75 -3.75)",
    )
    if not topics:
        return
    group.add_argument(
        "--scan-topic", default=None, metavar="TOPIC", help="the LaserScan topic (default: /scan)"
    )
    group.add_argument(
        "--odom-topic", default=None, metavar="TOPIC", help="the Odometry topic (default: /odom)"
    )
    if not laser_frame:
        return
    group.add_argument(
        "--laser-frame",
        default=None,
        metavar="FRAME",
        help="hand update_map the laser's pose: the odometry pose composed with the robot's "
        "transform to FRAME from /tf_static or /tf (default: off, the odometry pose, as in "
        "the course)",
    )


def kth_setup(args: argparse.Namespace) -> KthSetup:
    """The `KthSetup` of the options `add_kth_map_arguments` added (the course's by default)."""
    from occugrid.assignments.kth import COURSE, KthSetup  # noqa: PLC0415  # keeps --help fast

    geometry = dict(COURSE.geometry)
    given = {
        "frame_id": args.map_frame,
        "resolution": args.resolution,
        "width": args.width,
        "height": args.height,
    }
    geometry.update({key: value for key, value in given.items() if value is not None})
    if args.origin is not None:
        geometry["map_origin_x"], geometry["map_origin_y"] = args.origin
    return KthSetup(
        geometry=geometry,
        scan_topic=getattr(args, "scan_topic", None) or COURSE.scan_topic,
        odom_topic=getattr(args, "odom_topic", None) or COURSE.odom_topic,
        laser_frame=getattr(args, "laser_frame", None),
    )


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
    add_kth_tolerance_argument(parser)
    add_roles_argument(parser)
    add_run_arguments(parser, "one run per bag")
    add_kth_map_arguments(parser)


def add_kth_tolerance_argument(parser: argparse.ArgumentParser) -> None:
    """--tolerance and --update-check of the DD2410 grading commands (grade, grade-all,
    gradescope)."""
    parser.add_argument(
        "--tolerance",
        type=int,
        default=0,
        help="differing pixels allowed per map (default 0, as the course graded)",
    )
    add_update_check_argument(parser)


def add_update_check_argument(parser: argparse.ArgumentParser) -> None:
    """--update-check: how a DD2410 update is checked (grader.kth.compare.UPDATE_RULES)."""
    parser.add_argument(
        "--update-check",
        choices=("full", "geometry"),
        default="full",
        help="full (default, as the template asks): an update's data must equal the map inside "
        "its rectangle, row-major; geometry: only x, y, width, height, the data's length and "
        "covering every changed cell are checked, for a course whose judge checks no more",
    )


def add_export_argument(parser: argparse.ArgumentParser) -> None:
    """--export mcap: each replay viewer's data also as a ROS 2 bag (grader/viewer_mcap.py)."""
    parser.add_argument(
        "--export",
        choices=("mcap",),
        default=None,
        help="mcap: also write each run's replay as a ROS 2 bag, DIR/viewers/<run>_replay/ "
        "(mcap storage: /tf, /scan, /student/map, /reference/map and, for DD2410, "
        "/student/map_updates; Berkeley's log-odds as P(occupied) in percent), which RViz 2, "
        "Foxglove and Lichtblick open",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "grade",
        help="grade one submission against the reference, in a sandbox",
        description=(
            "Grade one submission: replay every bag through it and through the reference, each "
            "in its own sandboxed process, compare pixel by pixel, and write DIR/results.json "
            "(Gradescope's schema; kth: the grade in extra_data.grade, berkeley: "
            "extra_data.checkpoints) and DIR/report.html (diff images and hints). Exit status 0 "
            "whatever the grade."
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
    add_export_argument(kth)
    kth.set_defaults(func=grade_kth_command)
    berkeley = labs.add_parser(
        "berkeley",
        aliases=["berkeley_ros2"],
        help="Berkeley lab 6: checkpoints 1 (parameters) and 2 (the map); berkeley_ros2: "
        "its ROS 2 form",
        description=(
            "Grade a Berkeley lab 6 submission (the mapping package folder, or its "
            "occupancy_grid_2d.py). Checkpoint 1: the parameters under the launch defaults and "
            "command-line overrides (Initialize() False when one is missing: advice, as the "
            "kit's grader/roles.json sets it; --roles changes any test's role). Checkpoint 2: "
            "targeted scans exactly, random_downsample statistically, the map on the bags "
            "within tolerance of the reference's. The lab's form (ROS 1 rospy, or ROS 2 rclpy) "
            "is told from the submission (--ros forces it; the lab name berkeley_ros2 means "
            "ROS 2): a ROS 2 submission runs as `ros2 launch mapping demo.launch.xml` would, "
            "against reference_solution/berkeley_ros2/mapping on bags/berkeley_ros2, and "
            "checkpoint 1 also checks that it declares every parameter the launch passes."
        ),
    )
    berkeley.add_argument("submission", type=Path, help="the student's package or file")
    berkeley.add_argument("--out", type=Path, required=True, help="folder for results and report")
    add_berkeley_grading_arguments(berkeley)
    add_export_argument(berkeley)
    berkeley.set_defaults(func=grade_berkeley_command)


def kth_bags(args: argparse.Namespace) -> tuple[list[Path], frozenset[str]]:
    """The bags to grade on, and the names of the hidden ones."""
    bags = kth_bag_files(args.bags or [paths.bags_dir("kth")])
    hidden_dir = args.hidden or (Path(os.environ[HIDDEN_ENV]) if HIDDEN_ENV in os.environ else None)
    hidden: list[Path] = berkeley_bag_files(hidden_dir) if hidden_dir else []
    return unique_names(bags + hidden), frozenset(b.stem for b in hidden)


def kth_bag_files(given: list[Path]) -> list[Path]:
    """The bags named: files and ROS2 bag folders as they are, other folders as the .bag files
    and ROS2 bag folders in them."""
    return [bag for path in given for bag in berkeley_bag_files(path)]


def unique_names(bags: list[Path]) -> list[Path]:
    """`bags`, when no two share a name (a bag's results are filed under its name)."""
    names = [b.stem if b.is_file() else b.name for b in bags]
    if len(set(names)) != len(names):
        msg = f"two bags share a name: {sorted(names)}; rename one"
        raise OccugridError(msg)
    return bags


def kth_limits(args: argparse.Namespace) -> Limits:
    """The default sandbox limits with the command line's changes."""
    from grader.sandbox import Limits  # noqa: PLC0415  # keeps --help fast

    changes = {}
    if args.wall_seconds is not None:
        changes["wall_seconds"] = args.wall_seconds
    if args.cpu_seconds is not None:
        changes["cpu_seconds"] = args.cpu_seconds
    if getattr(args, "startup_seconds", None) is not None:
        changes["startup_seconds"] = changes["first_callback_seconds"] = args.startup_seconds
    return dataclasses.replace(Limits(), **changes)


def grade_kth_command(args: argparse.Namespace) -> int:
    from grader.kth.grade import ReferenceRuns, grade_kth  # noqa: PLC0415
    from grader.kth.viewer import write_kth_viewers  # noqa: PLC0415
    from grader.report import write_kth_report  # noqa: PLC0415
    from grader.results import kth_results, summary, write_json_atomically  # noqa: PLC0415

    roles = grading_roles(args)
    bags, hidden = kth_bags(args)
    limits = kth_limits(args)
    reference = args.reference or paths.reference_solution("kth")
    references = ReferenceRuns(reference, args.cache, limits, kth_setup(args))
    grade = grade_kth(
        args.submission,
        bags,
        references,
        tolerance=args.tolerance,
        hidden=hidden,
        limits=limits,
        roles=roles,
        update_rule=args.update_check,
    )
    args.out.mkdir(parents=True, exist_ok=True)
    mcap = getattr(args, "export", None) == "mcap"
    viewers, no_viewer = write_kth_viewers(grade, bags, args.out, references.setup, mcap=mcap)
    report = write_kth_report(grade, args.out / "report.html", viewers, no_viewer)
    results = kth_results(grade)
    results["extra_data"]["viewers"] = viewers
    results = write_json_atomically(results, args.out / "results.json")
    print(summary(grade))
    print(f"wrote {results}")
    print(f"wrote {report}")
    return 0


# -- berkeley -----------------------------------------------------------------------------------


def add_berkeley_grading_arguments(parser: argparse.ArgumentParser) -> None:
    """The options `grade berkeley` and `grade-all berkeley` share."""
    parser.add_argument(
        "--bags",
        type=Path,
        action="append",
        default=None,
        help="a bag (.bag file or ROS2 bag folder) or a folder of them to grade the map on "
        "(repeatable; default: the kit's public bags/berkeley/*.bag plus those of --hidden)",
    )
    parser.add_argument(
        "--hidden",
        type=Path,
        default=None,
        help="a folder of hidden bags (made by `occugrid sim berkeley --seed S`); their tests "
        "stay hidden until grades are published",
    )
    parser.add_argument(
        "--reference",
        type=Path,
        default=None,
        help="the reference mapping package or occupancy_grid_2d.py (default: the kit's)",
    )
    add_berkeley_ros_argument(parser)
    add_berkeley_launch_argument(parser)
    add_berkeley_tolerance_arguments(parser)
    add_roles_argument(parser)
    add_run_arguments(parser, "each checkpoint's run")


def add_berkeley_launch_argument(parser: argparse.ArgumentParser) -> None:
    """--launch of the Berkeley commands that grade: the course's launch file."""
    parser.add_argument(
        "--launch",
        type=Path,
        default=None,
        metavar="FILE",
        help="the course's demo.launch.xml (ROS 2 form), e.g. another term's starter's: its "
        "parameter names are the ones checkpoint 1 checks (x_num_param grades as x/num), and a "
        "submission without a launch file of its own runs with it (default: the kit's)",
    )


def add_berkeley_ros_argument(parser: argparse.ArgumentParser) -> None:
    """--ros of the Berkeley commands that run submissions of either form."""
    parser.add_argument(
        "--ros",
        type=int,
        choices=(1, 2),
        default=None,
        help="the lab's form of every submission: 1 (rospy, demo.launch) or 2 (rclpy, an "
        "ament_python package, demo.launch.xml); default: told from each submission's code "
        "(berkeley_ros2: 2)",
    )


def berkeley_form(args: argparse.Namespace, submission: Path | None) -> int:
    """1 or 2: the lab's form a submission is graded in: the lab name berkeley_ros2, --ros,
    else what the submission is written for (as `occugrid run berkeley` tells it)."""
    from occugrid.assignments.ros2_package import ros_version_of  # noqa: PLC0415

    if args.lab == "berkeley_ros2":
        return 2
    if getattr(args, "ros", None) is not None:
        return int(args.ros)
    return ros_version_of(submission)


@dataclasses.dataclass
class BerkeleyGrading:
    """What the submissions of one form of the lab are graded with: the bags (and the names
    of the hidden ones), the reference's runs and the grader's inputs."""

    bags: list[Path]
    hidden: frozenset[str]
    reference: BerkeleyReference
    inputs: BerkeleyInputs


def berkeley_grading(
    args: argparse.Namespace, ros: int, limits: Limits, cache: Path | None
) -> BerkeleyGrading:
    """The bags, reference and inputs of form `ros`: the form's own public bags (ROS 2:
    bags/berkeley_ros2's rosbag2 folders) unless --bags, and its reference
    (reference_solution/berkeley_ros2/mapping) unless --reference names one of this form. The
    reference's runs are kept per form under `cache` (a subfolder for ROS 2)."""
    from grader.berkeley.grade import LAB_NAME, BerkeleyInputs, BerkeleyReference  # noqa: PLC0415
    from occugrid.assignments.ros2_package import ros_version_of  # noqa: PLC0415

    bags, hidden = berkeley_bags(args, ros)
    given = args.reference
    mine = given is not None and ros_version_of(given) == ros
    reference = given if mine else paths.reference_solution(LAB_NAME[ros])
    folder = cache / LAB_NAME[ros] if cache is not None and ros == 2 else cache
    references = BerkeleyReference(reference, folder, limits, ros=ros)
    launch = getattr(args, "launch", None) if ros == 2 else None
    return BerkeleyGrading(bags, hidden, references, BerkeleyInputs(ros=ros, launch=launch))


def add_berkeley_tolerance_arguments(parser: argparse.ArgumentParser) -> None:
    """--tolerance and --sign-tolerance of the Berkeley grading commands."""
    parser.add_argument(
        "--tolerance",
        type=float,
        default=None,
        help="share of the updated voxels of a bag's map allowed to differ from the reference's "
        "by more than one update step (default 0.12)",
    )
    parser.add_argument(
        "--sign-tolerance",
        type=float,
        default=None,
        help="share of the updated voxels allowed to differ in sign (default 0.10)",
    )


def berkeley_bags(args: argparse.Namespace, ros: int = 1) -> tuple[list[Path], frozenset[str]]:
    """The bags to grade the map on, and the names of the hidden ones (the public bags of the
    lab's form `ros` unless --bags)."""
    default = (
        sorted(paths.bags_dir("berkeley").glob("*.bag"))
        if ros == 1
        else berkeley_bag_files(paths.bags_dir("berkeley_ros2"))
    )
    given = args.bags or default
    public = [bag for path in given for bag in berkeley_bag_files(path)]
    hidden = berkeley_bag_files(args.hidden) if args.hidden else []
    bags = unique_names(public + hidden)
    return bags, frozenset(b.stem if b.is_file() else b.name for b in hidden)


def berkeley_bag_files(path: Path) -> list[Path]:
    """A .bag file, a ROS2 bag folder, or a folder of them (either lab's bags)."""
    if path.is_file() or (path / "metadata.yaml").is_file():
        return [path]
    if not path.is_dir():
        msg = f"{path}: no such bag or folder"
        raise OccugridError(msg)
    found = sorted(path.glob("*.bag")) + sorted(
        p for p in path.iterdir() if (p / "metadata.yaml").is_file()
    )
    if not found:
        msg = f"{path}: no .bag files or ROS2 bag folders"
        raise OccugridError(msg)
    return found


def berkeley_tolerances(args: argparse.Namespace) -> tuple[float, float]:
    from grader.berkeley.grade import BAG_TOLERANCE, SIGN_TOLERANCE  # noqa: PLC0415

    tolerance = BAG_TOLERANCE if args.tolerance is None else args.tolerance
    sign = SIGN_TOLERANCE if args.sign_tolerance is None else args.sign_tolerance
    if not (0 <= tolerance <= 1 and 0 <= sign <= 1):
        msg = "--tolerance and --sign-tolerance are shares of the voxels, from 0 to 1"
        raise OccugridError(msg)
    return tolerance, sign


def grade_berkeley_command(args: argparse.Namespace) -> int:
    from grader.berkeley.grade import grade_berkeley  # noqa: PLC0415
    from grader.results import berkeley_summary  # noqa: PLC0415

    roles = grading_roles(args)
    tolerance, sign = berkeley_tolerances(args)
    limits = kth_limits(args)
    form = berkeley_grading(args, berkeley_form(args, args.submission), limits, args.cache)
    grade = grade_berkeley(
        args.submission,
        form.bags,
        form.reference,
        form.inputs,
        tolerance=tolerance,
        sign_tolerance=sign,
        hidden=form.hidden,
        limits=limits,
        roles=roles,
    )
    args.out.mkdir(parents=True, exist_ok=True)
    results = write_berkeley_grade_files(grade, args.out, mcap=args.export == "mcap")
    print(berkeley_summary(grade))
    print(f"wrote {results}")
    print(f"wrote {args.out / 'report.html'}")
    return 0


def write_berkeley_grade_files(grade: BerkeleyGrade, out: Path, *, mcap: bool = False) -> Path:
    """A graded Berkeley submission's files in `out` (grade's --out, grade-all's
    OUT/<student>/): the replay viewers, report.html linking them, and results.json listing
    them in extra_data.viewers; returns results.json's path."""
    from grader.berkeley.viewer import write_berkeley_viewers  # noqa: PLC0415
    from grader.report import write_berkeley_report  # noqa: PLC0415
    from grader.results import berkeley_results, write_json_atomically  # noqa: PLC0415

    viewers, no_viewer = write_berkeley_viewers(grade, out, mcap=mcap)
    write_berkeley_report(grade, out / "report.html", viewers=viewers, no_viewer=no_viewer)
    results = berkeley_results(grade)
    results["extra_data"]["viewers"] = viewers
    return write_json_atomically(results, out / "results.json")
