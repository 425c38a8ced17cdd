"""DD2410's replay viewers: one page per bag from a graded bag's validated captures.

The student's side is their capture's per-scan changes, the reference's side the reference's
cached run (grade) or the shipped per-scan correct maps (check); the poses and beams come from the
bag itself, read here with the kit's reader, never from what the sandboxed run reported. This
module draws no verdict of its own: the first divergence and each update's verdict are
`grader.kth.compare`'s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from grader.capture_validation import KthCapture, Ragged
from grader.kth.compare import first_changes_divergence, first_state_divergence, update_verdicts
from grader.kth.grade import BagGrade, KthGrade
from grader.viewer import (
    MapGeometry,
    MapTimeline,
    ViewerRun,
    track_from_pairs,
    viewer_entry,
    write_viewer,
)
from grader.viewer_mcap import write_replay_mcap
from occugrid.assignments.kth import (
    COURSE,
    KthRun,
    KthSetup,
    laser_mounting,
    laser_pose,
    read_pairs,
)
from occugrid.grid import KTH_CELLS
from occugrid.sandbox_capture import KthRecorder, diff_arrays


def kth_geometry(setup: KthSetup) -> MapGeometry:
    g = setup.geometry
    return MapGeometry(
        width=int(g["width"]),
        height=int(g["height"]),
        resolution=float(g["resolution"]),
        origin_x=float(g["map_origin_x"]),
        origin_y=float(g["map_origin_y"]),
    )


def timeline(capture: KthCapture) -> MapTimeline:
    """A capture's map scan by scan, as the viewer replays it."""
    return MapTimeline(KTH_CELLS.unknown, capture.diffs, capture.diff_values)


def capture_of_run(run: KthRun, recorder: KthRecorder) -> KthCapture:
    """An in-process run (`occugrid run kth` of the student's own code on their own machine, or a
    bench) as the capture a page is made from; the grader's pages come from validated sandbox
    captures only."""
    arrays = diff_arrays(recorder)
    offsets = arrays["diff_offsets"]
    updates = np.concatenate([[0], np.cumsum([u.data.size for u in run.updates])])
    data = [u.data for u in run.updates]
    written = recorder.occupied_cells
    occupied = np.concatenate([[0], np.cumsum([c.size for c in written])]).astype(np.int64)
    return KthCapture(
        final=run.grid.astype(np.int8),
        inflated=(run.inflated if run.inflated is not None else run.grid).astype(np.int8),
        stamps=np.asarray(run.stamps, dtype=np.int64),
        update_rects=np.array(
            [[u.x, u.y, u.width, u.height] for u in run.updates], dtype=np.int64
        ).reshape(-1, 4),
        update_data=Ragged(
            updates.astype(np.int64),
            np.concatenate(data).astype(np.int8) if data else np.zeros(0, dtype=np.int8),
        ),
        diffs=Ragged(offsets, arrays["diff_cells"]),
        diff_values=Ragged(offsets, arrays["diff_values"]),
        occupied_writes=Ragged(
            occupied,
            np.concatenate(written).astype(np.int32) if written else np.zeros(0, dtype=np.int32),
        ),
        stats={},
    )


def has_scan_data(capture: KthCapture) -> bool:
    """Whether the capture's per-scan changes rebuild its final map (a stand-in made from maps
    alone, like check's correct maps, does not)."""
    state = np.full(capture.final.size, KTH_CELLS.unknown, dtype=np.int8)
    for k in range(capture.scans):
        state[capture.diffs.part(k)] = capture.diff_values.part(k)
    return bool(np.array_equal(state, capture.final.reshape(-1)))


def kth_view(
    bag: Path,
    result: BagGrade,
    *,
    title: str,
    setup: KthSetup = COURSE,
    update_rule: str = "full",
) -> ViewerRun:
    """The page of one graded bag whose run gave a capture (`result.mine`) or failed after some
    scans (`result.partial`: the page then ends at the scan it failed in)."""
    mine, right = result.mine, result.right
    if mine is None and result.partial is None:
        msg = f"{result.bag}: the run gave nothing to replay"
        raise ValueError(msg)
    pairs = read_pairs(bag, setup)[0]
    mounting = None
    if setup.laser_frame is not None and pairs:
        mounting = laser_mounting(bag, pairs[0][1].child_frame_id, setup.laser_frame)
    poses = [laser_pose(odom, mounting) for _, odom in pairs]
    reference = right if right is not None and has_scan_data(right) else None
    notes = []
    if reference is None:
        notes.append(
            "No per-scan reference for this bag: the page shows your map only (the first "
            "divergence needs the reference's map after every scan)."
        )
    view = ViewerRun(
        lab="kth",
        run=result.bag,
        title=title,
        geometry=kth_geometry(setup),
        track=track_from_pairs(pairs, poses, str(setup.geometry["frame_id"])),
        mine=MapTimeline(KTH_CELLS.unknown, *result.partial) if mine is None else timeline(mine),
        right=None if reference is None else timeline(reference),
        first_divergence=None,
        notes=notes,
    )
    if mine is None:  # the run failed: in the scan after the last one it finished
        cells, values = result.partial  # type: ignore[misc]
        if reference is not None:
            view.first_divergence = first_changes_divergence(
                (cells, values), (reference.diffs, reference.diff_values), reference.final.size
            )
        if len(cells) < view.track.scans:
            view.crash_scan = len(cells)
            view.crash_message = result.problem
        else:
            view.notes.append(f"Every scan finished; then the run failed: {result.problem}")
        return view
    if reference is not None:
        view.first_divergence = first_state_divergence(mine, reference)
    comparison = result.comparison
    view.first_wrong_update = None if comparison is None else comparison.updates.first_scan
    view.update_rects = mine.update_rects
    view.update_data = mine.update_data
    view.update_ok = update_verdicts(mine, update_rule)
    return view


def write_kth_viewers(
    grade: KthGrade,
    bags: list[Path],
    out: Path,
    setup: KthSetup = COURSE,
    *,
    mcap: bool = False,
) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """`out/viewers/<bag>.html` for every bag whose run gave a capture, or failed after leaving
    valid per-scan changes (with `mcap`, also the replay as a ROS 2 bag,
    `out/viewers/<bag>_replay/`); returns the entries of results.json's extra_data.viewers and,
    per bag without a page, why."""
    by_name = {bag.stem: bag for bag in bags}
    entries: list[dict[str, Any]] = []
    missing: dict[str, str] = {}
    for result in grade.bags:
        if result.mine is None and result.partial is None:
            why = result.problem.splitlines()[0] if result.problem else "it gave nothing"
            missing[result.bag] = f"the run left no map to replay ({why})"
            continue
        title = f"DD2410 Mapping replay: {grade.submission.name} on {result.bag}"
        view = kth_view(
            by_name[result.bag], result, title=title, setup=setup, update_rule=grade.update_rule
        )
        write_viewer(view, out)
        if mcap:
            write_replay_mcap(view, out)
        entries.append(viewer_entry(view))
    return entries, missing
