"""`occugrid maps`: make the correct maps from the reference solution, or check the committed ones.

The correct maps are only ever produced here, by running the reference; nothing reads them back
into the reference.
"""

from __future__ import annotations

import argparse
import functools
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from occugrid import paths
from occugrid.commands.grade import add_kth_map_arguments, berkeley_bag_files, kth_setup
from occugrid.errors import OccugridError
from occugrid.render import load_png, save_berkeley_map, save_kth_map

if TYPE_CHECKING:
    from occugrid.assignments.kth import KthSetup

KTH_MAPS = ("e_map", "c_map", "c_inflated_map")
BERKELEY_RUNS = {
    # name -> launch overrides; every ray kept (the lab's default keeps a random tenth)
    "map": {"random_downsample": "1.0"},
    "fine_map": {"random_downsample": "1.0", "x_num": "200", "y_num": "200"},
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "maps",
        help="regenerate the correct maps from the reference solution (or --check them)",
        description=(
            "Run the reference solution on every bag and write the correct maps: for kth, "
            "DIR/stage_N/e_map.png (reference class MappingE: occupied cells only), c_map.png "
            "and c_inflated_map.png (class Mapping), and replay.npz (the correct map's changes "
            "scan by scan, for the self-check's replay viewer). With --check, compare with the "
            "maps already in DIR instead and exit 1 when any pixel differs."
        ),
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    kth = labs.add_parser("kth", help="DD2410 Mapping correct maps")
    kth.add_argument(
        "--bags",
        type=Path,
        default=None,
        help="a bag, a ROS2 bag folder, or a folder of them (default: bags/kth/*.bag)",
    )
    kth.add_argument(
        "--reference", type=Path, default=None, help="reference mapping.py (default: the kit's)"
    )
    kth.add_argument(
        "--out", type=Path, default=None, help="where the maps go (default: correct_maps/kth)"
    )
    kth.add_argument(
        "--check", action="store_true", help="compare with the maps in --out, write nothing"
    )
    add_kth_map_arguments(kth)
    kth.set_defaults(func=kth_maps_command)
    berkeley = labs.add_parser(
        "berkeley",
        help="Berkeley TurtleBot mapping correct maps",
        description=(
            "Run the reference package on every *.bag with random_downsample:=1.0 and write "
            "DIR/BAG/map.npy (float64 log-odds, the lab's 25 x 25 grid) with map.png, and "
            "fine_map.png (x_num:=200 y_num:=200, 0.1 m voxels). With --check, compare with "
            "the maps already in DIR instead (map.npy value by value, the pictures pixel by "
            "pixel) and exit 1 when any differs. Also writes DIR/scenarios/NAME.npy: the "
            "reference's maps of the grader's targeted scans of checkpoint 2, which `occugrid "
            "check berkeley` compares a student's with, and DIR/mistakes/NAME/ (scenarios/ and "
            "BAG/map.npy): the maps each known mistake of the grader's hints makes, from which "
            "the check names it (maps only; the mistakes' code is never shipped)."
        ),
    )
    berkeley.add_argument(
        "--bags",
        type=Path,
        default=None,
        help="a bag, a ROS2 bag folder, or a folder of them (default: bags/berkeley/*.bag)",
    )
    berkeley.add_argument(
        "--reference", type=Path, default=None, help="reference package (default: the kit's)"
    )
    berkeley.add_argument(
        "--out", type=Path, default=None, help="where the maps go (default: correct_maps/berkeley)"
    )
    berkeley.add_argument(
        "--check", action="store_true", help="compare with the maps in --out, write nothing"
    )
    berkeley.set_defaults(func=berkeley_maps_command)
    ros2 = labs.add_parser(
        "berkeley_ros2",
        help="Berkeley TurtleBot mapping correct maps, the lab's ROS 2 form",
        description=(
            "Run the ROS 2 reference package (as `ros2 launch mapping demo.launch.xml "
            "random_downsample:=1.0` would) on every rosbag2 folder and write DIR/BAG/map.npy "
            "(float64 log-odds, the lab's 25 x 25 grid) with map.png, and fine_map.png "
            "(x_num:=200 y_num:=200, 0.1 m voxels). With --check, compare with the maps "
            "already in DIR instead (map.npy value by value, the pictures pixel by pixel) and "
            "exit 1 when any differs."
        ),
    )
    ros2.add_argument(
        "--bags",
        type=Path,
        default=None,
        help="folder of rosbag2 folders (default: bags/berkeley_ros2)",
    )
    ros2.add_argument(
        "--reference", type=Path, default=None, help="reference package (default: the kit's)"
    )
    ros2.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where the maps go (default: correct_maps/berkeley_ros2)",
    )
    ros2.add_argument(
        "--check", action="store_true", help="compare with the maps in --out, write nothing"
    )
    ros2.set_defaults(func=berkeley_ros2_maps_command)


def make_kth_maps(
    bag: Path, reference: Path, out: Path, setup: KthSetup | None = None, *, mistakes: bool = True
) -> list[Path]:
    """Write e_map.png, c_map.png and c_inflated_map.png of one bag into `out` (with `setup`'s
    map, topics and laser mounting; None: the course's) and, with `mistakes`, the map of each
    known mistake (grader.kth.grade.MISTAKES) into `out/mistakes/<mistake>.png` (maps only: what
    lets `occugrid check` name a student's mistake without the reference; a hidden stage, which no
    student checks on, needs none)."""
    from grader.kth.check import KTH_REPLAY  # noqa: PLC0415
    from grader.kth.grade import MISTAKES_DIR, ReferenceRuns, mistake_maps  # noqa: PLC0415
    from grader.sandbox import Limits  # noqa: PLC0415
    from occugrid.assignments.kth import COURSE, run_kth  # noqa: PLC0415  # keeps --help fast
    from occugrid.sandbox_capture import KthRecorder, diff_arrays  # noqa: PLC0415

    setup = setup or COURSE
    e_run = run_kth(bag, reference, "MappingE", setup=setup)
    recorder = KthRecorder()
    c_run = run_kth(bag, reference, "Mapping", recorder=recorder, setup=setup)
    if c_run.inflated is None:
        msg = f"{reference}: inflate_map returned no map"
        raise OccugridError(msg)
    written = [
        save_kth_map(e_run.grid, out / "e_map.png"),
        save_kth_map(c_run.grid, out / "c_map.png"),
        save_kth_map(c_run.inflated, out / "c_inflated_map.png"),
    ]
    # the correct map after every scan, as changes (data, never code): check's replay viewer
    replay = out / KTH_REPLAY
    np.savez_compressed(replay, allow_pickle=False, **diff_arrays(recorder))
    written.append(replay)
    if mistakes:
        for name, grid in mistake_maps(
            bag, ReferenceRuns(reference, None, Limits(), setup)
        ).items():
            written.append(save_kth_map(grid, out / MISTAKES_DIR / f"{name}.png"))
    return written


def kth_maps_command(args: argparse.Namespace) -> int:
    return _maps_command(args, "kth", functools.partial(make_kth_maps, setup=kth_setup(args)))


# makes the maps of one job (a bag, or the grader's scenarios) into a folder: (reference, out)
Job = Callable[[Path, Path], list[Path]]


def _maps_command(
    args: argparse.Namespace,
    lab: str,
    make: Callable[[Path, Path, Path], list[Path]],
    extra: dict[str, Job] | None = None,
    *,
    ros: int = 1,
) -> int:
    """Write the correct maps of every bag (ROS 1 `*.bag` files, or with `ros` 2 rosbag2
    folders) and of the `extra` jobs, each into the folder of its name, or (--check) make them
    afresh and compare: .npy files value by value, images pixel by pixel; exit 1 when anything
    differs or is missing."""
    bag_dir = args.bags or paths.bags_dir(lab)
    reference = args.reference or paths.reference_solution(lab)
    out = args.out or paths.correct_maps_dir(lab)
    # the kit's own maps are of its .bag files (ROS 2: its rosbag2 folders); given bags may be
    # either kind
    if ros == 2:
        bag_files = sorted(p for p in bag_dir.iterdir() if (p / "metadata.yaml").is_file())
    elif args.bags:
        bag_files = berkeley_bag_files(bag_dir)
    else:
        bag_files = sorted(bag_dir.glob("*.bag"))
    if not bag_files:
        kind = "rosbag2 folders (with metadata.yaml)" if ros == 2 else ".bag files"
        msg = f"{bag_dir}: no {kind}"
        raise OccugridError(msg)
    jobs: dict[str, Job] = {
        (bag.stem if bag.is_file() else bag.name): functools.partial(make, bag) for bag in bag_files
    }
    for name in set(jobs) & set(extra or {}):
        msg = f"{bag_dir / name}.bag: its maps would share the folder {name}/ with the kit's own"
        raise OccugridError(msg)
    jobs.update(extra or {})
    if not args.check:
        for name, job in jobs.items():
            for path in job(reference, out / name):
                print(f"wrote {path}")
        return 0
    differing = 0
    with tempfile.TemporaryDirectory(prefix="occugrid-maps-") as tmp:
        for name, job in jobs.items():
            for fresh in job(reference, Path(tmp) / name):
                committed = out / name / fresh.relative_to(Path(tmp) / name)
                if fresh.suffix == ".npy":
                    diff, unit = _differing_values(fresh, committed), "values"
                elif fresh.suffix == ".npz":
                    diff, unit = _differing_arrays(fresh, committed), "arrays"
                else:
                    diff, unit = _differing_pixels(fresh, committed), "pixels"
                differing += diff != 0
                state = "missing" if diff < 0 else f"{diff} {unit} differ" if diff else "same"
                print(f"{committed}: {state}")
    return 1 if differing else 0


def _differing_arrays(fresh: Path, committed: Path) -> int:
    """How many arrays of two .npz files differ (-1: the committed file is missing or holds
    other arrays)."""
    if not committed.exists():
        return -1
    with np.load(fresh, allow_pickle=False) as a, np.load(committed, allow_pickle=False) as b:
        if sorted(a.files) != sorted(b.files):
            return -1
        return sum(not np.array_equal(a[name], b[name]) for name in a.files)


def _differing_pixels(fresh: Path, committed: Path) -> int:
    """How many pixels differ (-1: the committed file is missing or of another size)."""
    if not committed.exists():
        return -1
    a, b = load_png(fresh), load_png(committed)
    if a.shape != b.shape:
        return -1
    return int(np.any(a != b, axis=-1).sum())


def make_berkeley_maps(bag: Path, reference: Path, out: Path, *, ros: int = 1) -> list[Path]:
    """Write map.npy, replay.npz (the map after every scan), map.png and fine_map.png of one bag
    into `out`: the ROS 1 node's run, or with `ros` 2 the ROS 2 package's."""
    from grader.berkeley.check import MAP_FILE, REPLAY_FILE  # noqa: PLC0415  # check reads them
    from occugrid.assignments.berkeley import run_berkeley  # noqa: PLC0415  # keeps --help fast
    from occugrid.assignments.berkeley_ros2 import run_berkeley_ros2  # noqa: PLC0415
    from occugrid.sandbox_capture import BerkeleyRecorder  # noqa: PLC0415

    runner = run_berkeley_ros2 if ros == 2 else run_berkeley
    written = []
    for name, overrides in BERKELEY_RUNS.items():
        recorder = BerkeleyRecorder()
        run = runner(bag, reference, overrides=overrides, seed=0, after_scan=recorder.after_scan)
        if run.grid is None:
            msg = f"{reference}: the reference built no map of {bag}"
            raise OccugridError(msg)
        if name == "map":
            out.mkdir(parents=True, exist_ok=True)
            np.save(out / MAP_FILE, run.grid, allow_pickle=False)
            written.append(out / MAP_FILE)
            # the map after every scan, as changes (data, never code): check's replay viewer
            written.append(_save_replay(recorder, out / REPLAY_FILE))
        x_num, y_num = run.grid.shape
        title = f"{bag.name}: P(occupied), {x_num} x {y_num} voxels, every ray"
        written.append(save_berkeley_map(run.grid, out / f"{name}.png", run.bounds, title))
    return written


def _save_replay(recorder: Any, path: Path) -> Path:
    if recorder.stopped:
        msg = f"{path}: recording the reference's map scan by scan stopped: {recorder.stopped}"
        raise OccugridError(msg)
    np.savez_compressed(path, allow_pickle=False, **recorder.arrays())
    return path


def make_scenario_maps(reference: Path, out: Path) -> list[Path]:
    """Write NAME.npy and NAME_replay.npz (the map after every scan) for each of the Berkeley
    grader's targeted scans (checkpoint 2): the
    reference's map of the scan's bag, with the launch file and overrides the grader runs it
    with. A student's self-check compares with these, having no reference to run."""
    from grader.berkeley.check import SCENARIO_REPLAY  # noqa: PLC0415
    from grader.berkeley.grade import BerkeleyInputs  # noqa: PLC0415
    from occugrid.assignments.berkeley import run_berkeley  # noqa: PLC0415
    from occugrid.sandbox_capture import BerkeleyRecorder  # noqa: PLC0415

    written = []
    with tempfile.TemporaryDirectory(prefix="occugrid-scenarios-") as tmp:
        inputs = BerkeleyInputs(Path(tmp))
        for spec in inputs.scenario_specs():
            recorder = BerkeleyRecorder()
            run = run_berkeley(
                spec.bag,
                reference,
                launch=spec.launch,
                overrides=spec.overrides,
                seed=spec.seed,
                after_scan=recorder.after_scan,
            )
            if run.grid is None:
                msg = f"{reference}: the reference built no map of the scenario {spec.name}"
                raise OccugridError(msg)
            out.mkdir(parents=True, exist_ok=True)
            np.save(out / f"{spec.name}.npy", run.grid, allow_pickle=False)
            written.append(out / f"{spec.name}.npy")
            written.append(_save_replay(recorder, out / f"{spec.name}{SCENARIO_REPLAY}"))
    return written


def make_mistake_maps(bags: list[Path], reference: Path, out: Path) -> list[Path]:
    """Write, for each known mistake of the Berkeley grader's hints, the maps its variant of
    the reference makes: `out/NAME/scenarios/SCAN.npy` and `out/NAME/BAG/map.npy`, laid out as
    the correct maps. The self-check names a mistake from them; no code of it ships."""
    from grader.berkeley.check import MAP_FILE, SCENARIO_MAPS  # noqa: PLC0415
    from grader.berkeley.grade import BerkeleyInputs, bag_name  # noqa: PLC0415
    from grader.berkeley.hints import MISTAKES, mistake_package  # noqa: PLC0415
    from occugrid.assignments.berkeley import resolve_package, run_berkeley  # noqa: PLC0415

    written = []
    module = resolve_package(reference).module
    with tempfile.TemporaryDirectory(prefix="occugrid-mistakes-") as tmp:
        inputs = BerkeleyInputs(Path(tmp) / "inputs")
        runs = [(s, Path(SCENARIO_MAPS) / f"{s.name}.npy") for s in inputs.scenario_specs()]
        runs += [(s, Path(bag_name(s.bag)) / MAP_FILE) for s in inputs.bag_specs(bags)]
        for mistake in MISTAKES:
            package = mistake_package(module, mistake, Path(tmp) / mistake)
            for spec, name in runs:
                run = run_berkeley(
                    spec.bag, package, launch=spec.launch, overrides=spec.overrides, seed=spec.seed
                )
                if run.grid is None:
                    msg = f"{mistake}, a variant of {reference}, built no map of {spec.name}"
                    raise OccugridError(msg)
                (out / mistake / name).parent.mkdir(parents=True, exist_ok=True)
                np.save(out / mistake / name, run.grid, allow_pickle=False)
                written.append(out / mistake / name)
    return written


def berkeley_maps_command(args: argparse.Namespace) -> int:
    from grader.berkeley.check import MISTAKE_MAPS, SCENARIO_MAPS  # noqa: PLC0415  # check's

    bags = sorted((args.bags or paths.bags_dir("berkeley")).glob("*.bag"))
    extra = {
        SCENARIO_MAPS: make_scenario_maps,
        MISTAKE_MAPS: functools.partial(make_mistake_maps, bags),
    }
    return _maps_command(args, "berkeley", make_berkeley_maps, extra)


def berkeley_ros2_maps_command(args: argparse.Namespace) -> int:
    make = functools.partial(make_berkeley_maps, ros=2)
    return _maps_command(args, "berkeley_ros2", make, ros=2)


def _differing_values(fresh: Path, committed: Path) -> int:
    """How many values of two .npy maps differ (-1: missing or of another shape)."""
    if not committed.exists():
        return -1
    a = np.load(fresh, allow_pickle=False)
    b = np.load(committed, allow_pickle=False)
    if a.shape != b.shape:
        return -1
    return int(np.count_nonzero(a != b))
