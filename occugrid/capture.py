"""What a solution's process hands back to the grader: its outputs as plain arrays, never code.

`python -m occugrid.capture kth --solution mapping.py --bag stage.bag --out DIR` runs inside the
sandbox. It replays the bag through the solution and writes `DIR/capture.npz` (numeric arrays
only, so `np.load(..., allow_pickle=False)` can read it) and `DIR/stats.json`; when the solution
fails, `DIR/error.json` says how. The grader validates all of it before it compares anything:
this module runs next to untrusted code and decides nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from occugrid.errors import OccugridError
from occugrid.grid import KTH_CELLS, GridMap, written_cells

CAPTURE_FILE = "capture.npz"
STATS_FILE = "stats.json"
ERROR_FILE = "error.json"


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


def _ragged(parts: list[np.ndarray], dtype: type) -> tuple[np.ndarray, np.ndarray]:
    offsets = np.zeros(len(parts) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(p) for p in parts])
    flat = np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype=dtype)
    return offsets, flat


def capture_kth(bag: Path, solution: Path, out: Path, class_name: str = "Mapping") -> None:
    """Replay `bag` through `solution` and write what it produced into `out`."""
    from occugrid.assignments.kth import run_kth  # noqa: PLC0415  # after argument checks

    recorder = KthRecorder()
    run = run_kth(bag, solution, class_name, recorder=recorder)
    diff_offsets, diff_cells = _ragged(recorder.diff_cells, np.int32)
    _, diff_values = _ragged(recorder.diff_values, np.int8)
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
        "diff_offsets": diff_offsets,
        "diff_cells": diff_cells,
        "diff_values": diff_values,
        "occupied_offsets": occ_offsets,
        "occupied_cells": occ_cells,
    }
    np.savez(out / CAPTURE_FILE, allow_pickle=False, **arrays)
    (out / STATS_FILE).write_text(json.dumps(run.stats()))


def _write_error(out: Path, kind: str, message: str) -> None:
    (out / ERROR_FILE).write_text(json.dumps({"kind": kind, "message": message[-4000:]}))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m occugrid.capture")
    parser.add_argument("lab", choices=["kth"])
    parser.add_argument("--solution", type=Path, required=True)
    parser.add_argument("--bag", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--class", dest="class_name", default="Mapping")
    args = parser.parse_args(argv)
    try:
        capture_kth(args.bag, args.solution, args.out, args.class_name)
    except OccugridError as exc:
        _write_error(args.out, type(exc).__name__, str(exc))
        return 3
    except Exception:  # the solution's own failure: its traceback is the student's feedback
        _write_error(args.out, "exception", traceback.format_exc())
        return 4
    return 0


if __name__ == "__main__":
    sys.exit(main())
