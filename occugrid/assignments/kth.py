"""The DD2410 "Mapping" lab: load a `mapping.py`, replay a bag through it as the course's node did.

For each `/scan` paired with the nearest `/odom` (none within 0.01 s: skipped), the node calls
`update_map(grid_map, pose, scan)` and keeps the map and the update it returns. At the end it
inflates a copy of the final map with `inflate_map`, once: the course inflated a copy after every
scan with update data, which gives the same final inflated map at a fraction of the time.

This module runs the solution in the current process; it never grades.
"""

from __future__ import annotations

import copy
import hashlib
import importlib.util
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol

import numpy as np

from occugrid import bags
from occugrid.errors import SubmissionError
from occugrid.grid import KTH_CELLS, KTH_GEOMETRY, KTH_RADIUS, GridMap, observing_writes
from occugrid.msgs import PoseStamped
from occugrid.replay import nearest_within, progress, stamp_ns
from occugrid.ros import SITE_DIR

SCAN_TOPIC = "/scan"
ODOM_TOPIC = "/odom"
REQUIRED_TOPICS = {SCAN_TOPIC: "sensor_msgs/msg/LaserScan", ODOM_TOPIC: "nav_msgs/msg/Odometry"}
PAIRING_TOLERANCE_NS = 10_000_000  # 0.01 s, as the course's exported data shows


@dataclass
class Update:
    """One scan's OccupancyGridUpdate as the solution returned it (data empty at E level)."""

    scan_index: int
    x: int
    y: int
    width: int
    height: int
    data: np.ndarray


@dataclass
class KthRun:
    """What one replay produced: the final map, its inflation, every update, and the timings."""

    grid: np.ndarray
    inflated: np.ndarray | None
    updates: list[Update] = field(default_factory=list)
    stamps: list[int] = field(default_factory=list)  # header stamp (ns) of each replayed scan
    scans: int = 0
    skipped_scans: int = 0
    callback_seconds: float = 0.0
    callback_cpu_seconds: float = 0.0  # the CPU time of the same (steadier on a busy machine)
    replay_seconds: float = 0.0

    @property
    def inflation_changed_map(self) -> bool:
        return self.inflated is not None and not np.array_equal(self.inflated, self.grid)

    def stats(self) -> dict[str, Any]:
        return {
            "scans": self.scans,
            "skipped_scans": self.skipped_scans,
            "updates_with_data": sum(1 for u in self.updates if u.data.size),
            "callback_seconds": round(self.callback_seconds, 6),
            "callback_cpu_seconds": round(self.callback_cpu_seconds, 6),
            "replay_seconds": round(self.replay_seconds, 6),
        }


class ScanRecorder(Protocol):
    """Sees every write of the solution's update_map and the map after each scan."""

    def on_write(self, grid_map: GridMap, x: Any, y: Any, value: Any) -> None: ...

    def after_scan(self, index: int, grid_map: GridMap) -> None: ...


def load_solution(path: str | Path) -> ModuleType:
    """Import a course-style `mapping.py` with the course's modules (`local.*`, `grid_map`)
    importable for it."""
    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such solution file (give the student's mapping.py)"
        raise SubmissionError(msg)
    for entry in (str(path.resolve().parent), str(SITE_DIR)):
        if entry not in sys.path:
            sys.path.insert(0, entry)
    digest = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:12]
    spec = importlib.util.spec_from_file_location(f"occugrid_solution_{digest}", path)
    if spec is None or spec.loader is None:
        msg = f"{path}: cannot be imported as a Python module"
        raise SubmissionError(msg)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        msg = f"{path}:{exc.lineno}: syntax error: {exc.msg}"
        raise SubmissionError(msg) from exc
    except ImportError as exc:
        msg = f"{path}: import failed: {exc}"
        raise SubmissionError(msg) from exc
    return module


def make_mapping(module: ModuleType, class_name: str = "Mapping") -> Any:
    """The solution's Mapping object, built with the course's cell values and radius."""
    cls = getattr(module, class_name, None)
    if cls is None:
        msg = f"{module.__file__}: no class {class_name} (the course's file defines class Mapping)"
        raise SubmissionError(msg)
    return cls(
        unknown_space=KTH_CELLS.unknown,
        free_space=KTH_CELLS.free,
        c_space=KTH_CELLS.c_space,
        occupied_space=KTH_CELLS.occupied,
        radius=KTH_RADIUS,
    )


def new_map() -> GridMap:
    """An all-unknown map of the course's geometry."""
    return GridMap(**KTH_GEOMETRY)


def read_pairs(bag: str | Path) -> tuple[list[tuple[Any, Any]], int]:
    """The bag's scans paired with the nearest odometry message, in time order, and how many
    scans were skipped for having no odometry within 0.01 s."""
    scans, odoms = [], []
    for record in bags.read_messages(bag, REQUIRED_TOPICS, required=REQUIRED_TOPICS):
        (scans if record.topic == SCAN_TOPIC else odoms).append(record.msg)
    odoms.sort(key=stamp_ns)
    nearest = nearest_within(
        np.array([stamp_ns(o) for o in odoms], dtype=np.int64),
        np.array([stamp_ns(s) for s in scans], dtype=np.int64),
        PAIRING_TOLERANCE_NS,
    )
    pairs = [(scan, odoms[i]) for scan, i in zip(scans, nearest, strict=True) if i >= 0]
    return pairs, len(scans) - len(pairs)


def run_kth(
    bag: str | Path,
    solution: str | Path,
    class_name: str = "Mapping",
    recorder: ScanRecorder | None = None,
    milestone: Callable[[str], None] | None = None,
) -> KthRun:
    """Replay `bag` through the solution's `update_map`, then `inflate_map` the final map.

    A `recorder` sees the writes of each `update_map` call and the map after it. `milestone`
    is told "started" once the solution is imported and its Mapping built, and "first callback"
    once its first call (update_map, or inflate_map on a bag without scans) returned."""
    started = time.perf_counter()
    reached = milestone or (lambda name: None)
    pairs, skipped = read_pairs(bag)
    mapping = make_mapping(load_solution(solution), class_name)
    reached("started")
    grid_map = new_map()
    run = KthRun(grid=np.empty(0), inflated=None, scans=len(pairs), skipped_scans=skipped)
    in_callbacks = 0.0
    cpu0 = time.process_time()
    for index, (scan, odom) in enumerate(progress(pairs, len(pairs), Path(bag).name)):
        pose = PoseStamped(header=odom.header, pose=odom.pose.pose)
        run.stamps.append(stamp_ns(scan))
        t0 = time.perf_counter()
        if recorder is None:
            result = mapping.update_map(grid_map, pose, scan)
        else:
            with observing_writes(recorder.on_write):
                result = mapping.update_map(grid_map, pose, scan)
        in_callbacks += time.perf_counter() - t0
        if index == 0:
            reached("first callback")
        grid_map, update = _check_update_result(result, index)
        run.updates.append(_record_update(update, index))
        if recorder is not None:
            recorder.after_scan(index, grid_map)
    run.grid = _map_array(grid_map, "update_map")
    t0 = time.perf_counter()
    inflated = mapping.inflate_map(copy.deepcopy(grid_map))
    in_callbacks += time.perf_counter() - t0
    if not pairs:
        reached("first callback")
    run.inflated = _map_array(inflated, "inflate_map")
    run.callback_seconds = in_callbacks
    # the replay loop's own work is small beside the callbacks: all of it is counted
    run.callback_cpu_seconds = time.process_time() - cpu0
    run.replay_seconds = time.perf_counter() - started
    return run


def _check_update_result(result: Any, index: int) -> tuple[GridMap, Any]:
    if not (isinstance(result, tuple) and len(result) == 2):
        msg = (
            f"update_map must return (grid_map, update); on scan {index} it returned "
            f"{type(result).__name__}"
        )
        raise SubmissionError(msg)
    grid_map, update = result
    if not isinstance(grid_map, GridMap):
        msg = f"update_map returned a {type(grid_map).__name__} as the map on scan {index}"
        raise SubmissionError(msg)
    return grid_map, update


def _record_update(update: Any, index: int) -> Update:
    try:
        fields = [int(update.x), int(update.y), int(update.width), int(update.height)]
        data = np.asarray(update.data)
    except (AttributeError, TypeError, ValueError) as exc:
        msg = f"update_map's update on scan {index} is not an OccupancyGridUpdate ({exc})"
        raise SubmissionError(msg) from exc
    if data.size == 0:
        return Update(index, *fields, data=np.zeros(0, dtype=np.int8))
    if data.dtype.kind not in "iu" or data.ndim != 1 or data.min() < -128 or data.max() > 127:
        msg = (
            f"update_map's update on scan {index}: data must be a flat sequence of int8 cell "
            f"values, got {data.dtype} of shape {data.shape}"
        )
        raise SubmissionError(msg)
    return Update(index, *fields, data=data.astype(np.int8))


def _map_array(grid_map: Any, where: str) -> np.ndarray:
    if not isinstance(grid_map, GridMap):
        msg = f"{where} must return a GridMap, got {type(grid_map).__name__}"
        raise SubmissionError(msg)
    return grid_map.to_numpy()
