"""The trusted side: read and validate what a sandboxed run handed back, before any comparison.

Its twin inside the sandbox, `occugrid/sandbox_capture.py`, wrote these files next to student code.

Everything here treats the files as hostile: `np.load(allow_pickle=False)`, an exact set of
arrays with exact dtypes and shapes, offsets that index inside their arrays, cells inside the
map, bounded JSON. A file that fails any check makes the submission's run invalid; it is never
executed, unpickled or trusted for a grade.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from occugrid.assignments.kth import NAMES_KEPT, DataForm
from occugrid.errors import OccugridError
from occugrid.grid import KTH_CELLS
from occugrid.numpy_compat import is_known
from occugrid.sandbox_capture import (
    CAPTURE_FILE,
    ERROR_FILE,
    MAP_ARRAY,
    MAX_SCAN_CHANGES,
    RUN_FILE,
    SCANS_FILE,
    STATS_FILE,
)

MAX_JSON_BYTES = 64 * 1024


class CaptureError(OccugridError):
    """A run's output files are missing, malformed or inconsistent."""


@dataclass(frozen=True)
class Ragged:
    """Per-scan variable-length arrays: part k is `flat[offsets[k]:offsets[k + 1]]`."""

    offsets: np.ndarray
    flat: np.ndarray

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def part(self, k: int) -> np.ndarray:
        return self.flat[self.offsets[k] : self.offsets[k + 1]]


@dataclass(frozen=True)
class KthCapture:
    """One validated replay of a DD2410 solution on one bag."""

    final: np.ndarray  # (height, width) int8
    inflated: np.ndarray  # (height, width) int8
    stamps: np.ndarray  # (n,) int64, the replayed scans' header stamps
    update_rects: np.ndarray  # (n, 4) int64: x, y, width, height
    update_data: Ragged  # int8
    diffs: Ragged  # int32 flat cell indices y * width + x changed by scan k
    diff_values: Ragged  # int8 their new values
    occupied_writes: Ragged  # int32 cells scan k wrote the occupied value to
    stats: dict[str, Any]
    # attributes the solution set on its updates beyond the fields (`w`, `h`: a typo the
    # course's classes accept), and how a data that was not flat came
    update_attributes: tuple[str, ...] = ()
    update_data_form: DataForm | None = None
    numpy_names: tuple[str, ...] = ()  # names numpy 2 removed that the run resolved as 1.x did

    @property
    def scans(self) -> int:
        return len(self.stamps)

    @property
    def shape(self) -> tuple[int, int]:
        return self.final.shape  # type: ignore[return-value]


_KTH_ARRAYS = {
    "final": np.int8,
    "inflated": np.int8,
    "stamps": np.int64,
    "update_rects": np.int64,
    "update_offsets": np.int64,
    "update_data": np.int8,
    "diff_offsets": np.int64,
    "diff_cells": np.int32,
    "diff_values": np.int8,
    "occupied_offsets": np.int64,
    "occupied_cells": np.int32,
}


def read_error(out: Path) -> dict[str, str] | None:
    """The run's own account of a failure (`error.json`), as two bounded strings, or None."""
    path = out / ERROR_FILE
    if not path.is_file():
        return None
    data = _read_json(path)
    return {
        "kind": str(data.get("kind", "error"))[:100],
        "message": str(data.get("message", ""))[:4000],
    }


def read_milestone(out: Path, name: str) -> dict[str, float] | None:
    """What the run's `name` milestone file says (`seconds`, `cpu_seconds`: finite, not negative),
    or None when it is missing or says anything else: the milestone then counts as not reached."""
    path = out / name
    if not path.is_file() or path.is_symlink():
        return None
    try:
        data = _read_json(path)
    except CaptureError:
        return None
    found = {key: data.get(key) for key in ("seconds", "cpu_seconds")}
    numbers = {
        key: float(value)
        for key, value in found.items()
        if isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and value >= 0
    }
    return numbers if len(numbers) == len(found) else None


def _read_json(path: Path) -> dict[str, Any]:
    if path.stat().st_size > MAX_JSON_BYTES:
        msg = f"{path.name} is larger than {MAX_JSON_BYTES} bytes"
        raise CaptureError(msg)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        msg = f"{path.name} is not valid JSON ({exc})"
        raise CaptureError(msg) from exc
    if not isinstance(data, dict):
        msg = f"{path.name} is not a JSON object"
        raise CaptureError(msg)
    return data


def _exact_arrays(path: Path, dtypes: dict[str, type]) -> dict[str, np.ndarray]:
    """The arrays of the .npz at `path`, when it holds exactly the names of `dtypes`, each of
    its dtype (a hostile file's list of names is cut to five in the message)."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            if set(npz.files) != set(dtypes):
                msg = f"{path.name} holds {sorted(npz.files)[:5]}, expected {sorted(dtypes)}"
                raise CaptureError(msg)
            arrays = {name: npz[name] for name in dtypes}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        msg = f"{path.name} is unreadable ({exc})"
        raise CaptureError(msg) from exc
    for name, dtype in dtypes.items():
        if arrays[name].dtype != dtype:
            msg = f"{path.name}: {name} is {arrays[name].dtype}, expected {np.dtype(dtype)}"
            raise CaptureError(msg)
    return arrays


def load_kth_capture(out: Path, shape: tuple[int, int]) -> KthCapture:
    """The validated capture in `out` of a map of `shape` (height, width)."""
    path = out / CAPTURE_FILE
    if not path.is_file():
        msg = f"the run wrote no {CAPTURE_FILE}"
        raise CaptureError(msg)
    arrays = _exact_arrays(path, _KTH_ARRAYS)
    for name in ("final", "inflated"):
        if arrays[name].shape != shape:
            msg = f"{CAPTURE_FILE}: {name} has shape {arrays[name].shape}, expected {shape}"
            raise CaptureError(msg)
    n = arrays["stamps"].shape[0] if arrays["stamps"].ndim == 1 else -1
    if arrays["update_rects"].shape != (n, 4):
        msg = f"{CAPTURE_FILE}: update_rects has shape {arrays['update_rects'].shape}"
        raise CaptureError(msg)
    cells = shape[0] * shape[1]
    update_data = _ragged(arrays, "update_offsets", "update_data", n)
    diffs = _ragged(arrays, "diff_offsets", "diff_cells", n, cells)
    diff_values = Ragged(diffs.offsets, arrays["diff_values"])
    if diff_values.flat.shape != diffs.flat.shape:
        msg = f"{CAPTURE_FILE}: diff_values and diff_cells differ in length"
        raise CaptureError(msg)
    occupied = _ragged(arrays, "occupied_offsets", "occupied_cells", n, cells)
    stats = _read_json(out / STATS_FILE) if (out / STATS_FILE).is_file() else {}
    return KthCapture(
        final=arrays["final"],
        inflated=arrays["inflated"],
        stamps=arrays["stamps"],
        update_rects=arrays["update_rects"],
        update_data=update_data,
        diffs=diffs,
        diff_values=diff_values,
        occupied_writes=occupied,
        stats={k: v for k, v in stats.items() if isinstance(v, int | float)},
        update_attributes=_update_attributes(stats.get("update_attributes")),
        update_data_form=_data_form(stats.get("update_data_form"), n),
        numpy_names=_numpy_names(stats.get("numpy_names")),
    )


_CHANGES_ARRAYS = {"diff_offsets": np.int64, "diff_cells": np.int32, "diff_values": np.int8}


def load_scan_changes(
    path: Path, shape: tuple[int, int], scans: int | None = None, *, cell_values: bool = False
) -> tuple[Ragged, Ragged]:
    """A map's per-scan changes (a crashed run's partial.npz, or `occugrid maps kth`'s
    replay.npz) of a map of `shape`, checked like a capture: exact arrays and dtypes, offsets
    that index their arrays (of exactly `scans` scans, when given), cells inside the map and,
    with `cell_values`, the course's cell values only."""
    arrays = _exact_arrays(path, _CHANGES_ARRAYS)
    offsets = arrays["diff_offsets"]
    if offsets.ndim != 1 or offsets.size == 0:
        msg = f"{path.name}: diff_offsets is not a list of offsets"
        raise CaptureError(msg)
    n = offsets.size - 1 if scans is None else scans
    diffs = _ragged(arrays, "diff_offsets", "diff_cells", n, shape[0] * shape[1])
    values = arrays["diff_values"]
    wrong_values = cell_values and not np.isin(values, list(KTH_CELLS)).all()
    if values.shape != diffs.flat.shape or wrong_values:
        msg = f"{path.name}: diff_values are not one cell value per changed cell"
        raise CaptureError(msg)
    return diffs, Ragged(diffs.offsets, values)


def _numpy_names(value: Any) -> tuple[str, ...]:
    """The removed numpy names a run reported resolving, those the kit resolves only."""
    if not isinstance(value, list):
        return ()
    return tuple(dict.fromkeys(v for v in value if isinstance(v, str) and is_known(v)))


def _update_attributes(value: Any) -> tuple[str, ...]:
    """The attribute names a run reported, kept only when they are short identifiers."""
    if not isinstance(value, list):
        return ()
    names = [v for v in value[:NAMES_KEPT] if isinstance(v, str)]
    return tuple(v for v in names if v.isidentifier() and len(v) <= 40)


def _data_form(value: Any, scans: int) -> DataForm | None:
    """The first update whose data was 2-D, as the run reported it, when it makes sense."""
    if not isinstance(value, dict):
        return None
    scan, kind, rows, cols = (value.get(k) for k in ("scan_index", "kind", "rows", "cols"))
    numbers = all(isinstance(v, int) and not isinstance(v, bool) for v in (scan, rows, cols))
    if not (numbers and isinstance(kind, str) and 0 <= scan < scans and rows > 0 and cols > 0):
        return None
    return DataForm(scan, kind[:40], rows, cols)


def _ragged(
    arrays: dict[str, np.ndarray],
    offsets: str,
    flat: str,
    n: int,
    bound: int | None = None,
    *,
    file: str = CAPTURE_FILE,
) -> Ragged:
    off, data = arrays[offsets], arrays[flat]
    valid = (
        off.shape == (n + 1,)
        and data.ndim == 1
        and off[0] == 0
        and off[-1] == data.shape[0]
        and bool(np.all(np.diff(off) >= 0))
    )
    if not valid:
        msg = f"{file}: {offsets} does not index {flat}"
        raise CaptureError(msg)
    if bound is not None and data.size and (data.min() < 0 or data.max() >= bound):
        msg = f"{file}: {flat} holds cells outside the map"
        raise CaptureError(msg)
    return Ragged(off, data)


# -- Berkeley: one run of the lab's node per folder ---------------------------------------------

_VALUE_KINDS = {"bool", "int", "float", "str", "none", "other", "error"}
_FAILURES = {"", "exited", "crashed", "error"}
MAX_MAP_CELLS = 4_000_000
TEXT_LIMIT_SCANS = 300  # characters kept of why a run's per-scan record stopped


@dataclass(frozen=True)
class ReportedValue:
    """A value the node held, as the run reported it: its kind, the value (a number, bool or
    string; None for other kinds) and the Python type's name."""

    kind: str
    value: Any
    pytype: str

    @property
    def is_number(self) -> bool:
        return self.kind in ("int", "float") and isinstance(self.value, int | float)

    def show(self) -> str:
        """The value for a report: as Python would print it, with its type when unusual."""
        if self.kind == "str":
            return repr(self.value)
        if self.kind in ("int", "float", "bool"):
            return (
                f"{self.value!r}"
                if self.pytype.startswith("builtins.")
                else (f"{self.value!r} ({self.pytype})")
            )
        if self.kind == "error":
            return f"reading it raised {self.value}"
        return f"a {self.pytype}"


@dataclass(frozen=True)
class ScanChanges:
    """A Berkeley run's map after every scan it recorded: part k of `cells` (int32 flat indices
    of the (x_num, y_num) map in C order) and of `values` (float64, NaN and infinities as the
    node held them) is what scan k changed; `stopped` says why recording ended before the
    run's last scan ("": it did not)."""

    shape: tuple[int, int]
    cells: Ragged
    values: Ragged
    stopped: str = ""

    @property
    def scans(self) -> int:
        return len(self.cells)

    def state_after(self, scan: int) -> np.ndarray:
        """The (x_num, y_num) map after scan `scan` (-1: before the first, all 0.0)."""
        state = np.zeros(self.shape[0] * self.shape[1])
        for k in range(min(scan + 1, self.scans)):
            state[self.cells.part(k)] = self.values.part(k)
        return state.reshape(self.shape)


@dataclass(frozen=True)
class BerkeleyRunCapture:
    """One validated run of the Berkeley lab's node on one bag."""

    failure: str  # "" when the node ran to the end of the bag; "exited", "crashed", "error"
    message: str
    exit_status: int | None
    initialize_called: bool
    initialize_result: ReportedValue | None  # None when Initialize raised or never ran
    initialize_raised: str | None
    attributes: dict[str, ReportedValue]
    grid: np.ndarray | None  # float64 (x_num, y_num)
    scans: int
    callback_errors: int
    first_callback_error: str
    marker_topic: str | None
    notes: list[str]
    callback_seconds: float
    numpy_names: tuple[str, ...] = ()  # names numpy 2 removed that the run resolved as 1.x did
    ros: int = 1  # the lab's form the node ran in
    # ROS 2: every parameter the node declared -> (the value it got, its rclpy type name); the
    # launch parameters it never declared; the declared ones the launch never set
    declared: dict[str, tuple[ReportedValue, str]] = field(default_factory=dict)
    undeclared: tuple[str, ...] = ()
    unset: tuple[str, ...] = ()
    # the parameters the launch handed the node (name -> value; ROS 1: the mapper's private
    # ones, without `~`), and (ROS 2) the launch file's name
    handed: dict[str, ReportedValue] = field(default_factory=dict)
    launch_file: str = ""
    # ROS 1: the private names the node read with a default the launch did not set
    defaulted: dict[str, ReportedValue] = field(default_factory=dict)
    # the map after every scan (the replay viewer's), or why there is none
    scan_changes: ScanChanges | None = None
    scan_problem: str = ""

    @classmethod
    def of_map(
        cls,
        grid: np.ndarray | None,
        changes: ScanChanges | None = None,
        problem: str = "",
        scans: int = 0,
    ) -> BerkeleyRunCapture:
        """A clean run known only by its map (and its per-scan changes, or why there are none):
        a shipped correct map, or an in-process run the replay viewer shows."""
        return cls(
            failure="",
            message="",
            exit_status=0,
            initialize_called=True,
            initialize_result=None,
            initialize_raised=None,
            attributes={},
            grid=grid,
            scans=scans,
            callback_errors=0,
            first_callback_error="",
            marker_topic=None,
            notes=[],
            callback_seconds=0.0,
            scan_changes=changes,
            scan_problem=problem,
        )


def _map_shape(shape: Any) -> bool:
    """Whether a reported shape is a list of two positive ints of at most MAX_MAP_CELLS."""
    return (
        isinstance(shape, list)
        and len(shape) == 2
        and all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in shape)
        and shape[0] * shape[1] <= MAX_MAP_CELLS
    )


MAX_PARAMETERS = 64  # a ROS 2 run's declared parameters, and the names of each list


def _names(data: dict[str, Any], key: str) -> tuple[str, ...]:
    names = _typed(data, key, (list,))
    if len(names) > MAX_PARAMETERS or not all(isinstance(n, str) for n in names):
        msg = f"{RUN_FILE}: {key} is not a list of at most {MAX_PARAMETERS} names"
        raise CaptureError(msg)
    return tuple(n[:200] for n in names)


def _ros2_parameters(
    data: dict[str, Any],
) -> tuple[dict[str, tuple[ReportedValue, str]], tuple[str, ...], tuple[str, ...]]:
    """A ROS 2 run's declared parameters (name -> value, type), undeclared and unset names."""
    entries = _typed(data, "declared", (list,))
    if len(entries) > MAX_PARAMETERS:
        msg = f"{RUN_FILE}: more than {MAX_PARAMETERS} declared parameters"
        raise CaptureError(msg)
    declared: dict[str, tuple[ReportedValue, str]] = {}
    for entry in entries:
        if not isinstance(entry, dict):
            msg = f"{RUN_FILE}: a declared parameter is {type(entry).__name__}"
            raise CaptureError(msg)
        name, kind = _typed(entry, "name", (str,))[:200], _typed(entry, "type", (str,))[:40]
        declared[name] = (_value(entry.get("value"), f"parameter {name[:60]!r}"), kind)
    return declared, _names(data, "undeclared"), _names(data, "unset")


def _handed(data: dict[str, Any], key: str = "handed") -> dict[str, ReportedValue]:
    """A run's list of parameters by name (`handed`: a ROS 2 run's launch parameters as handed
    to the node; `defaulted`: a ROS 1 run's names read with a default); missing: none."""
    entries = data.get(key, [])
    if not isinstance(entries, list) or len(entries) > MAX_PARAMETERS:
        msg = f"{RUN_FILE}: {key} is not a list of at most {MAX_PARAMETERS} parameters"
        raise CaptureError(msg)
    handed = {}
    for entry in entries:
        if not isinstance(entry, dict):
            msg = f"{RUN_FILE}: a {key} parameter is {type(entry).__name__}"
            raise CaptureError(msg)
        name = _typed(entry, "name", (str,))[:200]
        handed[name] = _value(entry.get("value"), f"parameter {name[:60]!r}")
    return handed


def _value(data: Any, where: str) -> ReportedValue:
    if not isinstance(data, dict) or data.get("type") not in _VALUE_KINDS:
        msg = f"{where} is not a reported value"
        raise CaptureError(msg)
    kind, value, pytype = data["type"], data.get("value"), data.get("pytype", "")
    allowed: dict[str, tuple[type, ...]] = {
        "bool": (bool,),
        "int": (int, str),
        "float": (int, float, str),
        "str": (str,),
        "error": (str,),
        "none": (type(None),),
        "other": (type(None),),
    }
    if not isinstance(value, allowed[kind]) or (kind != "bool" and isinstance(value, bool)):
        msg = f"{where}: a {kind} value cannot be {type(value).__name__}"
        raise CaptureError(msg)
    if not isinstance(pytype, str):
        msg = f"{where}: its type name is not a string"
        raise CaptureError(msg)
    return ReportedValue(kind, value[:2000] if isinstance(value, str) else value, pytype[:100])


def _typed(data: dict[str, Any], key: str, kinds: tuple[type, ...]) -> Any:
    value = data.get(key)
    if not isinstance(value, kinds) or (bool not in kinds and isinstance(value, bool)):
        msg = f"{RUN_FILE}: {key} is {type(value).__name__}"
        raise CaptureError(msg)
    return value


def load_berkeley_run(folder: Path, attributes: tuple[str, ...]) -> BerkeleyRunCapture:
    """The validated run in `folder` (its run.json and, when it reports a map, capture.npz)."""
    path = folder / RUN_FILE
    if not path.is_file():
        msg = f"the run wrote no {RUN_FILE}"
        raise CaptureError(msg)
    data = _read_json(path)
    failure = _typed(data, "failure", (str,))
    if failure not in _FAILURES:
        msg = f"{RUN_FILE}: unknown failure {failure[:40]!r}"
        raise CaptureError(msg)
    init = _typed(data, "initialize", (dict,))
    called = _typed(init, "called", (bool,))
    result = init.get("result")
    raised = init.get("raised")
    if raised is not None and not isinstance(raised, str):
        msg = f"{RUN_FILE}: initialize.raised is {type(raised).__name__}"
        raise CaptureError(msg)
    reported = _typed(data, "attributes", (dict,))
    unknown = set(reported) - set(attributes)
    if unknown:
        msg = f"{RUN_FILE}: unknown attributes {sorted(unknown)[:5]}"
        raise CaptureError(msg)
    values = {
        name: _value(reported[name], f"attribute {name}") for name in attributes if name in reported
    }
    shape = data.get("map_shape")
    grid = None
    if shape is not None:
        if not _map_shape(shape):
            msg = f"{RUN_FILE}: map_shape {str(shape)[:40]} is not a 2-D shape"
            raise CaptureError(msg)
        grid = _load_map(folder, (shape[0], shape[1]))
    elif (folder / CAPTURE_FILE).exists():
        msg = f"{CAPTURE_FILE} is there but {RUN_FILE} reports no map"
        raise CaptureError(msg)
    exit_status = data.get("exit_status")
    if exit_status is not None and (
        not isinstance(exit_status, int) or isinstance(exit_status, bool)
    ):
        msg = f"{RUN_FILE}: exit_status is {type(exit_status).__name__}"
        raise CaptureError(msg)
    notes = _typed(data, "notes", (list,))
    marker = data.get("marker_topic")
    if marker is not None and not isinstance(marker, str):
        msg = f"{RUN_FILE}: marker_topic is {type(marker).__name__}"
        raise CaptureError(msg)
    ros = data.get("ros", 1)
    if ros not in (1, 2) or isinstance(ros, bool):
        msg = f"{RUN_FILE}: ros is {str(ros)[:20]!r}, expected 1 or 2"
        raise CaptureError(msg)
    declared, undeclared, unset = _ros2_parameters(data) if ros == 2 else ({}, (), ())
    scans = max(0, _typed(data, "scans", (int,)))
    try:
        changes, changes_problem = load_berkeley_scans(folder, data.get("scan_record"), scans, grid)
    except CaptureError as exc:  # the viewer's data only: the run's map is graded without it
        changes, changes_problem = None, str(exc)
    return BerkeleyRunCapture(
        failure=failure,
        message=_typed(data, "message", (str,))[:4000],
        exit_status=exit_status,
        initialize_called=called,
        initialize_result=None if result is None else _value(result, "Initialize's result"),
        initialize_raised=None if raised is None else raised[:2000],
        attributes=values,
        grid=grid,
        scans=scans,
        callback_errors=max(0, _typed(data, "callback_errors", (int,))),
        first_callback_error=_typed(data, "first_callback_error", (str,))[-2000:],
        marker_topic=None if marker is None else marker[:200],
        notes=[str(n)[:2000] for n in notes[:10]],
        numpy_names=_numpy_names(data.get("numpy_names")),
        callback_seconds=float(_typed(data, "callback_seconds", (int, float))),
        ros=ros,
        declared=declared,
        undeclared=undeclared,
        unset=unset,
        handed=_handed(data),
        launch_file=str(data.get("launch_file", ""))[:200] if ros == 2 else "",
        defaulted=_handed(data, "defaulted") if ros == 1 else {},
        scan_changes=changes,
        scan_problem=changes_problem,
    )


_SCANS_ARRAYS = {"scan_offsets": np.int64, "scan_cells": np.int32, "scan_values": np.float64}


def load_berkeley_scans(
    folder: Path, record: Any, scans: int, grid: np.ndarray | None
) -> tuple[ScanChanges | None, str]:
    """The run's per-scan changes (scans.npz, as run.json's `record` describes them) of a run of
    `scans` callbacks whose final map is `grid`: exact arrays and dtypes, at most `scans` parts
    (exactly `scans` unless recording stopped), cells inside the map, at most MAX_SCAN_CHANGES,
    and, when every scan is there, changes that rebuild `grid`. None with the reason when the
    run recorded none; a CaptureError when what it wrote is not that."""
    path = folder / SCANS_FILE
    if record is None:
        if path.exists():
            msg = f"{SCANS_FILE} is there but {RUN_FILE} reports no per-scan record"
            raise CaptureError(msg)
        if scans == 0:
            return None, "no scan reached the node's callback (is it subscribed to /scan?)"
        return None, "the node had no map after any scan"
    if not isinstance(record, dict):
        msg = f"{RUN_FILE}: scan_record is {type(record).__name__}"
        raise CaptureError(msg)
    stopped = _typed(record, "stopped", (str,))[:TEXT_LIMIT_SCANS]
    shape = record.get("shape")
    if shape is None:
        return None, f"recording the map stopped: {stopped}"
    if not _map_shape(shape):
        msg = f"{RUN_FILE}: scan_record's shape {str(shape)[:40]} is not a 2-D shape"
        raise CaptureError(msg)
    recorded = _typed(record, "scans", (int,))
    if not 0 <= recorded <= scans or (not stopped and recorded != scans):
        msg = f"{RUN_FILE}: scan_record holds {recorded} scans of a run of {scans}"
        raise CaptureError(msg)
    if not path.is_file():
        msg = f"{RUN_FILE} reports a per-scan record but there is no {SCANS_FILE}"
        raise CaptureError(msg)
    arrays = _exact_arrays(path, _SCANS_ARRAYS)
    cells = _ragged(
        arrays, "scan_offsets", "scan_cells", recorded, shape[0] * shape[1], file=SCANS_FILE
    )
    if arrays["scan_values"].shape != cells.flat.shape or cells.flat.size > MAX_SCAN_CHANGES:
        msg = f"{SCANS_FILE}: scan_values are not one value per changed voxel"
        raise CaptureError(msg)
    changes = ScanChanges(
        (shape[0], shape[1]), cells, Ragged(cells.offsets, arrays["scan_values"]), stopped
    )
    if grid is not None and not stopped:
        rebuilt = changes.state_after(recorded - 1)
        if rebuilt.shape != grid.shape or not np.array_equal(rebuilt, grid, equal_nan=True):
            msg = f"{SCANS_FILE}: the per-scan changes do not rebuild the map the run handed back"
            raise CaptureError(msg)
    return changes, ""


def load_scan_replay(path: Path, grid: np.ndarray) -> ScanChanges:
    """A shipped correct map's per-scan changes (`occugrid maps berkeley`'s replay.npz, the
    arrays of scans.npz) of the map `grid`, checked like a run's: exact arrays and dtypes, cells
    inside the map, and changes that rebuild `grid`."""
    arrays = _exact_arrays(path, _SCANS_ARRAYS)
    offsets = arrays["scan_offsets"]
    if offsets.ndim != 1 or offsets.size == 0:
        msg = f"{path.name}: scan_offsets is not a list of offsets"
        raise CaptureError(msg)
    shape = (int(grid.shape[0]), int(grid.shape[1]))
    cells = _ragged(
        arrays, "scan_offsets", "scan_cells", offsets.size - 1, grid.size, file=path.name
    )
    if arrays["scan_values"].shape != cells.flat.shape or cells.flat.size > MAX_SCAN_CHANGES:
        msg = f"{path.name}: scan_values are not one value per changed voxel"
        raise CaptureError(msg)
    changes = ScanChanges(shape, cells, Ragged(cells.offsets, arrays["scan_values"]))
    if not np.array_equal(changes.state_after(changes.scans - 1), grid, equal_nan=True):
        msg = f"{path.name}: its per-scan changes do not rebuild the map beside it"
        raise CaptureError(msg)
    return changes


def _load_map(folder: Path, shape: tuple[int, int]) -> np.ndarray:
    path = folder / CAPTURE_FILE
    if not path.is_file():
        msg = f"{RUN_FILE} reports a map but there is no {CAPTURE_FILE}"
        raise CaptureError(msg)
    try:
        with np.load(path, allow_pickle=False) as npz:
            if npz.files != [MAP_ARRAY]:
                msg = f"{CAPTURE_FILE} holds {sorted(npz.files)[:5]}, expected ['{MAP_ARRAY}']"
                raise CaptureError(msg)
            grid = npz[MAP_ARRAY]
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        msg = f"{CAPTURE_FILE} is unreadable ({exc})"
        raise CaptureError(msg) from exc
    if grid.dtype != np.float64 or grid.shape != shape:
        msg = f"{CAPTURE_FILE}: the map is {grid.dtype} {grid.shape}, expected float64 {shape}"
        raise CaptureError(msg)
    return grid
