"""The scan-by-scan replay viewer: one self-contained `viewer.html` per bag run.

The page shows, at scan k, the student's map after scan k beside the reference's and their
difference (in the colours of the report's diff images), the scan's rays and end points, the
robot's pose and path, the frames, the scan's stamp and index; for DD2410 the update rectangle the
scan published and whether it was right. Everything it needs is embedded: the data as one gzip
compressed, base64 encoded binary blob (a JSON header naming typed arrays), decoded in the browser
with `DecompressionStream`; the script and style come from `viewer_page.js` / `viewer_page.css`
beside this module, inlined. It fetches nothing, so it works from `file://` with no network.

The maps travel as per-scan changes (flat cell indices and their new values), from validated
captures only: this module never reads what a sandboxed run wrote itself, and it never grades (the
first divergence and the verdict of each update are the grader's, handed in). A run too long for
`MAX_PAGE_BYTES` keeps every Nth scan (and every scan the page points at) and says so.
"""

from __future__ import annotations

import base64
import gzip
import html
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grader.capture_validation import Ragged
from occugrid.errors import OccugridError
from occugrid.grid import get_yaw
from occugrid.render import (
    DIFF_EXTRA,
    DIFF_MISSING,
    DIFF_OTHER,
    KTH_OTHER,
    KTH_PALETTE,
)
from occugrid.replay import stamp_ns

MAX_PAGE_BYTES = 5 * 1024 * 1024
VIEWERS_DIR = "viewers"
PAGE_SCRIPT = Path(__file__).with_name("viewer_page.js")
PAGE_STYLE = Path(__file__).with_name("viewer_page.css")
DIFF_NEAR = (255, 205, 120)  # Berkeley: differs by at most one update step (as report.py)


class ViewerError(OccugridError):
    """A viewer page cannot be made from what it was given."""


@dataclass(frozen=True)
class MapGeometry:
    """Where the map's cells are: `width` x `height` cells of `resolution` metres from the origin
    (the corner of cell (0, 0); `resolution_y` along y when it differs); `layout` says how a flat
    index is a cell: "row_y" (DD2410, index = y * width + x) or "x_major" (Berkeley,
    index = x * height + y)."""

    width: int
    height: int
    resolution: float
    origin_x: float
    origin_y: float
    layout: str = "row_y"
    resolution_y: float | None = None  # Berkeley: a voxel's size along y, when not `resolution`


@dataclass
class MapTimeline:
    """One side's map scan by scan: part k of the ragged arrays is what scan k changed."""

    initial: float  # every cell's value before the first scan
    changes: Ragged  # int32 flat cell indices: part k is what scan k changed
    new_values: Ragged  # their values: int8 (DD2410) or float64 (Berkeley log-odds)

    @property
    def offsets(self) -> np.ndarray:
        return self.changes.offsets

    @property
    def cells(self) -> np.ndarray:
        return self.changes.flat

    @property
    def values(self) -> np.ndarray:
        return self.new_values.flat

    @property
    def scans(self) -> int:
        return len(self.offsets) - 1

    def state_after(self, scan: int, size: int) -> np.ndarray:
        """The flat map of `size` cells after scan `scan` (before the first scan: -1)."""
        state = np.full(size, self.initial, dtype=self.values.dtype)
        for k in range(min(scan + 1, self.scans)):
            state[self.changes.part(k)] = self.new_values.part(k)
        return state


@dataclass
class ScanTrack:
    """What the bag says of each replayed scan: stamp, the laser's pose in the map's frame, its
    beams. `angles` is (n, 2): angle_min and angle_increment; `limits` (n, 2): range_min and
    range_max; `ranges` ragged like a timeline."""

    stamps: np.ndarray  # (n,) int64 ns
    poses: np.ndarray  # (n, 3) float64 x, y, yaw
    angles: np.ndarray
    limits: np.ndarray
    range_offsets: np.ndarray  # (n + 1,) int64
    ranges: np.ndarray  # float32
    frames: dict[str, str] = field(default_factory=dict)  # map, odom, base, laser

    @property
    def scans(self) -> int:
        return len(self.stamps)


@dataclass
class ViewerRun:
    """Everything one page shows. `mine` may cover fewer scans than `track` when the run crashed
    (`crash_scan` is then the scan it crashed in); `right` is None when there is no reference."""

    lab: str  # "kth" or "berkeley"
    run: str
    title: str
    geometry: MapGeometry
    track: ScanTrack
    mine: MapTimeline
    right: MapTimeline | None
    first_divergence: int | None
    first_wrong_update: int | None = None
    update_rects: np.ndarray | None = None  # DD2410: (n, 4) x, y, width, height
    update_ok: np.ndarray | None = None  # DD2410: (n,) bool, the update of scan k was right
    update_data: Ragged | None = None  # DD2410: each update's data (the mcap export has them)
    crash_scan: int | None = None
    crash_message: str = ""
    step: float = 0.0  # Berkeley: the update step the diff's light orange admits
    notes: list[str] = field(default_factory=list)


def track_from_pairs(pairs: list[tuple[Any, Any]], poses: list[Any], map_frame: str) -> ScanTrack:
    """The ScanTrack of DD2410's (scan, odometry) pairs and the poses `update_map` got."""
    n = len(pairs)
    lengths = [len(scan.ranges) for scan, _ in pairs]
    offsets = np.zeros(n + 1, dtype=np.int64)
    offsets[1:] = np.cumsum(lengths)
    ranges = (
        np.concatenate([np.asarray(scan.ranges, dtype=np.float32) for scan, _ in pairs])
        if n
        else np.zeros(0, dtype=np.float32)
    )
    frames = {"map": map_frame}
    if n:
        scan, odom = pairs[0]
        frames |= {
            "odom": odom.header.frame_id,
            "base": odom.child_frame_id,
            "laser": scan.header.frame_id,
        }
    return ScanTrack(
        stamps=np.array([stamp_ns(scan) for scan, _ in pairs], dtype=np.int64),
        poses=np.array(
            [[p.pose.position.x, p.pose.position.y, get_yaw(p.pose.orientation)] for p in poses],
            dtype=np.float64,
        ).reshape(n, 3),
        angles=np.array(
            [[scan.angle_min, scan.angle_increment] for scan, _ in pairs], dtype=np.float64
        ).reshape(n, 2),
        limits=np.array(
            [[scan.range_min, scan.range_max] for scan, _ in pairs], dtype=np.float64
        ).reshape(n, 2),
        range_offsets=offsets,
        ranges=ranges,
        frames=frames,
    )


def kept_scans(scans: int, stride: int, always: list[int | None]) -> np.ndarray:
    """Every `stride`th scan, the last, and the scans in `always` (those the page points at)."""
    kept = set(range(0, scans, stride)) | {scans - 1} if scans else set()
    kept |= {k for k in always if k is not None and 0 <= k < scans}
    return np.array(sorted(kept), dtype=np.int64)


def _subsample(timeline: MapTimeline, kept: np.ndarray, size: int) -> MapTimeline:
    """The timeline's changes between consecutive kept scans (what kept scan i changed since the
    kept scan before it), scans past the timeline's end left out."""
    kept = kept[kept < timeline.scans]
    if len(kept) == timeline.scans:
        return timeline
    state = np.full(size, timeline.initial, dtype=timeline.values.dtype)
    shown = state.copy()
    offsets, cells, values = [0], [], []
    k = 0
    for target in kept:
        while k <= target:
            part = slice(timeline.offsets[k], timeline.offsets[k + 1])
            state[timeline.cells[part]] = timeline.values[part]
            k += 1
        changed = np.flatnonzero(state != shown)
        cells.append(changed.astype(np.int32))
        values.append(state[changed])
        shown[changed] = state[changed]
        offsets.append(offsets[-1] + changed.size)
    ragged = np.array(offsets, dtype=np.int64)
    flat_cells = np.concatenate(cells) if cells else np.zeros(0, dtype=np.int32)
    flat_values = np.concatenate(values) if values else np.zeros(0, dtype=timeline.values.dtype)
    return MapTimeline(timeline.initial, Ragged(ragged, flat_cells), Ragged(ragged, flat_values))


def _pack(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> bytes:
    """The page's blob: a little-endian uint32 header length, the JSON header (the meta and,
    per array, its dtype, byte offset and length), then the arrays, each 8-byte aligned."""
    layout: dict[str, list[Any]] = {}
    body = bytearray()
    for name, array in arrays.items():
        data = np.ascontiguousarray(array).astype(array.dtype.newbyteorder("<"), copy=False)
        layout[name] = [data.dtype.name, len(body), int(data.size)]
        body += data.tobytes()
        body += b"\0" * (-len(body) % 8)
    header = json.dumps({"meta": meta, "arrays": layout}, allow_nan=False).encode()
    header += b" " * (-(len(header) + 4) % 8)
    return len(header).to_bytes(4, "little") + header + bytes(body)


def _page_arrays(view: ViewerRun, kept: np.ndarray) -> dict[str, np.ndarray]:
    track, size = view.track, view.geometry.width * view.geometry.height
    arrays: dict[str, np.ndarray] = {
        "kept": kept.astype(np.uint32),
        "stamps": track.stamps.astype(np.int64),
        "poses": track.poses.astype(np.float64).reshape(-1),
        "angles": track.angles[kept].astype(np.float64).reshape(-1),
        "limits": track.limits[kept].astype(np.float64).reshape(-1),
    }
    lengths = np.diff(track.range_offsets)[kept]
    arrays["range_offsets"] = np.concatenate([[0], np.cumsum(lengths)]).astype(np.uint32)
    beams = [track.ranges[track.range_offsets[k] : track.range_offsets[k + 1]] for k in kept]
    arrays["ranges"] = (np.concatenate(beams) if beams else np.zeros(0, dtype=np.float32)).astype(
        np.float32
    )
    sides = {"mine": view.mine, "right": view.right}
    for side, timeline in sides.items():
        if timeline is None:
            continue
        sub = _subsample(timeline, kept, size)
        arrays[f"{side}_offsets"] = sub.offsets.astype(np.uint32)
        arrays[f"{side}_cells"] = sub.cells.astype(np.uint32)
        arrays[f"{side}_values"] = sub.values
    if view.update_rects is not None and view.update_ok is not None:
        shown = kept[kept < len(view.update_rects)]
        arrays["update_rects"] = view.update_rects[shown].astype(np.int32).reshape(-1)
        arrays["update_ok"] = view.update_ok[shown].astype(np.uint8)
    return arrays


def _meta(view: ViewerRun, stride: int, shown: int) -> dict[str, Any]:
    g = view.geometry
    notes = list(view.notes)
    if stride > 1:
        notes.append(
            f"This run has {view.track.scans} scans, too many for one page: it shows one scan "
            f"in {stride} ({shown} scans, with those the buttons point at)."
        )
    return {
        "lab": view.lab,
        "run": view.run,
        "title": view.title,
        "scans": view.track.scans,
        "mine_scans": view.mine.scans,
        "stride": stride,
        "geometry": {
            "width": g.width,
            "height": g.height,
            "resolution": g.resolution,
            "origin_x": g.origin_x,
            "origin_y": g.origin_y,
            "layout": g.layout,
            "resolution_y": g.resolution if g.resolution_y is None else g.resolution_y,
        },
        "frames": view.track.frames,
        "first_divergence": view.first_divergence,
        "first_wrong_update": view.first_wrong_update,
        "crash_scan": view.crash_scan,
        "crash_message": view.crash_message[:4000],
        "has_reference": view.right is not None,
        "initial": view.mine.initial,
        "step": view.step,
        "notes": notes,
        "palette": {
            "kth": {str(k): list(v) for k, v in KTH_PALETTE.items()},
            "kth_other": list(KTH_OTHER),
            "missing": list(DIFF_MISSING),
            "extra": list(DIFF_EXTRA),
            "other": list(DIFF_OTHER),
            "near": list(DIFF_NEAR),
        },
    }


def viewer_html(view: ViewerRun, max_bytes: int = MAX_PAGE_BYTES) -> str:
    """The page, at most `max_bytes` long: with every scan when they fit, else every Nth."""
    stride = 1
    always = [view.first_divergence, view.first_wrong_update, view.crash_scan]
    if view.crash_scan is not None:
        always.append(view.crash_scan - 1)
    # a crashed run's page ends at the scan it crashed in
    scans = view.track.scans
    if view.crash_scan is not None:
        scans = min(view.crash_scan + 1, scans)
    while True:
        kept = kept_scans(scans, stride, always)
        meta = _meta(view, stride, len(kept))
        blob = _pack(meta, _page_arrays(view, kept))
        data = base64.b64encode(gzip.compress(blob, compresslevel=6, mtime=0)).decode()
        page = _page(view, data, meta["notes"])
        if len(page.encode()) <= max_bytes or stride >= max(1, view.track.scans):
            return page
        stride *= 2


def _page(view: ViewerRun, data: str, notes: list[str]) -> str:
    title = html.escape(view.title)
    script = PAGE_SCRIPT.read_text(encoding="utf-8")
    style = PAGE_STYLE.read_text(encoding="utf-8")
    return "\n".join(
        [
            "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
            f"<title>{title}</title>",
            f"<style>{style}</style></head><body>",
            f"<main id='viewer' data-lab='{html.escape(view.lab)}' data-scan='' "
            "data-first-divergence='' data-ready='false'>",
            f"<h1>{title}</h1>",
            *(f"<p class='note'>{html.escape(note)}</p>" for note in notes),
            "<noscript>This viewer needs JavaScript (any current browser).</noscript>",
            "<div id='status' role='status'>Decoding the replay...</div>",
            "</main>",
            f"<script id='viewer-data' type='application/octet-stream'>{data}</script>",
            f"<script>{script}</script>",
            "</body></html>",
        ]
    )


def write_viewer(view: ViewerRun, folder: Path) -> Path:
    """`folder/viewers/<run>.html`, written whole (renamed into place)."""
    if not view.run or "/" in view.run or view.run.startswith("."):
        msg = f"{view.run!r} cannot name a viewer page (a bag run's name without '/')"
        raise ViewerError(msg)
    out = folder / VIEWERS_DIR
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{view.run}.html"
    partial = out / f".{view.run}.html.partial"
    partial.write_text(viewer_html(view), encoding="utf-8")
    partial.replace(path)
    return path


def viewer_entry(view: ViewerRun) -> dict[str, Any]:
    """What results.json's extra_data.viewers lists of a page (the report layout's contract)."""
    return {
        "run": view.run,
        "path": f"{VIEWERS_DIR}/{view.run}.html",
        "first_divergence": view.first_divergence,
    }
