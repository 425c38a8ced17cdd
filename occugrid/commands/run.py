"""`occugrid run`: replay a bag through a solution and write its maps, like the course's runner
(kth) or like `roslaunch mapping demo.launch` with the bag playing (berkeley)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from occugrid import numpy_compat, paths
from occugrid.commands.grade import add_export_argument, add_kth_map_arguments, kth_setup
from occugrid.errors import NodeError
from occugrid.render import (
    cube_list_rgb,
    save_berkeley_animation,
    save_berkeley_map,
    save_kth_map,
    save_png,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run",
        help="replay a bag through a solution and write its maps",
        description="Replay a bag through a lab solution and write the maps it builds.",
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    kth = labs.add_parser(
        "kth",
        help="DD2410 Mapping: Mapping.update_map / inflate_map",
        description=(
            "Replay BAG through Mapping.update_map of a DD2410 mapping.py, as the course's node "
            "did: each /scan with the nearest /odom (none within 0.01 s: skipped), then "
            "inflate_map on a copy of the final map. Writes map.png and map.npy (int8, "
            "shape (height, width), row = y), inflated_map.png/.npy when inflation changes the "
            "map, and stats.json."
        ),
    )
    kth.add_argument("bag", type=Path, help="a ROS1 .bag or ROS2 bag with /scan and /odom")
    kth.add_argument(
        "--solution",
        type=Path,
        default=None,
        help="the mapping.py to run (default: the student template)",
    )
    kth.add_argument("--out", type=Path, required=True, help="folder to write the maps to")
    kth.add_argument(
        "--class",
        dest="class_name",
        default="Mapping",
        help="the class to use (default: Mapping; the reference's MappingE gives E-level maps)",
    )
    kth.add_argument(
        "--viewer",
        action="store_true",
        help="also write DIR/viewers/<bag>.html, the replay viewer: your map scan by scan beside "
        "the shipped correct one when the kit has the bag's (correct_maps/kth/<bag>/), with "
        "your rays, pose and updates",
    )
    add_kth_map_arguments(kth)
    add_export_argument(kth)
    kth.set_defaults(func=run_kth_command)
    _register_berkeley(labs)


def run_kth_command(args: argparse.Namespace) -> int:
    from occugrid.assignments.kth import run_kth  # noqa: PLC0415  # keeps --help fast

    solution = args.solution or paths.template_solution("kth")
    recorder = None
    if args.viewer or args.export:
        from occugrid.sandbox_capture import KthRecorder  # noqa: PLC0415

        recorder = KthRecorder()
    with numpy_compat.installed():  # numpy 1.x's names, as in the grader's sandbox
        result = run_kth(
            args.bag, solution, args.class_name, recorder=recorder, setup=kth_setup(args)
        )
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    written = _save(result.grid, out / "map")
    for stale in ("inflated_map.png", "inflated_map.npy"):
        (out / stale).unlink(missing_ok=True)
    if result.inflation_changed_map:
        assert result.inflated is not None
        written += _save(result.inflated, out / "inflated_map")
    stats = result.stats() | {"bag": str(args.bag), "solution": str(solution)}
    (out / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    for line in result.replay.lines():
        print(f"replay: {line}")
    print(
        f"{args.bag}: {result.scans} scans ({result.skipped_scans} skipped: no /odom within "
        f"0.01 s), {result.callback_seconds:.3f} s in the solution's callbacks"
    )
    for path in written:
        print(f"wrote {path}")
    print(f"wrote {out / 'stats.json'}")
    if recorder is not None:
        print(f"wrote {_write_run_viewer(args, Path(solution), result, recorder)}")
    return 0


def _write_run_viewer(args: argparse.Namespace, solution: Path, result: Any, recorder: Any) -> Path:
    """The replay viewer of a plain run, beside the shipped correct map's replay when the kit
    has one for a bag of this name."""
    from grader.kth.check import (  # noqa: PLC0415
        compare_with_correct_maps,
        correct_capture,
        load_correct_maps,
        with_shipped_replay,
    )
    from grader.kth.grade import BagGrade  # noqa: PLC0415
    from grader.kth.viewer import capture_of_run, kth_view  # noqa: PLC0415
    from grader.viewer import write_viewer  # noqa: PLC0415
    from grader.viewer_mcap import write_replay_mcap  # noqa: PLC0415

    setup = kth_setup(args)
    name = args.bag.stem if args.bag.is_file() else args.bag.name
    mine = capture_of_run(result, recorder)
    bag = BagGrade(name, hidden=False, mine=mine)
    shipped = paths.correct_maps_dir("kth") / name
    if (shipped / "c_map.png").is_file():
        maps = load_correct_maps(shipped, setup.shape)
        bag.right = with_shipped_replay(correct_capture(maps, result.scans), shipped, setup.shape)
        bag.comparison = compare_with_correct_maps(mine, bag.right)
    title = f"DD2410 Mapping replay: {solution.name} on {name}"
    view = kth_view(args.bag, bag, title=title, setup=setup)
    if args.export == "mcap":
        print(f"wrote {write_replay_mcap(view, args.out)}")
    return write_viewer(view, args.out)


def _save(grid: np.ndarray, stem: Path) -> list[Path]:
    npy = stem.with_suffix(".npy")
    np.save(npy, grid.astype(np.int8), allow_pickle=False)
    return [save_kth_map(grid, stem.with_suffix(".png")), npy]


class _IntermixedParser(argparse.ArgumentParser):
    """A parser that takes `name:=value` positionals after options too (roslaunch's order:
    `run berkeley BAG --out DIR x_num:=50`), which plain argparse refuses."""

    _parsing = False

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[no-untyped-def]
        if self._parsing:
            return super().parse_known_args(args, namespace)
        self._parsing = True
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self._parsing = False


def _register_berkeley(labs: argparse._SubParsersAction) -> None:
    berkeley = labs.add_parser(
        "berkeley",
        help="Berkeley C106A TurtleBot mapping: the lab's ROS node on a bag",
        description=(
            "Run the lab's node as `roslaunch mapping demo.launch name:=value ...` would, with "
            "BAG playing: the launch file's parameters on the parameter server, the node's "
            "script (mapping_node.py) run as node 'mapper', the bag's messages delivered in time "
            "order. The solution is the mapping package folder or just its "
            "occupancy_grid_2d.py; what it lacks comes from the lab's originals. Writes map.npy "
            "(float64 log-odds, shape (x_num, y_num), index [ii, jj]), map.png (probability, "
            "x right, y up), markers.png (the last Marker on the vis topic, top-down as RViz "
            "shows it), node.log, stats.json, and with --animate map.gif. A ROS 2 solution (rclpy, "
            "an ament_python package) runs as `ros2 launch mapping demo.launch.xml name:=value` "
            "would: the launch's node through the package's console_scripts entry point; node.log "
            "and stats.json then also list the launch parameters the node never declared."
        ),
    )
    berkeley.__class__ = _IntermixedParser  # argparse offers no other hook for this
    berkeley.add_argument("bag", type=Path, help="a ROS1 .bag or ROS2 bag with /scan and /tf")
    berkeley.add_argument(
        "overrides",
        nargs="*",
        metavar="name:=value",
        help="launch arguments, as on roslaunch's command line (e.g. x_num:=50)",
    )
    berkeley.add_argument(
        "--solution",
        type=Path,
        default=None,
        help="the mapping package folder or its occupancy_grid_2d.py (default: the template)",
    )
    berkeley.add_argument("--out", type=Path, required=True, help="folder to write the results to")
    berkeley.add_argument(
        "--launch",
        type=Path,
        default=None,
        help=(
            "launch file (default: the solution's launch/demo.launch, else the lab's; ROS 2: "
            "its demo.launch.xml found anywhere in the package, as ros2 launch finds it)"
        ),
    )
    berkeley.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of numpy's random numbers, which random_downsample draws (default: 0)",
    )
    berkeley.add_argument(
        "--animate", action="store_true", help="also write map.gif, the map building over time"
    )
    berkeley.add_argument(
        "--viewer",
        action="store_true",
        help="also write DIR/viewers/<bag>.html, the replay viewer: your log-odds map scan by "
        "scan beside the shipped correct one when the kit has the bag's "
        "(correct_maps/berkeley[_ros2]/<bag>/replay.npz), with your rays, pose and the voxels "
        "each scan changed",
    )
    add_export_argument(berkeley)
    berkeley.add_argument(
        "--ros",
        type=int,
        choices=(1, 2),
        default=None,
        help=(
            "the lab's form: 1 (rospy, roslaunch) or 2 (rclpy, ros2 launch: the package's "
            "console_scripts entry point, demo.launch.xml); default: detected from the solution"
        ),
    )
    berkeley.set_defaults(func=run_berkeley_command)


def _ros_version(args: argparse.Namespace) -> int:
    """--ros, else what the solution is written for (a ROS 2 launch file alone says 2)."""
    from occugrid.assignments.ros2_package import ros_version_of  # noqa: PLC0415

    if args.ros is not None:
        return int(args.ros)
    if args.solution is None and args.launch is not None:
        return 2 if args.launch.name.endswith((".launch.xml", ".launch.py")) else 1
    return ros_version_of(args.solution)


def run_berkeley_command(args: argparse.Namespace) -> int:
    from occugrid.assignments.berkeley import LAB_METHODS, run_berkeley  # noqa: PLC0415
    from occugrid.assignments.berkeley_ros2 import run_berkeley_ros2  # noqa: PLC0415
    from occugrid.ros.launch import parse_overrides  # noqa: PLC0415

    out: Path = args.out
    overrides = parse_overrides(args.overrides)
    ros = _ros_version(args)
    runner = run_berkeley_ros2 if ros == 2 else run_berkeley
    recorder = None
    if args.viewer or args.export:
        from occugrid.sandbox_capture import BerkeleyRecorder  # noqa: PLC0415

        recorder = BerkeleyRecorder()
    try:
        with numpy_compat.installed():  # numpy 1.x's names, as in the grader's sandbox
            result = runner(
                args.bag, args.solution, launch=args.launch, overrides=overrides,
                seed=args.seed, animate=args.animate,
                after_scan=None if recorder is None else recorder.after_scan,
            )  # fmt: skip
    except NodeError as exc:
        partial = getattr(exc, "run", None)
        if partial is not None:
            out.mkdir(parents=True, exist_ok=True)
            (out / "node.log").write_text(partial.log_text())
            exc.args = (f"{exc} (the node's log: {out / 'node.log'})",)
        raise
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("map.npy", "map.png", "markers.png", "map.gif"):
        (out / stale).unlink(missing_ok=True)
    written = []
    if result.grid is not None:
        np.save(out / "map.npy", result.grid, allow_pickle=False)
        written.append(out / "map.npy")
        x_num, y_num = result.grid.shape
        title = f"P(occupied), {x_num} x {y_num} voxels"
        written.append(save_berkeley_map(result.grid, out / "map.png", result.bounds, title))
    if result.marker is not None:
        m = result.marker
        title = f"{m.topic} in frame {m.frame_id or '?'}: {len(m.points)} cubes (top-down)"
        picture = cube_list_rgb(m.points, m.colors, m.scale[:2], title)
        written.append(save_png(picture, out / "markers.png"))
    if args.animate and result.frames:
        seconds = np.diff([f.seconds for f in result.frames])
        frame_seconds = float(np.median(seconds)) if seconds.size else 0.2
        gif = save_berkeley_animation(
            result.frames, out / "map.gif", result.bounds, frame_seconds=min(frame_seconds, 0.5)
        )
        written.append(gif)
    (out / "node.log").write_text(result.log_text())
    written.append(out / "node.log")
    stats = result.stats() | {
        "bag": str(args.bag),
        "solution": str(args.solution or "template"),
        "launch": str(getattr(result, "launch", None) or result.package.launch),
        "from_the_lab": result.package.borrowed,
        "seed": args.seed,
    }
    (out / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    written.append(out / "stats.json")
    for line in result.replay.lines():
        print(f"replay: {line}")
    for note in [*result.notes, *getattr(result, "parameter_notes", list)()]:
        print(f"note: {note}")
    callback, visualize = ("sensor_callback", "visualize") if ros == 2 else LAB_METHODS[1:]
    print(
        f"{args.bag}: {result.scans} scans, {result.callback_seconds:.3f} s in {callback} "
        f"({result.visualize_seconds:.3f} s of it in {visualize})"
    )
    if recorder is not None:
        from grader.berkeley.viewer import run_view  # noqa: PLC0415
        from grader.viewer import write_viewer  # noqa: PLC0415
        from grader.viewer_mcap import write_replay_mcap  # noqa: PLC0415

        name = Path(args.solution).name if args.solution else "the template"
        title = f"Berkeley lab 6 replay: {name} on {args.bag.name}"
        view = run_view(args.bag, result, recorder, ros=ros, title=title)
        if args.viewer:
            written.append(write_viewer(view, out))
        if args.export == "mcap":
            written.append(write_replay_mcap(view, out))
    for path in written:
        print(f"wrote {path}")
    return 0
