"""Berkeley lab 6's replay viewers: one page per bag run and per targeted scan of checkpoint 2.

The student's side is their run's per-scan changes (`ScanChanges`, validated by
`grader.capture_validation`), the reference's side the reference's cached run (grade) or the
shipped per-scan correct maps (check: `replay.npz` beside each `map.npy`); the poses and beams
come from the bag itself, read here with the kit's reader and TF buffer, never from what the
sandboxed run reported. This module never runs or imports the node and decides no test: the
first divergence it marks is where the run's own test (the grader's, applied to the maps after
each scan) first fails for good: a voxel off by more than EXACT on a targeted scan, the bag
tolerances of `checkpoint2.bag_within` on a bag.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from grader.berkeley.checkpoint2 import bag_disagreement, bag_within
from grader.berkeley.grade import (
    BAG_TOLERANCE,
    EXACT,
    SIGN_TOLERANCE,
    BerkeleyGrade,
    ReplayRun,
    logit,
)
from grader.capture_validation import BerkeleyRunCapture, Ragged, ScanChanges, load_scan_replay
from grader.viewer import MapGeometry, MapTimeline, ScanTrack, ViewerRun, viewer_entry, write_viewer
from grader.viewer_mcap import write_replay_mcap
from occugrid.assignments.berkeley import SCAN_TYPE, TF_TYPE, BerkeleyRun, stamp_ns
from occugrid.errors import OccugridError
from occugrid.recording import feed_tf, read_for_replay
from occugrid.ros.tfbuffer import TransformBuffer, TransformException
from occugrid.sandbox_capture import BerkeleyRecorder

STEP = abs(logit(0.7))  # one update step of the launch defaults (the report's diff images)
SENSOR_TOPIC = "/scan"
FIXED_FRAME = "odom"  # the launch defaults' frames, whose transform the lab's node looks up
SENSOR_FRAME = "base_link"


def berkeley_geometry(
    shape: tuple[int, int], bounds: tuple[float, float, float, float]
) -> MapGeometry:
    """A (x_num, y_num) map over `bounds` (x_min, x_max, y_min, y_max): flat index
    ii * y_num + jj."""
    x_num, y_num = shape
    x_min, x_max, y_min, y_max = bounds
    return MapGeometry(
        width=x_num,
        height=y_num,
        resolution=(x_max - x_min) / x_num,
        resolution_y=(y_max - y_min) / y_num,
        origin_x=x_min,
        origin_y=y_min,
        layout="x_major",
    )


def berkeley_track(
    bag: Path, fixed: str = FIXED_FRAME, sensor: str = SENSOR_FRAME, topic: str = SENSOR_TOPIC
) -> ScanTrack:
    """The scans the node is given (those the kit's replay delivers on `topic`) and, at each, the
    pose the lab's node looks up: `fixed` to `sensor` at the latest time the bag's TF has (NaN
    where the bag has none yet)."""
    records, _ = read_for_replay(bag)
    tf = TransformBuffer()
    for record in records:  # latched: the node knows the static frames before its first scan
        if record.topic == "/tf_static" and record.msgtype == TF_TYPE:
            feed_tf(tf, record.msg, True)
    stamps, poses, angles, limits, ranges = [], [], [], [], []
    laser = ""
    for record in records:
        if record.topic == "/tf" and record.msgtype == TF_TYPE:
            feed_tf(tf, record.msg, False)
            continue
        if record.topic != topic or record.msgtype != SCAN_TYPE:
            continue
        scan = record.msg
        laser = laser or str(scan.header.frame_id)
        stamps.append(stamp_ns(scan.header.stamp))
        try:
            value = tf.lookup(fixed, sensor, 0)
        except TransformException:
            poses.append((math.nan, math.nan, math.nan))
        else:
            qx, qy, qz, qw = (float(v) for v in value.rotation)
            yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
            poses.append((float(value.translation[0]), float(value.translation[1]), yaw))
        angles.append((scan.angle_min, scan.angle_increment))
        limits.append((scan.range_min, scan.range_max))
        ranges.append(np.asarray(scan.ranges, dtype=np.float32))
    n = len(stamps)
    offsets = np.zeros(n + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([r.size for r in ranges])
    return ScanTrack(
        stamps=np.array(stamps, dtype=np.int64),
        poses=np.array(poses, dtype=np.float64).reshape(n, 3),
        angles=np.array(angles, dtype=np.float64).reshape(n, 2),
        limits=np.array(limits, dtype=np.float64).reshape(n, 2),
        range_offsets=offsets,
        ranges=np.concatenate(ranges) if ranges else np.zeros(0, dtype=np.float32),
        frames={"map": fixed, "odom": fixed, "base": sensor, "laser": laser},
    )


def timeline(changes: ScanChanges) -> MapTimeline:
    """A run's map scan by scan, as the viewer replays it (every voxel 0.0 before the first)."""
    return MapTimeline(0.0, changes.cells, changes.values)


def first_divergence(
    mine: ScanChanges,
    right: ScanChanges,
    *,
    exact: bool,
    tolerance: float = BAG_TOLERANCE,
    sign_tolerance: float = SIGN_TOLERANCE,
    ros: int = 1,
) -> int | None:
    """Where the maps part, over the scans both recorded, by the run's own test. A targeted scan
    (`exact`): the first scan after which a voxel differs by more than EXACT (a NaN voxel
    always differs). A bag: the first scan from which the map fails the bag test
    (`checkpoint2.bag_within` with these tolerances) after every later scan as well, so that a
    map which passes at the end never parts, and one whose few first voxels happen to be off
    parts where it goes wrong for good. None: they never part."""
    if mine.shape != right.shape:
        return 0 if mine.scans and right.scans else None
    a = np.zeros(mine.shape[0] * mine.shape[1])
    b = np.zeros_like(a)
    failing_since = None
    for k in range(min(mine.scans, right.scans)):
        a[mine.cells.part(k)] = mine.values.part(k)
        b[right.cells.part(k)] = right.values.part(k)
        if exact:
            with np.errstate(invalid="ignore"):
                if np.any(np.isnan(a) | (np.abs(a - b) > EXACT)):
                    return k
            continue
        counts = bag_disagreement(a.reshape(mine.shape), b.reshape(mine.shape), ros)
        if bag_within(counts, tolerance, sign_tolerance):
            failing_since = None
        elif failing_since is None:
            failing_since = k
    return failing_since


def no_viewer_reason(replay: ReplayRun) -> str | None:
    """Why a run gets no page (None: it gets one)."""
    mine = replay.mine
    if mine is None:
        why = replay.problem.splitlines()[0] if replay.problem else "it gave nothing"
        return f"the run left no map to replay ({why})"
    if mine.scan_changes is None:
        return f"the run's map after each scan cannot be shown: {mine.scan_problem}"
    return None


def berkeley_view(
    replay: ReplayRun,
    *,
    title: str,
    tolerance: float = BAG_TOLERANCE,
    sign_tolerance: float = SIGN_TOLERANCE,
    ros: int = 1,
) -> ViewerRun:
    """The page of one run whose per-scan record validated (`no_viewer_reason` is None); the
    tolerances are the bag test's (`first_divergence`)."""
    mine = replay.mine
    if mine is None or mine.scan_changes is None:
        msg = f"{replay.name}: {no_viewer_reason(replay)}"
        raise ValueError(msg)
    changes = mine.scan_changes
    track = berkeley_track(replay.bag)
    reference = replay.right.scan_changes if replay.right is not None else None
    notes = []
    if reference is None:
        notes.append(
            "No per-scan reference for this run: the page shows your map only (the first "
            "divergence needs the reference's map after every scan)."
        )
    elif reference.shape != changes.shape:
        notes.append(
            f"Your map is {changes.shape[0]} x {changes.shape[1]} voxels, the reference's "
            f"{reference.shape[0]} x {reference.shape[1]}: the page shows yours only."
        )
        reference = None
    if replay.exact:
        notes.append(
            "A targeted scan: every voxel must equal the reference's within 1e-9; the maps "
            "part at the first scan after which one does not."
        )
    else:
        notes.append(
            f"A bag: at most {tolerance:.0%} of the voxels either map updated may differ by "
            f"more than one update step (|logit(0.7)| = {STEP:.3f}; magenta and blue in the "
            f"difference, light orange differ by less), at most {sign_tolerance:.0%} in sign; "
            "the maps part at the scan from which yours stays outside that."
        )
    if changes.stopped:
        notes.append(f"Recording your map stopped early: {changes.stopped}.")
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(changes.values.flat)
    if bad.any():
        scan = int(np.searchsorted(changes.cells.offsets, np.flatnonzero(bad)[0], side="right") - 1)
        notes.append(
            f"From scan {scan} your map holds NaN or infinite log-odds (NaN is drawn as unknown, "
            "as the report draws it)."
        )
    view = ViewerRun(
        lab="berkeley",
        run=replay.name,
        title=title,
        geometry=berkeley_geometry(changes.shape, replay.bounds),
        track=track,
        mine=timeline(changes),
        right=None if reference is None else timeline(reference),
        first_divergence=None
        if reference is None
        else first_divergence(
            changes,
            reference,
            exact=replay.exact,
            tolerance=tolerance,
            sign_tolerance=sign_tolerance,
            ros=ros,
        ),
        step=STEP,
        notes=notes,
    )
    if mine.failure:
        if 0 < changes.scans < track.scans and not changes.stopped:
            # the scan whose callback was running: its record is the map as the callback left it
            view.crash_scan = changes.scans - 1
            view.crash_message = mine.message
        elif changes.scans == 0 and track.scans:
            view.crash_scan = 0
            view.crash_message = mine.message
        else:
            view.notes.append(f"Every scan finished; then the run failed: {mine.message}")
    elif changes.scans < track.scans and not changes.stopped:
        view.notes.append(
            f"Your node's callback ran on {changes.scans} of the bag's {track.scans} scans: "
            "after scan "
            f"{changes.scans - 1} your map stays as it was (did the node stop early, or "
            "subscribe to another topic?)."
        )
    return view


def changes_of(recorder: BerkeleyRecorder) -> ScanChanges | None:
    """An in-process run's per-scan record (`occugrid run berkeley --viewer` of the student's own
    code on their own machine, or a bench) as a validated one is; the grader's pages come from
    sandboxed runs' validated records only."""
    if recorder.shape is None:
        return None
    arrays = recorder.arrays()
    offsets = arrays["scan_offsets"]
    cells = Ragged(offsets, arrays["scan_cells"])
    return ScanChanges(
        recorder.shape, cells, Ragged(offsets, arrays["scan_values"]), recorder.stopped
    )


def capture_of_run(run: BerkeleyRun, recorder: BerkeleyRecorder) -> BerkeleyRunCapture:
    """An in-process run as the capture a page is made from (its map and per-scan record)."""
    changes = changes_of(recorder)
    why = "" if changes is not None else "the node had no map after any scan"
    return BerkeleyRunCapture.of_map(run.grid, changes, why, run.scans)


def run_view(
    bag: Path, run: BerkeleyRun, recorder: BerkeleyRecorder, *, ros: int, title: str
) -> ViewerRun:
    """The page of a plain run (`occugrid run berkeley --viewer`), beside the shipped correct
    map's per-scan replay when the kit has one for a bag of this name
    (correct_maps/berkeley[_ros2]/<bag>/replay.npz, validated) and the run's map is its
    shape."""
    from grader.berkeley.check import MAP_FILE, REPLAY_FILE  # noqa: PLC0415
    from grader.berkeley.grade import LAB_NAME  # noqa: PLC0415
    from occugrid import paths  # noqa: PLC0415

    name = bag.stem if bag.is_file() else bag.name
    shipped = paths.correct_maps_dir(LAB_NAME[ros]) / name
    right = None
    notes = []
    if (shipped / REPLAY_FILE).is_file() and (shipped / MAP_FILE).is_file():
        grid = np.load(shipped / MAP_FILE, allow_pickle=False)
        if grid.ndim == 2 and grid.dtype == np.float64 and run.grid is not None:
            changes = load_scan_replay(shipped / REPLAY_FILE, grid)
            right = BerkeleyRunCapture.of_map(grid, changes, scans=changes.scans)
            notes.append(
                f"The correct map is the kit's for {name} (the reference with the launch "
                "defaults and random_downsample:=1.0): run with random_downsample:=1.0 to "
                "compare as the grader does."
            )
    replay = ReplayRun(
        name=name,
        test="",
        bag=bag,
        mine=capture_of_run(run, recorder),
        right=right,
        problem="",
        exact=False,
        bounds=run.bounds,
    )
    view = berkeley_view(replay, title=title, ros=ros)
    view.notes[:0] = notes
    return view


def write_berkeley_viewers(
    grade: BerkeleyGrade, out: Path, *, mcap: bool = False
) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """`out/viewers/<run>.html` for each targeted scan and each bag of checkpoint 2 whose run
    left a valid per-scan record (hidden bags excepted: the student sees no more of those than
    the verdict; with `mcap`, also the replay as a ROS 2 bag, `out/viewers/<run>_replay/`);
    returns the entries of results.json's extra_data.viewers and, per run
    without a page, why."""
    hidden = {r.name for r in grade.results if r.hidden}
    entries: list[dict[str, Any]] = []
    missing: dict[str, str] = {}
    form = " (ROS 2 form)" if grade.ros == 2 else ""
    for replay in grade.replays:
        if replay.test in hidden:
            continue
        why = no_viewer_reason(replay)
        if why is not None:
            missing[replay.name] = why
            continue
        title = f"Berkeley lab 6{form} replay: {grade.submission.name} on {replay.name}"
        try:
            view = berkeley_view(
                replay,
                title=title,
                tolerance=grade.tolerance,
                sign_tolerance=grade.sign_tolerance,
                ros=grade.ros,
            )
            write_viewer(view, out)
        except OccugridError as exc:  # a page is a courtesy: it never costs the grade's files
            missing[replay.name] = f"the page could not be made: {exc}"
            continue
        entries.append(viewer_entry(view))
        if mcap:
            try:
                write_replay_mcap(view, out)
            except OccugridError as exc:
                missing[f"{replay.name} (mcap)"] = f"the replay bag could not be made: {exc}"
    return entries, missing
