"""Inside the sandbox, beside student code: what a solution's process hands back, as plain arrays.

This is the untrusted side of the trust boundary (its twin on the trusted side is
`grader/capture_validation.py`): it runs in the student's process, so nothing it writes is believed
until the grader has validated it, and it never grades.

`python -m occugrid.sandbox_capture kth --solution mapping.py --bag stage.bag --out DIR [--setup
JSON]` runs inside the sandbox (`--setup`: a `KthSetup` as JSON, the map and topics of the replay).
It replays the bag through the solution and writes `DIR/capture.npz` (numeric arrays only, so
`np.load(..., allow_pickle=False)` can read it) and `DIR/stats.json`; when the solution fails,
`DIR/error.json` says how, and `DIR/partial.npz` holds the map's changes of every scan that
finished before (`diff_offsets`, `diff_cells`, `diff_values`, as in capture.npz). Once the
solution is imported and built it writes `DIR/started.json`, once its first callback returned
`DIR/first_callback.json` (the seconds since the harness began, and its CPU seconds): the
sandbox stops a run that misses one in time. The grader validates all of
it before it compares anything: this module runs next to untrusted code and decides nothing.

`python -m occugrid.sandbox_capture berkeley --solution PKG_OR_FILE --plan plan.json --lab LAB
--out DIR` runs the Berkeley lab's node once per run of the plan (a bag, a launch file,
`name:=value` overrides, a seed) and writes, per run, `DIR/<run>/capture.npz` (the node's `_map` as
float64, when it built one), `DIR/<run>/scans.npz` (the `_map` after every scan as per-scan
changes: `scan_offsets` int64, `scan_cells` int32 flat indices of the (x_num, y_num) array in C
order, `scan_values` float64 their new log-odds) and then `DIR/<run>/run.json` (how Initialize
ended, the parameter attributes the node held after it as numbers and strings, how the node
ended, scans, callback errors, the marker topic, and `scan_record`: the per-scan record's shape,
its number of scans and, when it stopped early, why). `LAB` is the lab's own package (the
student template's), for what a submission lacks. Each run's `started.json` says its start-up
(the import, the class's Initialize) is over, its `first_callback.json` that its first
SensorCallback returned.

With `--ros 2` the node is the lab's ROS 2 form (`LAB` its ament_python package): each run is
`run_berkeley_ros2`'s, its "initialize" is the class's `load_parameters`, and run.json also
holds `"ros": 2`, the parameters the node declared (`declared`: name, the value it got, its
rclpy type), the launch parameters it never declared (`undeclared`) and the declared ones the
launch never set (`unset`), each bounded (`MAX_PARAMETERS`, `NAME_LIMIT`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from occugrid import numpy_compat
from occugrid.errors import OccugridError
from occugrid.grid import KTH_CELLS, GridMap, written_cells

CAPTURE_FILE = "capture.npz"
PARTIAL_FILE = (
    "partial.npz"  # a DD2410 run that failed: its map's changes, scan by scan, until then
)
STATS_FILE = "stats.json"
ERROR_FILE = "error.json"
RUN_FILE = "run.json"
SCANS_FILE = "scans.npz"  # a Berkeley run's map after every scan, as per-scan changes
MAX_SCAN_CHANGES = 4_000_000  # voxel changes a Berkeley run records (12 bytes each)
MAX_RECORDED_CELLS = 4_000_000  # voxels of a map the Berkeley recorder follows (as the grader's)
# what `run_kth` reports reaching -> the file that says so
MILESTONE_FILES = {"started": "started.json", "first callback": "first_callback.json"}
MAP_ARRAY = "map"
TEXT_LIMIT = 2000  # characters kept of a message or traceback
VALUE_TEXT_LIMIT = 200  # of a string attribute's value
MAX_PARAMETERS = 64  # of the ROS 2 node's declared parameters reported (and of each list)
NAME_LIMIT = 200  # characters of a parameter's name

# The attributes LoadParameters sets (the lab's table), reported after Initialize.
BERKELEY_ATTRIBUTES = (
    "_random_downsample",
    "_x_num",
    "_x_min",
    "_x_max",
    "_x_res",
    "_y_num",
    "_y_min",
    "_y_max",
    "_y_res",
    "_occupied_update",
    "_occupied_threshold",
    "_free_update",
    "_free_threshold",
    "_sensor_topic",
    "_vis_topic",
    "_sensor_frame",
    "_fixed_frame",
)


class KthRecorder:
    """Per scan: the cells the scan changed (with their new values) and the cells it wrote the
    occupied value to, even when a later write of the same scan overwrote them."""

    def __init__(self) -> None:
        self._previous: np.ndarray | None = None
        self._occupied_now: list[np.ndarray] = []
        self.diff_cells: list[np.ndarray] = []
        self.diff_values: list[np.ndarray] = []
        self.occupied_cells: list[np.ndarray] = []

    def on_write(self, grid_map: GridMap, x: Any, y: Any, value: Any) -> None:
        if isinstance(value, int | np.integer) and value != KTH_CELLS.occupied:
            return  # a per-cell solution's free cells: one value, none of it occupied
        cells, values = written_cells(grid_map, x, y, value)
        self._occupied_now.append(cells[values == KTH_CELLS.occupied])

    def after_scan(self, index: int, grid_map: GridMap) -> None:
        cells = grid_map.data.reshape(-1)
        if self._previous is None or self._previous.shape != cells.shape:
            self._previous = np.full(cells.shape, KTH_CELLS.unknown, dtype=np.int8)
        changed = np.flatnonzero(cells != self._previous)
        self.diff_cells.append(changed.astype(np.int32))
        self.diff_values.append(cells[changed].astype(np.int8))
        written = np.concatenate(self._occupied_now) if self._occupied_now else np.zeros(0)
        self.occupied_cells.append(np.unique(written).astype(np.int32))
        self._occupied_now = []
        self._previous = cells.copy()


class BerkeleyRecorder:
    """After each scan callback, the voxels of the node's `_map` whose log-odds changed: flat
    indices of the (x_num, y_num) array in C order and their new values, against the map after
    the scan before (before the first: every voxel 0.0, unknown). A scan before the node has a
    map records no change. Recording stops, saying why, when the map changes shape, is not a
    2-D array of numbers, or the changes pass `limit`; the scans recorded until then stay."""

    def __init__(self, limit: int = MAX_SCAN_CHANGES) -> None:
        self.limit = limit
        self.shape: tuple[int, int] | None = None
        self.cells: list[np.ndarray] = []
        self.values: list[np.ndarray] = []
        self.stopped = ""
        self._previous: np.ndarray | None = None
        self._total = 0

    def after_scan(self, owner: Any, scan: Any) -> None:
        if self.stopped:
            return
        try:
            self._after_scan(owner)
        except Exception as exc:  # recording never changes how the student's node runs
            self.stopped = (
                f"after scan {len(self.cells)} reading _map raised {_exception_text(exc)}"
            )

    def _after_scan(self, owner: Any) -> None:
        grid = getattr(owner, "_map", None)
        if grid is None:
            self._record(np.zeros(0, dtype=np.int32), np.zeros(0))
            return
        try:
            current = np.asarray(grid, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            self.stopped = f"after scan {len(self.cells)} _map is not an array of numbers ({exc})"
            return
        if current.ndim != 2 or 0 in current.shape or current.size > MAX_RECORDED_CELLS:
            self.stopped = f"after scan {len(self.cells)} _map has shape {current.shape}"
            return
        shape = (int(current.shape[0]), int(current.shape[1]))
        if self.shape is None:
            self.shape = shape
            self._previous = np.zeros(current.size)
        if shape != self.shape:
            self.stopped = f"after scan {len(self.cells)} _map changed shape to {shape}"
            return
        flat = current.reshape(-1).copy()  # the node updates its own array in place
        previous = self._previous
        assert previous is not None
        same = (flat == previous) | (np.isnan(flat) & np.isnan(previous))
        changed = np.flatnonzero(~same)
        if self._total + changed.size > self.limit:
            self.stopped = f"the map's changes passed {self.limit} voxels at scan {len(self.cells)}"
            return
        self._record(changed.astype(np.int32), flat[changed])
        self._previous = flat

    def _record(self, cells: np.ndarray, values: np.ndarray) -> None:
        self.cells.append(cells)
        self.values.append(values.astype(np.float64))
        self._total += cells.size

    def arrays(self) -> dict[str, np.ndarray]:
        """What scans.npz holds: `scan_offsets` (int64), `scan_cells` (int32), `scan_values`
        (float64)."""
        offsets, cells = _ragged(self.cells, np.int32)
        _, values = _ragged(self.values, np.float64)
        return {"scan_offsets": offsets, "scan_cells": cells, "scan_values": values}

    def record(self) -> dict[str, Any] | None:
        """What run.json says of the recording (None: the node never had a map to record)."""
        if self.shape is None:
            return (
                None if not self.stopped else {"shape": None, "scans": 0, "stopped": self.stopped}
            )
        return {"shape": list(self.shape), "scans": len(self.cells), "stopped": self.stopped}


def _ragged(parts: list[np.ndarray], dtype: type) -> tuple[np.ndarray, np.ndarray]:
    offsets = np.zeros(len(parts) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(p) for p in parts])
    flat = np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype=dtype)
    return offsets, flat


def diff_arrays(recorder: KthRecorder) -> dict[str, np.ndarray]:
    """The map's per-scan changes a recorder saw, as the capture's (and the shipped replay's)
    arrays: `diff_offsets` (int64), `diff_cells` (int32 flat cells), `diff_values` (int8)."""
    offsets, cells = _ragged(recorder.diff_cells, np.int32)
    _, values = _ragged(recorder.diff_values, np.int8)
    return {"diff_offsets": offsets, "diff_cells": cells, "diff_values": values}


def write_milestone(out: Path, name: str, began: float) -> None:
    """`out/<name>`: the seconds since `began` (a perf_counter value) and the process's CPU
    seconds, written whole (renamed into place)."""
    partial = out / f".{name}.partial"
    seconds = {"seconds": round(time.perf_counter() - began, 3)}
    partial.write_text(json.dumps({**seconds, "cpu_seconds": round(time.process_time(), 3)}))
    partial.replace(out / name)


def capture_kth(
    bag: Path, solution: Path, out: Path, class_name: str = "Mapping", setup: str | None = None
) -> None:
    """Replay `bag` through `solution` and write what it produced into `out`; `setup` is a
    `KthSetup` as JSON (None: the course's)."""
    from occugrid.assignments.kth import COURSE, KthSetup, run_kth  # noqa: PLC0415

    began = time.perf_counter()
    recorder = KthRecorder()
    chosen = COURSE if setup is None else KthSetup.from_json(setup)
    try:
        run = run_kth(
            bag,
            solution,
            class_name,
            recorder=recorder,
            setup=chosen,
            milestone=lambda name: write_milestone(out, MILESTONE_FILES[name], began),
        )
    except BaseException:
        # the map after each scan that finished: the replay viewer shows the run up to its crash
        np.savez(out / PARTIAL_FILE, allow_pickle=False, **diff_arrays(recorder))
        raise
    occ_offsets, occ_cells = _ragged(recorder.occupied_cells, np.int32)
    upd_offsets, upd_data = _ragged([u.data for u in run.updates], np.int8)
    meta = np.array([[u.x, u.y, u.width, u.height] for u in run.updates], dtype=np.int64).reshape(
        -1, 4
    )
    arrays = {
        "final": run.grid.astype(np.int8),
        "inflated": (run.inflated if run.inflated is not None else run.grid).astype(np.int8),
        "stamps": np.asarray(run.stamps, dtype=np.int64),
        "update_rects": meta,
        "update_offsets": upd_offsets,
        "update_data": upd_data,
        **diff_arrays(recorder),
        "occupied_offsets": occ_offsets,
        "occupied_cells": occ_cells,
    }
    np.savez(out / CAPTURE_FILE, allow_pickle=False, **arrays)
    stats = run.stats() | {
        "numpy_names": numpy_compat.used(),
        "cpu_seconds": round(time.process_time(), 6),
    }
    (out / STATS_FILE).write_text(json.dumps(stats))


def describe_value(value: Any) -> dict[str, Any]:
    """A value as JSON the grader can check: its kind, the value when it is a number, a bool or
    a string (bounded), and the Python type's name."""
    kind = type(value)
    described: dict[str, Any] = {"pytype": f"{kind.__module__}.{kind.__qualname__}"[:100]}
    if isinstance(value, bool | np.bool_):
        described.update(type="bool", value=bool(value))
    elif isinstance(value, int | np.integer):
        number = int(value)
        described.update(type="int", value=number if abs(number) < 2**53 else str(number)[:40])
    elif isinstance(value, float | np.floating):
        number = float(value)
        described.update(type="float", value=number if math.isfinite(number) else repr(number))
    elif isinstance(value, str):
        described.update(type="str", value=value[:VALUE_TEXT_LIMIT])
    elif value is None:
        described.update(type="none", value=None)
    else:
        described.update(type="other", value=None)
    return described


def _exception_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"[:TEXT_LIMIT]


class _InitializeWatch:
    """What the node's Initialize did, and the attributes the instance held right after it;
    `on_return` is called once Initialize returned or raised (the node's start-up is over)."""

    def __init__(self, on_return: Callable[[], None] = lambda: None) -> None:
        self.on_return = on_return
        self.called = False
        self.result: dict[str, Any] | None = None
        self.raised: str | None = None
        self.attributes: dict[str, dict[str, Any]] = {}

    def __call__(self, instance: Any, result: Any, error: BaseException | None) -> None:
        self.called = True
        self.result = None if error is not None else describe_value(result)
        self.raised = None if error is None else _exception_text(error)
        self.attributes = {}
        for name in BERKELEY_ATTRIBUTES:
            try:
                value = getattr(instance, name)
            except AttributeError:
                continue
            except Exception as exc:  # a property of the student's that raises
                self.attributes[name] = {"type": "error", "value": _exception_text(exc)}
                continue
            self.attributes[name] = describe_value(value)
        self.on_return()

    def as_json(self) -> dict[str, Any]:
        return {"called": self.called, "result": self.result, "raised": self.raised}


def ros2_parameters(run: Any) -> dict[str, Any]:
    """What run.json says of a ROS 2 run's parameters (a `Ros2Run`, or None when the node
    never started): bounded lists of names and values."""
    if run is None:
        return {"declared": [], "undeclared": [], "unset": [], "handed": []}
    return {
        # what the launch handed the node: the grader runs the reference with the same values
        "handed": [
            {"name": str(name)[:NAME_LIMIT], "value": describe_value(value)}
            for name, value in list(run.params.items())[:MAX_PARAMETERS]
        ],
        "launch_file": "" if run.launch is None else run.launch.name[:NAME_LIMIT],
        "declared": [
            {"name": name[:NAME_LIMIT], "value": describe_value(value), "type": str(kind)[:40]}
            for name, (value, kind) in list(run.declared.items())[:MAX_PARAMETERS]
        ],
        "undeclared": [n[:NAME_LIMIT] for n in run.undeclared[:MAX_PARAMETERS]],
        "unset": [n[:NAME_LIMIT] for n in list(run.unset)[:MAX_PARAMETERS]],
    }


def _berkeley_run(spec: dict[str, Any], solution: Path, out: Path, ros: int = 1) -> None:
    """One run of the plan: the node (of ROS `ros`) on its bag; the map, then run.json, written
    into `out`."""
    # imported after the lab is set
    from occugrid.assignments.berkeley import run_berkeley  # noqa: PLC0415
    from occugrid.assignments.berkeley_ros2 import run_berkeley_ros2  # noqa: PLC0415
    from occugrid.errors import NodeError  # noqa: PLC0415

    began = time.perf_counter()
    started = out / MILESTONE_FILES["started"]
    first = out / MILESTONE_FILES["first callback"]
    watch = _InitializeWatch(lambda: write_milestone(out, started.name, began))
    record: dict[str, Any] = {"failure": "", "message": "", "exit_status": 0}
    run = None
    options: dict[str, Any] = {
        "aliases": {str(k): str(v) for k, v in (spec.get("aliases") or {}).items()}
    }
    if ros == 1 and spec.get("without") is not None:
        options["without"] = str(spec["without"])
    runner = run_berkeley_ros2 if ros == 2 else run_berkeley
    recorder = BerkeleyRecorder()
    try:
        run = runner(
            spec["bag"],
            solution,
            launch=spec.get("launch"),
            overrides=spec.get("overrides") or {},
            seed=spec.get("seed", 0),
            on_initialize=watch,
            on_first_callback=lambda: write_milestone(out, first.name, began),
            after_scan=recorder.after_scan,
            **options,
        )
    except NodeError as exc:
        run = getattr(exc, "run", None)
        text = str(exc)
        status = re.search(r"exited with status (-?\d+)", text)
        record.update(
            failure="exited" if status else "crashed",
            message=text[:TEXT_LIMIT],
            exit_status=int(status.group(1)) if status else None,
        )
    except OccugridError as exc:
        record.update(failure="error", message=str(exc)[:TEXT_LIMIT], exit_status=None)
    except BaseException as exc:  # the solution's own failure, even a SystemExit at import
        record.update(failure="error", message=_failure_text(exc)[-TEXT_LIMIT:])
        record["exit_status"] = None
    grid = None if run is None else run.grid
    if grid is not None:
        np.savez(out / CAPTURE_FILE, allow_pickle=False, **{MAP_ARRAY: grid.astype(np.float64)})
    # the map after every scan, up to a crash too: the replay viewer's data
    if recorder.shape is not None:
        np.savez(out / SCANS_FILE, allow_pickle=False, **recorder.arrays())
    errors = [] if run is None else run.callback_errors
    record.update(
        scan_record=recorder.record(),
        initialize=watch.as_json(),
        attributes=watch.attributes,
        map_shape=None if grid is None else [int(n) for n in grid.shape],
        scans=0 if run is None else run.scans,
        callback_errors=len(errors),
        first_callback_error=errors[0][-TEXT_LIMIT:] if errors else "",
        marker_topic=None if run is None or run.marker is None else run.marker.topic[:200],
        notes=[] if run is None else [n[:TEXT_LIMIT] for n in run.notes[:10]],
        numpy_names=numpy_compat.used(),
        callback_seconds=0.0 if run is None else round(run.callback_seconds, 6),
    )
    if ros == 2:
        record.update(ros=2, **ros2_parameters(run))
    elif run is not None:
        # the private names read with a default (the grader pairs them) and what the launch
        # set (the grader runs the reference with the same values)
        for key, values in (("defaulted", run.defaulted), ("handed", run.handed)):
            record[key] = [
                {"name": str(name)[:NAME_LIMIT], "value": describe_value(value)}
                for name, value in list(values.items())[:MAX_PARAMETERS]
            ]
    for milestone in (started, first):  # a run that ended before them is past them too
        if not milestone.exists():
            write_milestone(out, milestone.name, began)
    (out / RUN_FILE).write_text(json.dumps(record, allow_nan=False))


def capture_berkeley(
    solution: Path, plan: Path, lab: Path, out: Path, files: dict[str, Path], *, ros: int = 1
) -> None:
    """Every run of `plan` (JSON: `{"runs": [{"name", "bag", "launch", "overrides", "seed"}]}`,
    the bag and launch file named by their keys in `files`) in order, each into `out/<name>/`;
    `lab` is the lab's package of ROS `ros` (`.../berkeley/mapping`,
    `.../berkeley_ros2/mapping`). The paths come from the command line, never from the plan
    file, since only the command line is translated to the sandbox's."""
    # the kit's template lives outside the kit's package inside the sandbox
    os.environ["OCCUGRID_ROOT"] = str(lab.parents[2])
    runs = json.loads(plan.read_text())["runs"]
    for spec in runs:
        folder = out / spec["name"]
        folder.mkdir(parents=True, exist_ok=True)
        launch = spec.get("launch")  # None: the solution's own launch file
        located = {**spec, "bag": files[spec["bag"]], "launch": launch and files[launch]}
        _berkeley_run(located, solution, folder, ros)


def _failure_text(exc: BaseException) -> str:
    """The traceback of the solution's failure, with a line naming a numpy name it lacks."""
    note = numpy_compat.explain(exc)
    return traceback.format_exc() + (f"{note}\n" if note else "")


def _write_error(out: Path, kind: str, message: str) -> None:
    (out / ERROR_FILE).write_text(json.dumps({"kind": kind, "message": message[-4000:]}))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m occugrid.sandbox_capture")
    labs = parser.add_subparsers(dest="lab", required=True)
    kth = labs.add_parser("kth")
    kth.add_argument("--solution", type=Path, required=True)
    kth.add_argument("--bag", type=Path, required=True)
    kth.add_argument("--out", type=Path, required=True)
    kth.add_argument("--class", dest="class_name", default="Mapping")
    kth.add_argument("--setup", default=None)
    berkeley = labs.add_parser("berkeley")
    berkeley.add_argument("--solution", type=Path, required=True)
    berkeley.add_argument("--plan", type=Path, required=True)
    berkeley.add_argument("--lab", type=Path, required=True)
    berkeley.add_argument("--out", type=Path, required=True)
    berkeley.add_argument("--file", action="append", default=[], metavar="NAME=PATH")
    berkeley.add_argument("--ros", type=int, choices=(1, 2), default=1)
    args = parser.parse_args(argv)
    numpy_compat.install()  # here only: this process runs the solution, in the sandbox
    try:
        if args.lab == "kth":
            capture_kth(args.bag, args.solution, args.out, args.class_name, args.setup)
        else:
            files = dict(entry.split("=", 1) for entry in args.file)
            located = {name: Path(path) for name, path in files.items()}
            capture_berkeley(args.solution, args.plan, args.lab, args.out, located, ros=args.ros)
    except OccugridError as exc:
        _write_error(args.out, type(exc).__name__, str(exc))
        return 3
    except Exception as exc:  # the solution's own failure: its traceback is the student's feedback
        _write_error(args.out, "exception", _failure_text(exc))
        return 4
    return 0


if __name__ == "__main__":
    sys.exit(main())
