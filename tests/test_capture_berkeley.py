"""The Berkeley runs' per-scan record (the replay viewer's data): what the recorder inside the
sandbox keeps after each scan, and how the trusted side takes a hostile scans.npz: the run's map
is still graded, the record is refused with the reason."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from berkeley_bags import drive_records, write

from grader.berkeley.lab import lab_launch
from grader.berkeley.runs import RunSpec, run_berkeley_plan
from grader.capture_validation import load_berkeley_run, load_berkeley_scans
from occugrid.sandbox_capture import BERKELEY_ATTRIBUTES, RUN_FILE, SCANS_FILE, BerkeleyRecorder

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"


class Node:
    """Stands for the student's OccupancyGrid2d: only its `_map` is read."""

    def __init__(self, grid: object) -> None:
        self._map = grid


def test_recorder_keeps_the_voxels_each_scan_changed_with_their_values() -> None:
    recorder = BerkeleyRecorder()
    grid = np.zeros((3, 4))
    node = Node(grid)
    grid[1, 2] = 0.85  # scan 0: one hit
    recorder.after_scan(node, None)
    recorder.after_scan(node, None)  # scan 1: nothing changed
    grid[1, 2] = 1.7  # scan 2: the same voxel again, and a miss at the corner
    grid[2, 3] = -0.85
    recorder.after_scan(node, None)
    arrays = recorder.arrays()
    assert arrays["scan_offsets"].tolist() == [0, 1, 1, 3]
    assert arrays["scan_cells"].tolist() == [6, 6, 11]  # C order of (x_num, y_num): ii * 4 + jj
    assert arrays["scan_values"].tolist() == [0.85, 1.7, -0.85]
    assert [a.dtype for a in arrays.values()] == [np.int64, np.int32, np.float64]
    assert recorder.record() == {"shape": [3, 4], "scans": 3, "stopped": ""}


def test_recorder_reads_a_list_of_lists_map_and_a_nan_once() -> None:
    # a hurried student's _map: nested lists, and a NaN from 0/0 that stays NaN
    node = Node([[0.0, 0.0], [0.0, 0.0]])
    recorder = BerkeleyRecorder()
    node._map[0][1] = float("nan")
    recorder.after_scan(node, None)
    recorder.after_scan(node, None)
    arrays = recorder.arrays()
    assert arrays["scan_offsets"].tolist() == [0, 1, 1]
    assert arrays["scan_cells"].tolist() == [1]
    assert np.isnan(arrays["scan_values"][0])


def test_recorder_stops_when_the_map_changes_shape_and_keeps_what_it_had() -> None:
    node = Node(np.ones((2, 2)))
    recorder = BerkeleyRecorder()
    recorder.after_scan(node, None)
    node._map = np.zeros((3, 3))  # a callback that rebuilds the map at another size
    recorder.after_scan(node, None)
    recorder.after_scan(node, None)
    assert recorder.record() == {
        "shape": [2, 2],
        "scans": 1,
        "stopped": "after scan 1 _map changed shape to (3, 3)",
    }


def test_recorder_never_breaks_the_run_when_reading_the_map_raises() -> None:
    class Fragile:
        calls = 0

        @property
        def _map(self) -> np.ndarray:  # a student's property that fails on its second read
            Fragile.calls += 1
            if Fragile.calls > 1:
                raise KeyError("grid")
            return np.ones((2, 2))

    recorder = BerkeleyRecorder()
    for _ in range(3):
        recorder.after_scan(Fragile(), None)
    assert recorder.record() == {
        "shape": [2, 2],
        "scans": 1,
        "stopped": "after scan 1 reading _map raised KeyError: 'grid'",
    }


def test_recorder_copies_a_map_the_node_updates_in_place() -> None:
    grid = np.zeros((2, 2))
    node, recorder = Node(grid), BerkeleyRecorder()
    grid[0, 0] = 1.0
    recorder.after_scan(node, None)
    grid[0, 0] = 2.0  # the same array, changed in place by the next callback
    recorder.after_scan(node, None)
    assert recorder.arrays()["scan_values"].tolist() == [1.0, 2.0]


def test_recorder_stops_past_its_limit_of_changes() -> None:
    node = Node(np.zeros((4, 4)))
    recorder = BerkeleyRecorder(limit=20)
    for k in range(3):
        node._map = np.full((4, 4), float(k + 1))  # all 16 voxels change every scan
        recorder.after_scan(node, None)
    assert recorder.record()["scans"] == 1
    assert recorder.record()["stopped"] == "the map's changes passed 20 voxels at scan 1"


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The reference's sandboxed run on a 12-scan drive: its folder (run.json, capture.npz,
    scans.npz)."""
    tmp = tmp_path_factory.mktemp("berkeley-capture")
    bag = write(tmp / "drive.bag", drive_records(steps=12))
    spec = RunSpec("drive", bag, lab_launch(1), {"random_downsample": "1.0"})
    outcome = run_berkeley_plan(REFERENCE, [spec], tmp / "out")
    assert outcome.problems == {}
    return tmp / "out" / "drive"


def test_a_sandboxed_run_hands_back_every_scan_and_they_rebuild_its_map(finished_run: Path) -> None:
    run = load_berkeley_run(finished_run, BERKELEY_ATTRIBUTES)
    changes = run.scan_changes
    assert run.scan_problem == "" and changes is not None
    assert run.scans == changes.scans == 12
    assert changes.shape == run.grid.shape == (25, 25)
    assert np.array_equal(changes.state_after(11), run.grid)
    # the first scan marks what it saw; later ones change fewer voxels than there are
    assert 0 < changes.cells.part(0).size < 625


def _hostile(finished_run: Path, tmp_path: Path, **arrays: np.ndarray) -> Path:
    folder = tmp_path / "run"
    shutil.copytree(finished_run, folder)
    with np.load(folder / SCANS_FILE) as npz:
        kept = {name: npz[name] for name in npz.files}
    kept.update(arrays)
    np.savez(folder / SCANS_FILE, **{k: v for k, v in kept.items() if v is not None})
    return folder


@pytest.mark.parametrize(
    ("arrays", "reason"),
    [
        ({"scan_values": np.zeros(1, dtype=np.float32)}, "scan_values is float32"),
        ({"extra": np.zeros(1)}, "scans.npz holds ['extra', 'scan_cells'"),
        ({"scan_cells": None}, "expected ['scan_cells', 'scan_offsets', 'scan_values']"),
        ({"scan_offsets": np.array([0, 5], dtype=np.int64)}, "scan_offsets does not index"),
    ],
)
def test_a_malformed_record_is_refused_and_the_map_still_graded(
    finished_run: Path, tmp_path: Path, arrays: dict, reason: str
) -> None:
    run = load_berkeley_run(_hostile(finished_run, tmp_path, **arrays), BERKELEY_ATTRIBUTES)
    assert run.scan_changes is None
    assert reason in run.scan_problem
    assert run.grid is not None and run.grid.shape == (25, 25)


def test_voxels_outside_the_map_are_refused(finished_run: Path, tmp_path: Path) -> None:
    with np.load(finished_run / SCANS_FILE) as npz:
        cells = npz["scan_cells"].copy()
    cells[-1] = 625  # one past the last voxel of 25 x 25
    run = load_berkeley_run(_hostile(finished_run, tmp_path, scan_cells=cells), BERKELEY_ATTRIBUTES)
    assert run.scan_problem == "scans.npz: scan_cells holds cells outside the map"


def test_changes_that_do_not_rebuild_the_final_map_are_refused(
    finished_run: Path, tmp_path: Path
) -> None:
    with np.load(finished_run / SCANS_FILE) as npz:
        values = npz["scan_values"] + 0.5  # every change half a unit off the final map
    folder = _hostile(finished_run, tmp_path, scan_values=values)
    run = load_berkeley_run(folder, BERKELEY_ATTRIBUTES)
    assert run.scan_problem == (
        "scans.npz: the per-scan changes do not rebuild the map the run handed back"
    )


def test_a_pickled_object_array_is_refused_not_loaded(finished_run: Path, tmp_path: Path) -> None:
    folder = _hostile(finished_run, tmp_path)
    np.savez(
        folder / SCANS_FILE,
        scan_offsets=np.zeros(13, dtype=np.int64),
        scan_cells=np.array([{"not": "numbers"}], dtype=object),
        scan_values=np.zeros(0),
    )
    run = load_berkeley_run(folder, BERKELEY_ATTRIBUTES)
    assert run.scan_changes is None
    assert "unreadable" in run.scan_problem and "allow_pickle" in run.scan_problem


@pytest.mark.parametrize(
    ("record", "reason"),
    [
        ({"shape": [25, 25], "scans": 11, "stopped": ""}, "holds 11 scans of a run of 12"),
        ({"shape": [25, 25], "scans": 13, "stopped": "x"}, "holds 13 scans of a run of 12"),
        ({"shape": [25, 0], "scans": 12, "stopped": ""}, "is not a 2-D shape"),
        ("everything", "scan_record is str"),
        (None, "scans.npz is there but run.json reports no per-scan record"),
    ],
)
def test_a_run_json_that_lies_about_its_record_is_refused(
    finished_run: Path, tmp_path: Path, record: object, reason: str
) -> None:
    folder = _hostile(finished_run, tmp_path)
    data = json.loads((folder / RUN_FILE).read_text())
    data["scan_record"] = record
    (folder / RUN_FILE).write_text(json.dumps(data))
    run = load_berkeley_run(folder, BERKELEY_ATTRIBUTES)
    assert run.scan_changes is None and reason in run.scan_problem
    assert run.grid is not None


def test_a_run_without_a_record_says_whether_any_scan_reached_the_node(tmp_path: Path) -> None:
    assert load_berkeley_scans(tmp_path, None, 0, None) == (
        None,
        "no scan reached the node's callback (is it subscribed to /scan?)",
    )
    assert load_berkeley_scans(tmp_path, None, 7, None) == (
        None,
        "the node had no map after any scan",
    )
