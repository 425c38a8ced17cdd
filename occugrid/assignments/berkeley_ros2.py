"""The Berkeley C106A mapping lab in its ROS 2 form: run the node as `ros2 launch` would.

`run_berkeley_ros2` resolves the submission's ament_python package (occugrid.assignments.
ros2_package), loads its launch file with `name:=value` overrides (occugrid.ros.launch_ros2),
and runs the launch's node: the console_scripts entry point (`mapping_node =
mapping.mapping_node:main`) called with the command line launch_ros gives the executable
(`--ros-args -r __node:=mapper --params-file ...`), the bag replayed into its subscriptions on
the ROS 2 graph (occugrid.ros.graph_ros2). It hands back what the ROS 1 form does (the node's
`OccupancyGrid2d._map`, its last cube list, its log, timings) and, beside the node and never
changing what it does, the launch parameters the node never declared (rclpy ignores them: the
node runs on its defaults, the commonest real mistake) and the declared ones the launch never set.

`run_ros2_node` is the run itself, for a node, command line and parameters given directly.

It finds the map without the node's help: it imports `mapping.occupancy_grid_2d` itself before
the entry point does, and wraps the class's `__init__`, `load_parameters`, `sensor_callback` and
`visualize` to note the instances and time the callbacks.

This module runs the solution in the current process; it never grades.
"""

from __future__ import annotations

import importlib
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from occugrid import bags, msgs_ros2
from occugrid.assignments.berkeley import (
    CLASS,
    SCAN_TYPE,
    TF_TYPE,
    BerkeleyRun,
    _instrument,
    _Probe,
    _where,
    both_hooks,
    collect_grid,
    collect_marker,
    frame_recorder,
    marker_listener,
)
from occugrid.assignments.ros2_package import import_mapping, resolve_ros2_package
from occugrid.assignments.versions import library_version_note
from occugrid.errors import BagError, LaunchError, NodeError, SubmissionError
from occugrid.recording import ReplayReport, read_for_replay
from occugrid.ros import SITE_DIR, SITE_DIR_ROS2, graph_ros2, node
from occugrid.ros.launch_description import yaml_text
from occugrid.ros.launch_ros2 import load_launch_ros2
from occugrid.ros.tfbuffer import TransformBuffer

PACKAGE = "mapping"
MODULE = f"{PACKAGE}.occupancy_grid_2d"
LAB_METHODS = ("load_parameters", "sensor_callback", "visualize")
MAX_FRAMES = 80
_KIT = "occugrid"  # the logger name of the kit's own lines in node.log


@dataclass
class Ros2Run(BerkeleyRun):
    """What one run of the ROS 2 node produced; `params` are the launch's (full name ->
    value). `undeclared` are launch parameters the node never declared, `unset` declared
    parameters the launch never set, with the value the node used; `declared` every parameter
    the node declared (but rclpy's own `use_sim_time`), with its value and its rclpy type
    (`INTEGER`, `DOUBLE`, ...)."""

    executable: str = ""
    launch: Path | None = None
    undeclared: list[str] = field(default_factory=list)
    unset: dict[str, Any] = field(default_factory=dict)
    declared: dict[str, tuple[Any, str]] = field(default_factory=dict)

    def stats(self) -> dict[str, Any]:
        return super().stats() | {
            "ros": 2,
            "launch_parameters_not_declared": self.undeclared,
            "declared_parameters_not_in_launch": sorted(self.unset),
        }

    def log_text(self) -> str:
        """What the replay skipped (lines starting `[REPLAY]`, as in the ROS 1 form), the node's
        log as rcutils prints it, then the kit's lines about the parameters."""
        lines = [f"[REPLAY] {line}" for line in self.replay.lines()]
        lines += [_console(r) for r in self.log]
        lines += [f"[WARN] [{_KIT}]: {text}" for text in self.parameter_notes()]
        return "".join(f"{line}\n" for line in lines)

    def parameter_notes(self) -> list[str]:
        """One line per launch parameter the node ignored, and per declared one the launch
        left at the node's default."""
        where = f" ({self.launch.name})" if self.launch is not None else ""
        notes = [
            f"the launch file{where} sets parameter '{name}' = {self.params[name]!r}, which the "
            "node never declares: rclpy ignores it (declare it under this name to use it)"
            for name in self.undeclared
        ]
        notes += [
            f"the node declares parameter '{name}', which the launch file{where} does not set: "
            f"it ran with its default {value!r}"
            for name, value in self.unset.items()
        ]
        return notes


def _console(record: node.LogRecord) -> str:
    secs, nsecs = divmod(record.stamp, 1_000_000_000)
    return f"[{record.level}] [{secs}.{nsecs:09d}] [{record.node}]: {record.text}"


# -- the submission ------------------------------------------------------------------------------


def run_berkeley_ros2(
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
    after_scan: Callable[[Any, Any], None] | None = None,
) -> Ros2Run:
    """Run the lab's ROS 2 node on `bag` as `ros2 launch mapping demo.launch.xml name:=value`
    would: the submission's package (None: the lab's), its launch file (or `launch`), the
    launch's node run through its console_scripts entry point. `aliases` (the node's name ->
    the launch's) hand a launch parameter's value under a second name as well, as `-p` after
    the launch's own arguments (the grader's way to measure a node's map when it declares a
    name the launch does not pass). `on_initialize(instance,
    result, error)` is called when the class's `load_parameters` returns or raises,
    `on_first_callback()` when its first `sensor_callback` returned or raised, and
    `after_scan(instance, scan)` after every `sensor_callback`. Raises
    `NodeError` when the node crashes or exits with an error status (the partial run is its
    `run` attribute), `SubmissionError` / `LaunchError` / `BagError` for bad input."""
    package = resolve_ros2_package(None if solution is None else Path(solution))
    # the package's own demo.launch.xml, else its demo.launch.py, else the lab's: a Python
    # launch file runs here, in the run's (sandboxed) process, as the node does
    own_name = package.own_launch_name()
    launch_file = Path(launch) if launch is not None else package.find_launch(own_name)
    if not launch_file.is_file():
        msg = f"{launch_file}: no such launch file"
        raise LaunchError(msg)
    own = launch is None and launch_file.resolve().is_relative_to(package.root.resolve())
    config = load_launch_ros2(
        launch_file,
        dict(overrides or {}),
        {package.name: package.root},
        within=package.root if own else None,  # a package's own launch includes its own files
    )
    nodes = [n for n in config.nodes if n.package == package.name] or config.nodes
    if len(nodes) != 1:
        listing = ", ".join(f"{n.name} ({n.package} {n.executable})" for n in config.nodes)
        msg = f"{launch_file}: cannot tell which node runs the mapper (nodes: {listing or 'none'})"
        raise LaunchError(msg)
    launch_node = nodes[0]
    entry = package.entry_point(launch_node.executable)
    argv = [launch_node.executable, *launch_node.ros_argv()]
    also = [
        arg
        for own, name in (aliases or {}).items()
        if name in launch_node.parameters
        for arg in ("-p", f"{own}:={yaml_text(launch_node.parameters[name])}")
    ]
    argv += ["--ros-args", *also] if also else []
    run = run_ros2_node(
        bag,
        python_paths=package.python_paths,
        entry=entry,
        argv=argv,
        params=launch_node.parameters,
        prepare=lambda: import_mapping(package),
        seed=seed,
        animate=animate,
        max_frames=max_frames,
        on_initialize=on_initialize,
        on_first_callback=on_first_callback,
        after_scan=after_scan,
    )
    run.launch = launch_file
    run.package = package  # type: ignore[assignment]  # the ROS 2 package, for the report
    return run


# -- the run -------------------------------------------------------------------------------------


def run_ros2_node(
    bag: str | Path,
    *,
    python_paths: Sequence[Path],
    entry: tuple[str, str],
    argv: Sequence[str],
    params: Mapping[str, Any],
    prepare: Callable[[], Any] | None = None,
    seed: int | None = 0,
    animate: bool = False,
    max_frames: int = MAX_FRAMES,
    on_initialize: Callable[[Any, Any, BaseException | None], None] | None = None,
    on_first_callback: Callable[[], None] | None = None,
    after_scan: Callable[[Any, Any], None] | None = None,
) -> Ros2Run:
    """Run `entry` (module, function) with `sys.argv = argv` and `python_paths` first on
    sys.path, on the bag; `params` are the launch's parameters (for the bag checks and the
    report). `prepare()` runs first in the node's process (it imports the package `mapping` as
    the submission lays it out). `seed` seeds numpy's global generator first (None leaves it
    alone)."""
    started = time.perf_counter()
    bag = Path(bag)
    records, replay = _bag_records(bag, params)
    graph = graph_ros2.reset()
    graph.record_published = False  # a cube list per scan is large: keep only the last one
    run = Ros2Run(
        grid=None, bounds=_bounds(params), params=dict(params), package=None,  # type: ignore[arg-type]
        executable=argv[0] if argv else "", replay=replay,
    )  # fmt: skip
    markers: dict[str, tuple[int, Any, list[Any], list[Any]]] = {}
    graph.add_publish_listener(marker_listener(markers))
    probe = _Probe(on_initialize=on_initialize, on_first_callback=on_first_callback)
    if animate:
        frames = (params.get("frames/fixed"), params.get("frames/sensor"))
        probe.after_scan = frame_recorder(
            graph, run=run, sensor_topic=_scan_topic(params), frames=frames, records=records,
            max_frames=max_frames,
        )  # fmt: skip
    probe.after_scan = both_hooks(probe.after_scan, after_scan)
    graph.replay(records)
    np_state = np.random.get_state()
    if seed is not None:
        np.random.seed(seed)
    failure: BaseException | None = None
    try:
        with ros2_process(python_paths, argv):
            if prepare is not None:
                _guarded_import(prepare)
            function = _entry_function(entry, probe)
            try:
                status = _call(function)
            except Exception as exc:  # the node's own crash: rclpy would print it and exit 1
                failure = exc
                status = 1
                _log_traceback(graph, run.executable, exc)
    finally:
        graph.shutdown("end of replay")
        if seed is not None:
            np.random.set_state(np_state)
        run.log = list(graph.log)
        run.callback_errors = list(graph.callback_errors)
        run.scans = probe.scans
        run.callback_seconds = probe.callback_seconds
        run.callback_cpu_seconds = probe.callback_cpu_seconds
        run.visualize_seconds = probe.visualize_seconds
        run.replay_seconds = time.perf_counter() - started
    _parameter_report(run, graph, params)
    run.notes += _subscription_notes(graph, records, bags.offered_qos(bag))
    if failure is not None or status not in (0, None):
        raise _node_error(run, failure, status, in_callback=graph.callback_raised)
    collect_grid(run, probe, (params.get("x/num"), params.get("y/num")),
                 "the launch file's x/num, y/num",
                 "__init__, once load_parameters and register_callbacks return True,")  # fmt: skip
    collect_marker(run, markers, params.get("topics/vis"))
    errors = [r.text for r in run.log if r.level in ("ERROR", "FATAL")]
    if probe.instances and run.grid is None and errors:
        run.notes.append(f"the node's first error: {errors[0]!r}")
    return run


def _bag_records(
    bag: Path, params: Mapping[str, Any]
) -> tuple[list[bags.BagMessage], ReplayReport]:
    """The bag's messages in their ROS 2 form (the types the kit knows, without malformed
    scans), every /tf_static first (at the bag's first time: the node knows the static frames
    before its first scan), after checking the bag has the scans, /tf and a TF path between the
    launch's fixed and sensor frames; and the report of what the replay skipped."""
    present = bags.topics(bag)
    scans = _scan_topic(params)
    listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(present.items())) or "none"
    for topic, msgtype in {"/tf": TF_TYPE, scans: SCAN_TYPE}.items():
        if topic not in present:
            msg = f"{bag}: topic {topic} is missing (the node needs it); the bag has: {listing}"
            raise BagError(msg)
        if present[topic] != msgtype:
            msg = f"{bag}: topic {topic} carries {present[topic]}, the node needs {msgtype}"
            raise BagError(msg)
    records, report = read_for_replay(bag, convert=msgs_ros2.from_rosbags)
    start = records[0].timestamp if records else 0
    static = [r for r in records if r.topic == "/tf_static"]
    ordered = [bags.BagMessage(r.topic, start, r.msgtype, r.msg) for r in static]
    ordered += [r for r in records if r.topic != "/tf_static"]
    _check_tf_path(bag, ordered, params)
    return ordered, report


def _scan_topic(params: Mapping[str, Any]) -> str:
    topic = params.get("topics/sensor")
    return topic if isinstance(topic, str) and topic.startswith("/") else "/scan"


def _check_tf_path(bag: Path, records: list[bags.BagMessage], params: Mapping[str, Any]) -> None:
    """BagError when the bag's transforms never connect the launch's fixed and sensor frames."""
    fixed, sensor = params.get("frames/fixed"), params.get("frames/sensor")
    if not (isinstance(fixed, str) and isinstance(sensor, str) and fixed and sensor):
        return
    tf = TransformBuffer()
    links: set[tuple[str, str]] = set()
    for record in records:
        if record.topic not in ("/tf", "/tf_static"):
            continue
        for t in record.msg.transforms:
            link = (t.header.frame_id, t.child_frame_id)
            if link in links:  # the tree's shape is all this asks: each link once
                continue
            links.add(link)
            tr, q = t.transform.translation, t.transform.rotation
            tf.set_transform(*link, 0, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w), static=True)
    # a leading slash is the node's error (tf2 refuses it at every lookup), not the bag's
    ok, _ = tf.can_transform(fixed.lstrip("/"), sensor.lstrip("/"), 0)
    if not ok:
        frames = ", ".join(tf.frames()) or "none"
        msg = (
            f"{bag}: no TF path between the fixed frame {fixed!r} and the sensor frame "
            f"{sensor!r} (the bag's frames: {frames})"
        )
        raise BagError(msg)


def _bounds(params: Mapping[str, Any]) -> tuple[float, float, float, float]:
    values = [params.get(k) for k in ("x/min", "x/max", "y/min", "y/max")]
    floats = [float(v) if isinstance(v, int | float) else float("nan") for v in values]
    return (floats[0], floats[1], floats[2], floats[3])


@contextmanager
def ros2_process(python_paths: Sequence[Path], argv: Sequence[str]) -> Iterator[None]:
    """sys.path, sys.argv and sys.modules as the node's own process has them: the package's
    paths and the ROS 2 site first, no ROS 1 stand-in or earlier run's module in sight; all of
    it restored afterwards."""
    saved_path, saved_argv = list(sys.path), list(sys.argv)
    sites = (str(Path(SITE_DIR).resolve()), str(Path(SITE_DIR_ROS2).resolve()))
    stashed = {
        name: module
        for name, module in sys.modules.items()
        if _is_under(module, sites) or name == PACKAGE or name.startswith(f"{PACKAGE}.")
    }
    for name in stashed:
        del sys.modules[name]
    before = set(sys.modules)
    sys.path[:0] = [*(str(p) for p in python_paths), SITE_DIR_ROS2]
    sys.argv = list(argv)
    own = (*sites, *(str(Path(p).resolve()) for p in python_paths))
    try:
        yield
    finally:
        sys.path[:], sys.argv[:] = saved_path, saved_argv
        for name in set(sys.modules) - before:  # the node's and the stand-ins' (libraries stay)
            if _is_under(sys.modules[name], own) or name.split(".")[0] == PACKAGE:
                del sys.modules[name]
        sys.modules.update(stashed)


def _is_under(module: ModuleType | None, folders: tuple[str, ...]) -> bool:
    filename = getattr(module, "__file__", None)
    return bool(filename) and str(Path(filename).resolve()).startswith(folders)


def _entry_function(entry: tuple[str, str], probe: _Probe) -> Callable[[], Any]:
    """The entry point's function, after importing and instrumenting the lab's module."""
    module_name, function_name = entry
    lab = _import(MODULE, optional=True)
    if lab is not None:
        _instrument(lab, Path(lab.__file__ or MODULE), probe, LAB_METHODS)
    module = _import(module_name, optional=False)
    assert module is not None
    if lab is None:
        _instrument(module, Path(module.__file__ or module_name), probe, LAB_METHODS)
    function = getattr(module, function_name, None)
    if not callable(function):
        msg = f"{module.__file__}: no function {function_name} (the entry point's)"
        raise SubmissionError(msg)
    return function


def _import(name: str, *, optional: bool) -> ModuleType | None:
    try:
        return _guarded_import(lambda: importlib.import_module(name))
    except SubmissionError as exc:
        cause = exc.__cause__
        if optional and isinstance(cause, ModuleNotFoundError) and cause.name in (name, PACKAGE):
            return None
        raise


def _guarded_import(load: Callable[[], Any]) -> Any:
    """`load()`, which imports the submission's code; its failures as one line."""
    try:
        return load()
    except SyntaxError as exc:
        msg = f"{exc.filename}:{exc.lineno}: syntax error: {exc.msg}"
        raise SubmissionError(msg) from exc
    except SubmissionError:
        raise
    except Exception as exc:
        msg = f"importing the submission failed: {_where(exc, [])}{library_version_note(exc)}"
        raise SubmissionError(msg) from exc


def _call(function: Callable[[], Any]) -> Any:
    """Call the entry point as its console script would; its exit status (None: returned)."""
    try:
        function()
    except SystemExit as exc:
        return exc.code
    except graph_ros2.CallbackRaised as raised:  # a callback run outside spin (at a publish)
        graph_ros2.current().callback_raised = True
        raise raised.error from None
    return None


_KIT_DIR = str(Path(__file__).resolve().parents[1])
_STAND_INS = str(Path(SITE_DIR_ROS2).resolve())


def _is_kit_frame(filename: str) -> bool:
    """A frame of the kit's own machinery (not of the rclpy stand-ins, whose frames a
    traceback on the robot shows too)."""
    path = str(Path(filename).resolve())
    return path.startswith(_KIT_DIR) and not path.startswith(_STAND_INS)


def _student_files(exc: BaseException) -> list[Path]:
    """The files of the traceback's frames that are neither the kit's nor Python's own."""
    own = (_KIT_DIR, sys.prefix, sys.base_prefix)
    return [
        Path(frame.filename)
        for frame in traceback.extract_tb(exc.__traceback__)
        if not str(Path(frame.filename).resolve()).startswith(own)
    ]


def _log_traceback(graph: graph_ros2.Ros2Graph, executable: str, exc: BaseException) -> None:
    """The traceback Python prints when the node dies, without the kit's frames, in the log."""
    report = traceback.TracebackException.from_exception(exc)
    frames = [f for f in report.stack if not _is_kit_frame(f.filename)]
    report.stack = traceback.StackSummary.from_list(frames)
    text = "".join(report.format()).rstrip()
    graph.callback_errors.append(text)
    graph.write_log(node.ERROR, text, logger=executable or "node")


def _node_error(
    run: Ros2Run,
    failure: BaseException | None,
    status: Any,
    *,
    in_callback: bool,
) -> NodeError:
    if failure is not None:
        where = (
            "in a callback, which ends rclpy.spin() as on the robot"
            if in_callback
            else ("before spinning")
        )
        files = _student_files(failure)
        text = f"the node crashed {where}: {_where(failure, files)}{library_version_note(failure)}"
    else:
        text = f"{run.executable}: the node exited with status {status}"
    error = NodeError(text)
    error.run = run  # type: ignore[attr-defined]
    return error


RELIABLE = 1  # rclpy.qos.ReliabilityPolicy.RELIABLE, rosbags' QosReliability.RELIABLE


def _subscription_notes(
    graph: graph_ros2.Ros2Graph, records: list[bags.BagMessage], offered: Mapping[str, Any]
) -> list[str]:
    """What the node's subscriptions would miss: a topic the bag does not carry, and a scan
    topic subscribed RELIABLE when no publisher offered it reliable (the TurtleBot3's lidar
    offers BEST_EFFORT; a bag without QoS is taken as from the TurtleBot3, facts §2.3)."""
    carried = {r.topic for r in records}
    notes = []
    for topic, (msgtype, reliability) in graph.subscribed.items():
        if topic not in carried:
            scans = sorted({r.topic for r in records if r.msgtype == SCAN_TYPE}) or ["none"]
            notes.append(
                f"the node subscribes to {topic} ({msgtype}), which the bag does not carry "
                f"(its LaserScan topics: {', '.join(scans)})"
            )
            continue
        profiles = offered.get(topic, ())
        reliable = any(p.reliability.value == RELIABLE for p in profiles)
        if msgtype == "sensor_msgs/LaserScan" and reliability == RELIABLE and not reliable:
            notes.append(
                f"the node subscribes to {topic} RELIABLE: the TurtleBot3's lidar publishes "
                "BEST_EFFORT (SensorDataQoS), so on the robot it would receive no scan (the "
                "lab's register_callbacks uses ReliabilityPolicy.BEST_EFFORT)"
            )
    return notes


def _parameter_report(run: Ros2Run, graph: graph_ros2.Ros2Graph, params: Mapping[str, Any]) -> None:
    """The launch parameters no node declared, and the declared ones the launch did not set."""
    declared: dict[str, tuple[Any, str]] = {}
    for made in graph.nodes:
        for name, param in made._parameters.items():
            declared.setdefault(name, (param.value, param.type_.name))
    declared.pop("use_sim_time", None)
    run.declared = declared
    run.undeclared = sorted(name for name in params if name not in declared)
    run.unset = {name: value for name, (value, _) in declared.items() if name not in params}


__all__ = ["CLASS", "Ros2Run", "run_berkeley_ros2", "run_ros2_node"]
