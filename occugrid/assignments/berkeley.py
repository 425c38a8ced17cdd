"""The Berkeley C106A TurtleBot mapping lab: run the lab's ROS node on a bag as roslaunch would.

`run_berkeley` loads the launch file (the submission's `launch/demo.launch`, else the lab's),
applies `name:=value` overrides, puts its parameters on the in-process parameter server, runs
the node's script (`mapping_node.py`) under the launch file's node name (`mapper`) with the bag
replayed into its subscribers, and hands back the node's `OccupancyGrid2d._map`, the last cube
list it published, its log and timings. A submission is the `mapping` package folder or just
its `occupancy_grid_2d.py`; what it lacks comes from the lab's originals (the student
template's package).

It finds the map without the node's help: it imports the submission's `occupancy_grid_2d`
module itself, under that name, before the script does, and wraps the class's `__init__`,
`Initialize`, `SensorCallback` and `Visualize` to note the instances and time the callbacks.

This module runs the solution in the current process; it never grades.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import runpy
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from occugrid import bags, paths
from occugrid.assignments.versions import library_version_note
from occugrid.errors import BagError, LaunchError, NodeError, SubmissionError
from occugrid.msgs import msg_class
from occugrid.recording import ReplayReport, feed_tf, read_for_replay
from occugrid.render import AnimationFrame
from occugrid.ros import SITE_DIR, node
from occugrid.ros.launch import LaunchConfig, LaunchNode, load_launch
from occugrid.ros.tfbuffer import TransformBuffer, TransformException

MODULE = "occupancy_grid_2d"
CLASS = "OccupancyGrid2d"
NODE_SCRIPT = "mapping_node.py"
LAUNCH_FILE = Path("launch") / "demo.launch"
PACKAGE = "mapping"
SCAN_TYPE = "sensor_msgs/msg/LaserScan"
TF_TYPE = "tf2_msgs/msg/TFMessage"
MARKER_TYPE = msg_class("visualization_msgs/msg/Marker")._type  # rospy's names: pkg/Name
TF_MSG_TYPE = msg_class(TF_TYPE)._type
MAX_FRAMES = 80

# Which TODO of the lab's LoadParameters sets each attribute (for the hint on a crash).
_LOAD_PARAMETERS_TODOS = {
    **dict.fromkeys(
        ("_x_num", "_x_min", "_x_max", "_x_res", "_y_num", "_y_min", "_y_max", "_y_res"),
        "Dimensions and bounds",
    ),
    "_sensor_topic": "Topics",
    "_vis_topic": "Topics",
    "_sensor_frame": "Frames",
    "_fixed_frame": "Frames",
}


@dataclass
class Package:
    """The files a run uses: the solution's module, the node script, the launch file, and
    which of them came from the lab's originals."""

    module: Path
    script_dirs: list[Path]
    launch: Path
    root: Path
    borrowed: list[str] = field(default_factory=list)

    def script(self, name: str) -> Path:
        """The node executable `name` (a launch `<node type>`), found as rosrun would: in the
        submission's package first, then in the lab's."""
        for folder in self.script_dirs:
            if (folder / name).is_file():
                return folder / name
        looked = ", ".join(str(d) for d in self.script_dirs)
        msg = f"the launch file runs {name}, which is not in {looked}"
        raise SubmissionError(msg)


@dataclass
class MarkerCubes:
    """The last Marker the node published on its vis topic, as arrays."""

    topic: str
    stamp: int
    frame_id: str
    type: int
    scale: tuple[float, float, float]
    points: np.ndarray  # (N, 3)
    colors: np.ndarray  # (N, 4) RGBA, or (0, 4) when the marker has none


@dataclass
class BerkeleyRun:
    """What one run of the node produced."""

    grid: np.ndarray | None  # the node's _map as float64 (x_num, y_num), None if it built none
    bounds: tuple[float, float, float, float]
    params: dict[str, Any]
    package: Package
    marker: MarkerCubes | None = None
    log: list[node.LogRecord] = field(default_factory=list)
    callback_errors: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    frames: list[AnimationFrame] = field(default_factory=list)
    scans: int = 0
    callback_seconds: float = 0.0  # wall time inside SensorCallback
    callback_cpu_seconds: float = 0.0  # the CPU time of the same (steadier on a busy machine)
    visualize_seconds: float = 0.0
    replay_seconds: float = 0.0
    replay: ReplayReport = field(default_factory=ReplayReport)  # what the replay skipped, why
    # ROS 1: the private names (`x_num`) the node read with a default the launch did not set
    defaulted: dict[str, Any] = field(default_factory=dict)
    # the mapper's private parameters (`x/num` -> 25) as its launch file set them: the grader
    # runs the reference with the same values
    handed: dict[str, Any] = field(default_factory=dict)

    def stats(self) -> dict[str, Any]:
        return {
            "scans": self.scans,
            "replay": self.replay.to_dict(),
            "callback_seconds": round(self.callback_seconds, 6),
            "callback_cpu_seconds": round(self.callback_cpu_seconds, 6),
            "visualize_seconds": round(self.visualize_seconds, 6),
            "replay_seconds": round(self.replay_seconds, 6),
            "callback_errors": len(self.callback_errors),
            "markers": 0 if self.marker is None else len(self.marker.points),
        }

    def log_text(self) -> str:
        """What the replay skipped (lines starting `[REPLAY]`), then the node's log, one record
        per line as rospy prints it."""
        replay = "".join(f"[REPLAY] {line}\n" for line in self.replay.lines())
        node_log = (f"[{r.level}] [{r.stamp / 1e9:.6f}] {r.node}: {r.text}\n" for r in self.log)
        return replay + "".join(node_log)


# -- the submission's files ---------------------------------------------------------------------


def template_package() -> Path:
    """The lab's original package (the student template)."""
    return paths.template_solution("berkeley")


def resolve_package(solution: str | Path | None, launch: str | Path | None = None) -> Package:
    """The files of a run: `solution` is the package folder (with `src/occupancy_grid_2d.py`),
    its `src` folder, or one `.py` file used as `occupancy_grid_2d.py` with everything else from
    the lab; None runs the lab's template."""
    lab = template_package()
    lab_src = lab / "src"
    if solution is None:
        root, module, own = lab, lab_src / f"{MODULE}.py", []
    else:
        solution = Path(solution)
        if solution.is_dir():
            if (solution / "src" / f"{MODULE}.py").is_file():
                root, src = solution, solution / "src"
            elif (solution / f"{MODULE}.py").is_file():
                src = solution
                root = solution.parent if solution.name == "src" else solution
            else:
                msg = (
                    f"{solution}: no src/{MODULE}.py in this folder (give the lab's package "
                    f"folder, its src folder, or the {MODULE}.py file)"
                )
                raise SubmissionError(msg)
            module = src / f"{MODULE}.py"
            own = [d for d in dict.fromkeys((src, root / "scripts", root)) if d.is_dir()]
        elif solution.is_file():
            if solution.suffix != ".py":
                msg = f"{solution}: not a Python file (give the lab's {MODULE}.py)"
                raise SubmissionError(msg)
            root, module, own = lab, solution, []
        else:
            msg = f"{solution}: no such file or folder"
            raise SubmissionError(msg)
    borrowed = []
    if solution is not None and not any((d / NODE_SCRIPT).is_file() for d in own):
        borrowed.append(NODE_SCRIPT)
    if launch is not None:
        launch_file = Path(launch)
        if not launch_file.is_file():
            msg = f"{launch_file}: no such launch file"
            raise LaunchError(msg)
    elif root != lab and (root / LAUNCH_FILE).is_file():
        launch_file = root / LAUNCH_FILE
    else:
        launch_file = lab / LAUNCH_FILE
        if solution is not None:
            borrowed.append(str(LAUNCH_FILE))
    script_dirs = [*own, lab_src]
    return Package(module, script_dirs, launch_file, root, borrowed)


def mapping_node(config: LaunchConfig) -> LaunchNode:
    """The launch file's node that runs mapping_node.py (or its only node)."""
    nodes = [n for n in config.nodes if n.type == NODE_SCRIPT] or config.nodes
    if len(nodes) != 1:
        listing = ", ".join(f"{n.name} ({n.type})" for n in config.nodes) or "none"
        msg = f"{config.files[0]}: cannot tell which node runs the mapper (nodes: {listing})"
        raise LaunchError(msg)
    return nodes[0]


def load_config(package: Package, overrides: Mapping[str, str] | None = None) -> LaunchConfig:
    """The launch file with `overrides`, `$(find mapping)` being the submission's package."""
    return load_launch(package.launch, overrides, packages={PACKAGE: package.root})


# -- the run -----------------------------------------------------------------------------------


@dataclass
class _Probe:
    """What the wrappers around the student's class note while the node runs."""

    instances: list[Any] = field(default_factory=list)
    initialize_results: list[Any] = field(default_factory=list)
    initialize_errors: list[str] = field(default_factory=list)
    scans: int = 0
    callback_seconds: float = 0.0
    callback_cpu_seconds: float = 0.0
    visualize_seconds: float = 0.0
    visualize_depth: int = 0
    after_scan: Callable[[Any, Any], None] | None = None
    on_initialize: Callable[[Any, Any, BaseException | None], None] | None = None
    on_first_callback: Callable[[], None] | None = None


def run_berkeley(
    bag: str | Path,
    solution: str | Path | None = None,
    *,
    launch: str | Path | None = None,
    overrides: Mapping[str, str] | None = None,
    seed: int | None = 0,
    animate: bool = False,
    max_frames: int = MAX_FRAMES,
    on_initialize: Callable[[Any, Any, BaseException | None], None] | None = None,
    on_first_callback: Callable[[], None] | None = None,
    aliases: Mapping[str, str] | None = None,
    without: str | None = None,
    after_scan: Callable[[Any, Any], None] | None = None,
) -> BerkeleyRun:
    """Run the lab's node on `bag` as `roslaunch mapping demo.launch name:=value ...` would.
    `aliases` (a private name the node reads -> the launch's private name, without `~`) put a
    launch parameter's value under a second name as well (the grader's way to measure a node's
    map when it reads a name the launch does not set). `without` (a private name, without `~`)
    is left off the parameter server as if the launch file had no `<param>` for it (the
    grader's `missing/*` runs of a package's own launch file).

    `seed` seeds numpy's global generator first (the lab's random_downsample draws from it;
    None leaves it alone). With `animate`, up to `max_frames` frames of the map building are
    kept. `on_initialize(instance, result, error)` is called when the class's `Initialize`
    returns (`error` None) or raises (`result` None), before the node goes on;
    `on_first_callback()` when the first SensorCallback returned or raised, and
    `after_scan(instance, scan)` after every SensorCallback (returned or raised). Raises
    `NodeError` when the node crashes or exits with an error status (the partial run is its
    `run` attribute), `SubmissionError` / `LaunchError` / `BagError` for bad input.
    """
    started = time.perf_counter()
    bag = Path(bag)
    package = resolve_package(solution, launch)
    config = load_config(package, overrides)
    launch_node = mapping_node(config)
    private = node.canonicalize(launch_node.name) + "/"
    if without is not None:
        config.params.pop(private + without, None)
    script = package.script(launch_node.type)
    records, replay = _bag_records(bag, config, launch_node)

    master = node.reset()
    master.params.update(config.params)
    for own, name in (aliases or {}).items():
        if private + name in config.params:
            master.params.set(private + own, config.params[private + name])
    master.configure_node(launch_node.name, remaps=dict(launch_node.remaps))
    master.record_published = False  # a cube list per scan is large: keep only the last one
    run = BerkeleyRun(
        grid=None, bounds=_param_bounds(config.params, launch_node.name), params=config.params,
        package=package, replay=replay,
        handed={k[len(private) :]: v for k, v in config.params.items() if k.startswith(private)},
    )  # fmt: skip
    markers: dict[str, tuple[int, Any, list[Any], list[Any]]] = {}
    master.add_publish_listener(marker_listener(markers))
    probe = _Probe(on_initialize=on_initialize, on_first_callback=on_first_callback)
    if animate:
        scans = _resolved_param(config.params, launch_node, "topics/sensor")
        frames = (_private(config.params, launch_node, "frames/fixed"),
                  _private(config.params, launch_node, "frames/sensor"))  # fmt: skip
        probe.after_scan = frame_recorder(
            master, run=run, sensor_topic=scans, frames=frames, records=records,
            max_frames=max_frames,
        )  # fmt: skip
    probe.after_scan = both_hooks(probe.after_scan, after_scan)
    master.replay(records)
    np_state = np.random.get_state()
    if seed is not None:
        np.random.seed(seed)
    saved_path, saved_argv = list(sys.path), list(sys.argv)
    before = set(sys.modules)
    try:
        sys.path[:0] = [str(script.parent), str(package.module.parent), SITE_DIR]
        module = _import_module(package.module)
        _instrument(module, package.module, probe)
        sys.argv = [str(script), *launch_node.argv()]
        status = _run_script(script, package, run)
    finally:
        master.shutdown("end of replay")
        sys.path[:], sys.argv[:] = saved_path, saved_argv
        for name in set(sys.modules) - before:
            if name == MODULE or _is_student_module(sys.modules[name], package):
                del sys.modules[name]
        if seed is not None:
            np.random.set_state(np_state)
        run.log = list(master.log)
        run.defaulted = {
            k[len(private) :]: v for k, v in master.defaulted.items() if k.startswith(private)
        }
        run.callback_errors = list(master.callback_errors)
        run.scans = probe.scans
        run.callback_seconds = probe.callback_seconds
        run.callback_cpu_seconds = probe.callback_cpu_seconds
        run.visualize_seconds = probe.visualize_seconds
        run.replay_seconds = time.perf_counter() - started
    if status not in (0, None):
        raise _exit_error(status, script, probe, run)
    _collect(run, probe=probe, markers=markers, config=config, launch_node=launch_node)
    return run


def both_hooks(
    first: Callable[[Any, Any], None] | None, second: Callable[[Any, Any], None] | None
) -> Callable[[Any, Any], None] | None:
    """One after-scan hook calling `first`, then `second` (either may be None)."""
    if first is None or second is None:
        return first or second

    def hooks(owner: Any, scan: Any) -> None:
        first(owner, scan)
        second(owner, scan)

    return hooks


def marker_listener(
    markers: dict[str, tuple[int, Any, list[Any], list[Any]]],
) -> Callable[[str, int, Any], None]:
    """A publish listener keeping, per topic, the last Marker published: its time, the message
    and copies of its point and colour lists."""

    def on_publish(topic: str, stamp: int, msg: Any) -> None:
        # the client library serializes at publish; the lists are copied now so that a node
        # appending to them later does not change what was published (their objects are not)
        if node.type_name(msg) == MARKER_TYPE:
            markers[topic] = (stamp, msg, list(msg.points), list(msg.colors))

    return on_publish


def _bag_records(
    bag: Path, config: LaunchConfig, launch_node: LaunchNode
) -> tuple[list[Any], ReplayReport]:
    """The bag's messages of the types the kit knows, in time order, without malformed scans,
    after checking it has the node's scans and /tf; and the report of what was skipped."""
    present = bags.topics(bag)
    sensor = _resolved_param(config.params, launch_node, "topics/sensor")
    wanted = {"/tf": TF_TYPE}
    if isinstance(sensor, str):
        wanted[sensor] = SCAN_TYPE
    for topic, msgtype in wanted.items():
        if topic not in present:
            listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(present.items())) or "none"
            msg = f"{bag}: topic {topic} is missing (the node needs it); the bag has: {listing}"
            raise BagError(msg)
        if present[topic] != msgtype:
            msg = f"{bag}: topic {topic} carries {present[topic]}, the node needs {msgtype}"
            raise BagError(msg)
    return read_for_replay(bag)


def _private(params: Mapping[str, Any], launch_node: LaunchNode, key: str) -> Any:
    return params.get(node.canonicalize(f"{launch_node.name}/{key}"))


def _resolved_param(params: Mapping[str, Any], launch_node: LaunchNode, key: str) -> Any:
    """A private topic parameter resolved as the node would resolve it (remaps applied)."""
    value = _private(params, launch_node, key)
    if not isinstance(value, str) or not value:
        return value
    remaps = {
        node.resolve(src, launch_node.name): node.resolve(dst, launch_node.name)
        for src, dst in launch_node.remaps
    }
    return node.resolve(value, launch_node.name, remaps)


def _param_bounds(params: Mapping[str, Any], name: str) -> tuple[float, float, float, float]:
    values = []
    for key in ("x/min", "x/max", "y/min", "y/max"):
        value = params.get(node.canonicalize(f"{name}/{key}"))
        values.append(float(value) if isinstance(value, int | float) else math.nan)
    return (values[0], values[1], values[2], values[3])


def _import_module(path: Path) -> ModuleType:
    """The submission's module, imported under the lab's name so the script's import finds it."""
    spec = importlib.util.spec_from_file_location(MODULE, path)
    if spec is None or spec.loader is None:
        msg = f"{path}: cannot be imported as a Python module"
        raise SubmissionError(msg)
    module = importlib.util.module_from_spec(spec)
    sys.modules[MODULE] = module
    try:
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        msg = f"{path}:{exc.lineno}: syntax error: {exc.msg}"
        raise SubmissionError(msg) from exc
    except Exception as exc:
        msg = f"importing {path.name} failed: {_where(exc, [path])}{library_version_note(exc)}"
        raise SubmissionError(msg) from exc
    return module


LAB_METHODS = ("Initialize", "SensorCallback", "Visualize")
"""The lab class's methods the run wraps: its initializer, scan callback and visualizer."""


def _instrument(
    module: ModuleType, path: Path, probe: _Probe, methods: tuple[str, str, str] = LAB_METHODS
) -> None:
    """Wrap the lab class's `methods` (by default its Initialize, SensorCallback and Visualize)
    to note its instances, the initializer's result and the time in the callback and the
    visualizer."""
    initialize_name, callback_name, visualize_name = methods
    cls = getattr(module, CLASS, None)
    if not isinstance(cls, type):
        msg = f"{path}: no class {CLASS} (the lab's file defines class {CLASS})"
        raise SubmissionError(msg)
    init = cls.__init__

    @functools.wraps(init)
    def noted_init(self: Any, *args: Any, **kwargs: Any) -> None:
        probe.instances.append(self)
        init(self, *args, **kwargs)

    cls.__init__ = noted_init  # type: ignore[misc]
    initialize = getattr(cls, initialize_name, None)
    if callable(initialize):

        @functools.wraps(initialize)
        def Initialize(self: Any, *args: Any, **kwargs: Any) -> Any:
            master = node.current()
            first = len(master.log)
            try:
                result = initialize(self, *args, **kwargs)
            except BaseException as exc:
                if probe.on_initialize is not None:
                    probe.on_initialize(self, None, exc)
                raise
            probe.initialize_results.append(result)
            probe.initialize_errors = [
                r.text for r in master.log[first:] if r.level in ("ERROR", "FATAL")
            ]
            if probe.on_initialize is not None:
                probe.on_initialize(self, result, None)
            return result

        setattr(cls, initialize_name, Initialize)
    callback = getattr(cls, callback_name, None)
    if callable(callback):

        @functools.wraps(callback)
        def SensorCallback(self: Any, msg: Any, *args: Any, **kwargs: Any) -> Any:
            probe.scans += 1
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return callback(self, msg, *args, **kwargs)
            finally:
                probe.callback_seconds += time.perf_counter() - t0
                probe.callback_cpu_seconds += time.thread_time() - c0
                if probe.scans == 1 and probe.on_first_callback is not None:
                    probe.on_first_callback()
                if probe.after_scan is not None:
                    probe.after_scan(self, msg)

        setattr(cls, callback_name, SensorCallback)
    visualize = getattr(cls, visualize_name, None)
    if callable(visualize):

        @functools.wraps(visualize)
        def Visualize(self: Any, *args: Any, **kwargs: Any) -> Any:
            probe.visualize_depth += 1
            t0 = time.perf_counter()
            try:
                return visualize(self, *args, **kwargs)
            finally:
                probe.visualize_depth -= 1
                if probe.visualize_depth == 0:
                    probe.visualize_seconds += time.perf_counter() - t0

        setattr(cls, visualize_name, Visualize)


def _run_script(script: Path, package: Package, run: BerkeleyRun) -> Any:
    """Run the node's script as __main__; its exit status (None when it just returned)."""
    try:
        runpy.run_path(str(script), run_name="__main__")
    except SystemExit as exc:
        return exc.code
    except node.ROSInterruptException:
        return None
    except Exception as exc:
        files = [package.module, script]
        text = f"the node crashed: {_where(exc, files)}{_hint(exc)}{library_version_note(exc)}"
        error = NodeError(text)
        error.run = run  # type: ignore[attr-defined]
        raise error from exc
    return None


def _exit_error(status: Any, script: Path, probe: _Probe, run: BerkeleyRun) -> NodeError:
    text = f"{script.name}: the node exited with status {status}"
    if probe.initialize_results and not probe.initialize_results[-1]:
        text += f" because {CLASS}.Initialize() returned {probe.initialize_results[-1]!r}"
        errors = probe.initialize_errors
        if errors:
            shown = [errors[0]] if len(errors) == 1 else [errors[0], errors[-1]]
            text += "; its error log: " + " / ".join(repr(e) for e in dict.fromkeys(shown))
    else:
        errors = [r.text for r in run.log if r.level in ("ERROR", "FATAL")]
        if errors:
            text += f"; its last error: {errors[-1]!r}"
    error = NodeError(text)
    error.run = run  # type: ignore[attr-defined]
    return error


def _where(exc: BaseException, files: Iterable[Path]) -> str:
    """'file:line in function: Type: message' at the deepest frame in the submission's files
    (else the deepest frame of all)."""
    wanted = {str(Path(f).resolve()) for f in files}
    frames = traceback.extract_tb(exc.__traceback__)
    inside = [f for f in frames if str(Path(f.filename).resolve()) in wanted]
    text = f"{type(exc).__name__}: {exc}".splitlines()[0]
    if not (inside or frames):
        return text
    frame = (inside or frames)[-1]
    return f"{frame.filename}:{frame.lineno} in {frame.name}: {text}"


def _hint(exc: BaseException) -> str:
    """What to do about an attribute the lab's LoadParameters TODOs set."""
    name = getattr(exc, "name", None)
    if isinstance(exc, AttributeError) and name in _LOAD_PARAMETERS_TODOS:
        todo = _LOAD_PARAMETERS_TODOS[name]
        return f" (fill the TODOs in LoadParameters: self.{name} is set under '{todo}')"
    return ""


def _is_student_module(module: ModuleType | None, package: Package) -> bool:
    filename = getattr(module, "__file__", None)
    if not filename:
        return False
    folders = {package.module.parent.resolve(), *(d.resolve() for d in package.script_dirs)}
    return Path(filename).resolve().parent in folders


def _collect(
    run: BerkeleyRun,
    *,
    probe: _Probe,
    markers: Mapping[str, tuple[int, Any, list[Any], list[Any]]],
    config: LaunchConfig,
    launch_node: LaunchNode,
) -> None:
    """The node's map, bounds and last cube list, with notes on anything odd."""
    expected = tuple(_private(config.params, launch_node, f"{a}/num") for a in ("x", "y"))
    collect_grid(run, probe, expected, "the launch file's x/num, y/num")
    collect_marker(run, markers, _resolved_param(config.params, launch_node, "topics/vis"))
    errors = run.callback_errors
    if errors:
        run.notes.append(
            f"{len(errors)} callback(s) raised an exception; the first: "
            f"{_last_line_of_traceback(errors[0])}"
        )


def collect_grid(
    run: BerkeleyRun,
    probe: _Probe,
    expected: tuple[Any, ...],
    named: str,
    maker: str = "Initialize",
) -> None:
    """The last lab object's `_map` (and its bounds) into `run`, with a note when it has none
    (`maker` says which method sets it) or its shape is not the `expected` one (`named` says
    where that comes from)."""
    built = [obj for obj in probe.instances if hasattr(obj, "_map")]
    if not probe.instances:
        run.notes.append(f"the node never built an {CLASS}")
        return
    if not built:
        run.notes.append(f"the {CLASS} has no _map ({maker} sets self._map)")
        return
    owner = built[-1]
    try:
        grid = np.array(owner._map, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        msg = f"{CLASS}._map is not an array of numbers ({exc})"
        raise SubmissionError(msg) from exc
    if grid.ndim != 2:
        msg = f"{CLASS}._map must be 2-D (x_num, y_num), got shape {grid.shape}"
        raise SubmissionError(msg)
    run.grid = grid
    if grid.shape != expected:
        run.notes.append(f"the map's shape is {grid.shape}, {named} are {expected}")
    bounds = [getattr(owner, f"_{k}", None) for k in ("x_min", "x_max", "y_min", "y_max")]
    if all(isinstance(b, int | float) for b in bounds):
        run.bounds = (float(bounds[0]), float(bounds[1]), float(bounds[2]), float(bounds[3]))
    if not all(math.isfinite(b) for b in run.bounds) or not (
        run.bounds[0] < run.bounds[1] and run.bounds[2] < run.bounds[3]
    ):
        run.bounds = (0.0, float(grid.shape[0]), 0.0, float(grid.shape[1]))


def collect_marker(
    run: BerkeleyRun, markers: Mapping[str, tuple[int, Any, list[Any], list[Any]]], vis: Any
) -> None:
    """The last Marker on the vis topic `vis` (else on the last topic one went to) into `run`."""
    topic = vis if vis in markers else next(reversed(markers), None)
    if topic is not None:
        stamp, msg, points, colors = markers[topic]
        run.marker = _marker_cubes(topic, stamp, msg, points, colors)
    elif run.grid is not None:
        run.notes.append(f"the node published no Marker (on {vis})")


def _last_line_of_traceback(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    where = next((ln for ln in reversed(lines) if ln.startswith("File ")), "")
    return f"{where}: {lines[-1]}" if where else lines[-1]


def _marker_cubes(topic: str, stamp: int, msg: Any, points: list[Any], colors: list[Any]) -> Any:
    xyz = np.array([(p.x, p.y, p.z) for p in points], dtype=np.float64).reshape(-1, 3)
    rgba = np.array([(c.r, c.g, c.b, c.a) for c in colors], dtype=np.float64).reshape(-1, 4)
    q, t = msg.pose.orientation, msg.pose.position
    if q.x or q.y or q.z or q.w:
        # the marker's pose places its points; RViz treats an all-zero quaternion as identity
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        c, s = math.cos(yaw), math.sin(yaw)
        xyz[:, :2] = xyz[:, :2] @ np.array([[c, s], [-s, c]])
    xyz += (t.x, t.y, t.z)
    if len(rgba) != len(xyz):
        colour = (msg.color.r, msg.color.g, msg.color.b, msg.color.a)
        rgba = np.tile(np.array(colour, dtype=np.float64), (len(xyz), 1))
    scale = (float(msg.scale.x), float(msg.scale.y), float(msg.scale.z))
    return MarkerCubes(topic, stamp, msg.header.frame_id, int(msg.type), scale, xyz, rgba)


# -- animation ---------------------------------------------------------------------------------


def stamp_ns(stamp: Any) -> int:
    """Integer nanoseconds of a ROS 1 (`to_nsec`) or ROS 2 (`sec`, `nanosec`) message time."""
    if hasattr(stamp, "to_nsec"):
        return int(stamp.to_nsec())
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def frame_recorder(
    master: node.Master,
    *,
    run: BerkeleyRun,
    sensor_topic: Any,
    frames: tuple[Any, Any],
    records: list[Any],
    max_frames: int,
) -> Callable[[Any, Any], None]:
    """A hook called after each scan callback that keeps every k-th map (at most `max_frames`)
    with the sensor's pose, from the runner's own TF buffer, and the scan's points. The pose is
    looked up between the node's `_fixed_frame` and `_sensor_frame`, else `frames` (the
    launch's fixed and sensor frame)."""
    total = sum(1 for r in records if r.topic == sensor_topic) or 1
    stride = max(1, math.ceil(total / max(1, max_frames)))
    tf = TransformBuffer()
    start = records[0].timestamp if records else 0

    master.subscribe("/tf", TF_MSG_TYPE, lambda m: feed_tf(tf, m, False))
    master.subscribe("/tf_static", TF_MSG_TYPE, lambda m: feed_tf(tf, m, True))
    count = 0

    def after_scan(owner: Any, scan: Any) -> None:
        nonlocal count
        count += 1
        if (count - 1) % stride and count != total:
            return
        grid = getattr(owner, "_map", None)
        if grid is None:
            return
        fixed = getattr(owner, "_fixed_frame", None) or frames[0]
        frame = getattr(owner, "_sensor_frame", None) or frames[1]
        pose = None
        points = np.zeros((0, 2))
        try:
            value = tf.lookup(str(fixed), str(frame), 0)
        except (TransformException, TypeError, ValueError):
            value = None
        if value is not None:
            x, y = float(value.translation[0]), float(value.translation[1])
            qx, qy, qz, qw = (float(v) for v in value.rotation)
            yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
            pose = (x, y, yaw)
            ranges = np.asarray(scan.ranges, dtype=np.float64)
            idx = np.arange(ranges.size)
            ok = np.isfinite(ranges) & (ranges >= scan.range_min) & (ranges <= scan.range_max)
            angles = yaw + scan.angle_min + idx[ok] * scan.angle_increment
            points = np.stack([x + ranges[ok] * np.cos(angles), y + ranges[ok] * np.sin(angles)], 1)
        run.frames.append(
            AnimationFrame(
                np.array(grid, dtype=np.float64), (master.now - start) / 1e9, pose, points
            )
        )

    return after_scan
