"""Read and validate what a sandboxed run handed back, before anything is compared.

Everything here treats the files as hostile: `np.load(allow_pickle=False)`, an exact set of
arrays with exact dtypes and shapes, offsets that index inside their arrays, cells inside the
map, bounded JSON. A file that fails any check makes the submission's run invalid; it is never
executed, unpickled or trusted for a grade.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occugrid.capture import CAPTURE_FILE, ERROR_FILE, STATS_FILE
from occugrid.errors import OccugridError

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


def load_kth_capture(out: Path, shape: tuple[int, int]) -> KthCapture:
    """The validated capture in `out` of a map of `shape` (height, width)."""
    path = out / CAPTURE_FILE
    if not path.is_file():
        msg = f"the run wrote no {CAPTURE_FILE}"
        raise CaptureError(msg)
    try:
        with np.load(path, allow_pickle=False) as npz:
            if set(npz.files) != set(_KTH_ARRAYS):
                msg = f"{CAPTURE_FILE} holds {sorted(npz.files)}, expected {sorted(_KTH_ARRAYS)}"
                raise CaptureError(msg)
            arrays = {name: npz[name] for name in _KTH_ARRAYS}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        msg = f"{CAPTURE_FILE} is unreadable ({exc})"
        raise CaptureError(msg) from exc
    for name, dtype in _KTH_ARRAYS.items():
        if arrays[name].dtype != dtype:
            msg = f"{CAPTURE_FILE}: {name} is {arrays[name].dtype}, expected {np.dtype(dtype)}"
            raise CaptureError(msg)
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
    )


def _ragged(
    arrays: dict[str, np.ndarray], offsets: str, flat: str, n: int, bound: int | None = None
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
        msg = f"{CAPTURE_FILE}: {offsets} does not index {flat}"
        raise CaptureError(msg)
    if bound is not None and data.size and (data.min() < 0 or data.max() >= bound):
        msg = f"{CAPTURE_FILE}: {flat} holds cells outside the map"
        raise CaptureError(msg)
    return Ragged(off, data)
