"""The capture a solution's process hands back, and the grader's validation of it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grader.capture_validation import CaptureError, load_kth_capture, read_error, read_milestone
from grader.kth.compare import check_updates, compare_kth
from occugrid.grid import GridMap, observing_writes, written_cells
from occugrid.sandbox_capture import CAPTURE_FILE, MILESTONE_FILES, capture_kth, main

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "kth" / "mapping.py"
SUBMISSIONS = ROOT / "tests" / "submissions" / "kth"


def test_write_observer_sees_scalars_arrays_and_blocks() -> None:
    grid = GridMap(width=4, height=3)
    seen = []
    with observing_writes(lambda g, x, y, v: seen.append(written_cells(g, x, y, v))):
        grid[1, 2] = -2
        grid[np.array([0, 3]), np.array([1, -1])] = 0
        grid[0:2, 1:3] = np.array([[1, 2], [3, 4]], dtype=np.int8)
    grid[0, 0] = 5  # not observed any more
    assert [(c.tolist(), v.tolist()) for c, v in seen] == [
        ([9], [-2]),
        ([4, 11], [0, 0]),
        ([4, 5, 8, 9], [1, 2, 3, 4]),
    ]


@pytest.fixture
def reference_capture(tiny_bag: Path, tmp_path: Path):
    out = tmp_path / "ref"
    out.mkdir()
    capture_kth(tiny_bag, REFERENCE, out)
    return out


def test_capture_rebuilds_the_final_map_scan_by_scan(reference_capture: Path) -> None:
    cap = load_kth_capture(reference_capture, (300, 300))
    assert cap.scans == 2
    state = np.full(300 * 300, -1, dtype=np.int8)
    for k in range(cap.scans):
        state[cap.diffs.part(k)] = cap.diff_values.part(k)
    assert np.array_equal(state.reshape(300, 300), cap.final)
    # every endpoint written occupied is occupied in the final map or cleared by a later scan
    assert set(cap.occupied_writes.part(1).tolist()) <= set(np.flatnonzero(cap.final == -2))
    assert check_updates(cap).passed
    assert cap.stats["scans"] == 2


def test_a_capture_says_when_its_start_up_and_first_callback_ended(
    reference_capture: Path,
) -> None:
    started = read_milestone(reference_capture, MILESTONE_FILES["started"])
    first = read_milestone(reference_capture, MILESTONE_FILES["first callback"])
    assert started is not None and first is not None
    assert set(started) == set(first) == {"seconds", "cpu_seconds"}
    assert started["seconds"] <= first["seconds"]
    assert started["cpu_seconds"] <= first["cpu_seconds"]
    stats = load_kth_capture(reference_capture, (300, 300)).stats
    assert 0 < stats["callback_cpu_seconds"] <= stats["cpu_seconds"]


@pytest.mark.parametrize(
    "text",
    [
        "",
        "[1.0, 2.0]",
        '{"seconds": 1.5}',
        '{"seconds": -1, "cpu_seconds": 0.5}',
        '{"seconds": true, "cpu_seconds": 0.5}',
        '{"seconds": "1.5", "cpu_seconds": 0.5}',
        '{"seconds": 1e999, "cpu_seconds": 0.5}',
    ],
)
def test_a_malformed_milestone_counts_as_not_reached(tmp_path: Path, text: str) -> None:
    (tmp_path / "started.json").write_text(text)
    assert read_milestone(tmp_path, "started.json") is None


def test_a_milestone_reads_back_its_numbers_and_a_missing_one_is_none(tmp_path: Path) -> None:
    (tmp_path / "started.json").write_text('{"seconds": 2, "cpu_seconds": 0.25}')
    assert read_milestone(tmp_path, "started.json") == {"seconds": 2.0, "cpu_seconds": 0.25}
    assert read_milestone(tmp_path, "first_callback.json") is None


def test_reference_against_itself_passes_everything(reference_capture: Path) -> None:
    cap = load_kth_capture(reference_capture, (300, 300))
    result = compare_kth(cap, cap)
    assert result.c_passed and result.e_passed
    assert result.occupied.first_scan is None


def _rewrite(out: Path, **changes: np.ndarray) -> None:
    with np.load(out / CAPTURE_FILE, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays.update(changes)
    (out / CAPTURE_FILE).unlink()
    np.savez(out / CAPTURE_FILE, **arrays)


def test_wrong_dtype_is_invalid(reference_capture: Path) -> None:
    _rewrite(reference_capture, final=np.zeros((300, 300), dtype=np.float64))
    with pytest.raises(CaptureError, match="final is float64, expected int8"):
        load_kth_capture(reference_capture, (300, 300))


def test_offsets_past_the_data_are_invalid(reference_capture: Path) -> None:
    _rewrite(reference_capture, diff_offsets=np.array([0, 5, 10**9], dtype=np.int64))
    with pytest.raises(CaptureError, match="diff_offsets does not index diff_cells"):
        load_kth_capture(reference_capture, (300, 300))


def test_cells_outside_the_map_are_invalid(reference_capture: Path) -> None:
    with np.load(reference_capture / CAPTURE_FILE) as npz:
        cells = npz["occupied_cells"].copy()
    cells[0] = 300 * 300
    _rewrite(reference_capture, occupied_cells=cells)
    with pytest.raises(CaptureError, match="occupied_cells holds cells outside the map"):
        load_kth_capture(reference_capture, (300, 300))


def test_a_pickled_object_array_is_refused_not_loaded(reference_capture: Path) -> None:
    _rewrite(reference_capture, stamps=np.array([object(), object()], dtype=object))
    with pytest.raises(CaptureError, match="unreadable"):
        load_kth_capture(reference_capture, (300, 300))


def test_missing_capture_and_garbage_json(tmp_path: Path) -> None:
    with pytest.raises(CaptureError, match=r"wrote no capture\.npz"):
        load_kth_capture(tmp_path, (300, 300))
    (tmp_path / "error.json").write_text("{not json")
    with pytest.raises(CaptureError, match="not valid JSON"):
        read_error(tmp_path)


def test_a_crashing_solution_leaves_its_traceback(tiny_bag: Path, tmp_path: Path) -> None:
    solution = tmp_path / "mapping.py"
    solution.write_text(
        "class Mapping:\n"
        "    def __init__(self, *a, **k):\n        pass\n"
        "    def update_map(self, grid_map, pose, scan):\n        return 1 / 0\n"
    )
    status = main(
        ["kth", "--solution", str(solution), "--bag", str(tiny_bag), "--out", str(tmp_path)]
    )
    assert status == 4
    error = read_error(tmp_path)
    assert error is not None and error["kind"] == "exception"
    assert "ZeroDivisionError" in error["message"] and "mapping.py" in error["message"]


def test_stale_update_is_caught_with_the_cell_named(tiny_bag: Path, tmp_path: Path) -> None:
    capture_kth(tiny_bag, SUBMISSIONS / "stale_update.py", tmp_path)
    verdict = check_updates(load_kth_capture(tmp_path, (300, 300)))
    assert not verdict.passed and verdict.first_scan == 0
    assert verdict.detail.startswith("scan 0: the update says -1 at cell (")
    assert "but the map holds -2 after the scan" in verdict.detail
