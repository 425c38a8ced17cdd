"""The replay viewer's data as a ROS 2 bag (mcap storage) for RViz 2, Foxglove and Lichtblick.

`--export mcap` writes, beside a run's `viewers/<run>.html`, the folder `viewers/<run>_replay/`
(rosbags' rosbag2 writer: metadata.yaml and `<run>_replay.mcap`) holding, at each scan's stamp:
`/tf` (the map's frame to the laser's, the pose `update_map` got), `/scan` (the scan's beams),
`/student/map` and `/reference/map` (`nav_msgs/OccupancyGrid`, the map after the scan) and, for
DD2410, `/student/map_updates` (the `map_msgs/OccupancyGridUpdate` the student's scan returned).
DD2410's cells are the course's values as its node published them. Berkeley's node publishes a
marker of cubes, not a grid: its log-odds voxels go out as P(occupied) in percent (0 to 100,
rounded half to even; -1 for a NaN voxel), the voxel (ii, jj) at the grid's cell x = ii, y = jj,
which needs square voxels. A long run's full maps are kept for one scan in N (`MAX_MAP_BYTES`
bounds them; every update is kept).

Like the page it is made from validated data only (a `ViewerRun`) and decides nothing.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from grader.viewer import VIEWERS_DIR, ViewerError, ViewerRun
from occugrid.bags import write_bag
from occugrid.msgs import (
    LaserScan,
    OccupancyGrid,
    OccupancyGridUpdate,
    Quaternion,
    TFMessage,
    TransformStamped,
)
from occugrid.msgs import Time as Stamp

MAX_MAP_BYTES = 64 * 1024 * 1024  # of both maps over the whole bag, before mcap's own chunking


def _stamp(ns: int) -> Any:
    return Stamp(0, int(ns))


def _yaw(yaw: float) -> Any:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def occupancy_percent(log_odds: np.ndarray, x_num: int, y_num: int) -> np.ndarray:
    """Berkeley's flat x-major log-odds (index ii * y_num + jj) as an OccupancyGrid's row-major
    int8 cells (index jj * x_num + ii): P(occupied) in percent, -1 where the voxel is NaN."""
    grid = np.asarray(log_odds, dtype=np.float64).reshape(x_num, y_num).T
    with np.errstate(over="ignore"):  # an infinite log-odds is a certain voxel: 0 or 100
        percent = np.rint(100.0 / (1.0 + np.exp(-grid)))
    return np.where(np.isnan(grid), -1, percent).astype(np.int8).ravel()


def _grid(view: ViewerRun, state: np.ndarray, stamp: int) -> Any:
    g = view.geometry
    if view.lab == "berkeley":
        state = occupancy_percent(state, g.width, g.height)
    msg = OccupancyGrid()
    msg.header.stamp = _stamp(stamp)
    msg.header.frame_id = view.track.frames.get("map", "map")
    msg.info.resolution = float(g.resolution)
    msg.info.width, msg.info.height = g.width, g.height
    msg.info.origin.position.x, msg.info.origin.position.y = g.origin_x, g.origin_y
    msg.info.origin.orientation.w = 1.0
    msg.data = state.astype(np.int8).tolist()
    return msg


def replay_records(view: ViewerRun) -> Iterator[tuple[str, int, Any]]:
    """The bag's (topic, stamp, message) records, in time order."""
    track, g = view.track, view.geometry
    size = g.width * g.height
    scans = view.mine.scans if view.crash_scan is None else min(view.crash_scan, view.mine.scans)
    sides = {"student": view.mine, "reference": view.right}
    stride = max(1, math.ceil(scans * size * len(sides) / MAX_MAP_BYTES))
    dtype = view.mine.values.dtype  # int8 cells (DD2410) or float64 log-odds (Berkeley)
    states = {name: np.full(size, view.mine.initial, dtype=dtype) for name in sides}
    map_frame = track.frames.get("map", "map")
    laser_frame = track.frames.get("laser", "laser")
    for k in range(scans):
        stamp = int(track.stamps[k])
        x, y, yaw = (float(v) for v in track.poses[k])
        if not math.isnan(x + y + yaw):  # NaN: the bag had no transform yet at this scan
            tf = TransformStamped(child_frame_id=laser_frame)
            tf.header.stamp, tf.header.frame_id = _stamp(stamp), map_frame
            tf.transform.translation.x, tf.transform.translation.y = x, y
            tf.transform.rotation = _yaw(yaw)
            yield "/tf", stamp, TFMessage(transforms=[tf])
        angle_min, increment = (float(v) for v in track.angles[k])
        ranges = track.ranges[track.range_offsets[k] : track.range_offsets[k + 1]]
        scan = LaserScan(
            angle_min=angle_min,
            angle_increment=increment,
            angle_max=angle_min + increment * max(0, ranges.size - 1),
            range_min=float(track.limits[k][0]),
            range_max=float(track.limits[k][1]),
            ranges=ranges.astype(np.float32).tolist(),
        )
        scan.header.stamp, scan.header.frame_id = _stamp(stamp), laser_frame
        yield "/scan", stamp, scan
        for name, timeline in sides.items():
            if timeline is None or k >= timeline.scans:
                continue
            states[name][timeline.changes.part(k)] = timeline.new_values.part(k)
            if k % stride == 0 or k == scans - 1:
                yield f"/{name}/map", stamp, _grid(view, states[name], stamp)
        if view.update_rects is not None and view.update_data is not None:
            update = OccupancyGridUpdate()
            update.header.stamp, update.header.frame_id = _stamp(stamp), map_frame
            update.x, update.y, update.width, update.height = (int(v) for v in view.update_rects[k])
            update.data = view.update_data.part(k).astype(np.int8).tolist()
            yield "/student/map_updates", stamp, update


def write_replay_mcap(view: ViewerRun, folder: Path) -> Path:
    """`folder/viewers/<run>_replay/`, a ROS 2 bag of the replay (mcap storage)."""
    g = view.geometry
    if not math.isclose(g.resolution_y or g.resolution, g.resolution, rel_tol=1e-9):
        msg = (
            f"{view.run}: its voxels are {g.resolution:g} x {g.resolution_y:g} m, and an "
            "OccupancyGrid's cells are square: this replay cannot be exported to mcap"
        )
        raise ViewerError(msg)
    path = folder / VIEWERS_DIR / f"{view.run}_replay"
    if path.exists():
        for child in path.iterdir():  # a replay written before: rosbags writes a new folder
            child.unlink()
        path.rmdir()
    return write_bag(path, replay_records(view), "mcap")
