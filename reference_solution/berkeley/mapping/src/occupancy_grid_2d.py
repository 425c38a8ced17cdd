#!/usr/bin/env python
"""Berkeley C106A "Building Occupancy Grids with TurtleBot": the reference `OccupancyGrid2d`.

The lab's own file, solved: the same class, methods, imports and given helpers, run by the same
`mapping_node.py` and `demo.launch` as a student's. Never shipped to students and never
readable by their code.

What it computes for each scan (the lab's loop over `(idx, r)` of the ranges, in that order):

- one `np.random.rand()` per ray; the ray is dropped when it is `> random_downsample` (drawn for
  NaN rays too, as the lab's loop draws before its NaN check, so a seed keeps the same rays);
- NaN rays are skipped; so are `r > range_max` and `r < range_min` (the LDS-01's no-return 0.0),
  with one warning per scan instead of one per ray; `r == range_max` is used;
- the ray leaves the sensor at `(x, y)` of the `fixed_frame -> sensor_frame` transform (latest
  available) with the angle `yaw + angle_min + idx * angle_increment`;
- the voxel of the scan point, `PointToVoxel(x + r cos, y + r sin)`, gets
  `min(occupied_threshold, l + occupied_update)`; every other voxel the ray passes on its way
  from the sensor gets `max(free_threshold, l + free_update)`; each voxel at most once per ray;
- voxels outside the grid are skipped, never wrapped (inside the grid, the lab's truncating
  `int()` and `floor` agree; the strip within one voxel below `x_min` / `y_min` that `int()`
  folds into row 0 counts as outside here).

"The voxels the ray passes" are all those the segment from the sensor to the scan point goes
through (the exact traversal: the limit of the handout's `numpy.arange` walk as its step goes to
zero). A walk with a step of a fraction of the resolution visits a subset of them: it can miss a
voxel the ray only clips at a corner, for a length shorter than the step. Such differences are
legitimate; the grader's tolerance admits them and a wrong update rule does not hide in them.

It is vectorized across all rays of a scan but keeps the per-ray semantics exactly: the updates a
voxel gets are applied in ray order, each clamped, with the same float operations as the lab's
sequential loop (see `ApplyUpdates`), so given the same voxels per ray the two maps are equal bit
for bit.
"""

from __future__ import annotations

import numpy as np
import rospy
import tf
import tf2_ros
from geometry_msgs.msg import Point
from sensor_msgs.msg import LaserScan
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

# (private parameter, attribute) of the values read as they are; the update probabilities and the
# grid's dimensions are read apart because they are converted.
_TEXT_PARAMS = (
    ("~topics/sensor", "_sensor_topic"),
    ("~topics/vis", "_vis_topic"),
    ("~frames/sensor", "_sensor_frame"),
    ("~frames/fixed", "_fixed_frame"),
)
_PROBABILITY_PARAMS = (
    ("~update/occupied", "_occupied_update"),
    ("~update/occupied_threshold", "_occupied_threshold"),
    ("~update/free", "_free_update"),
    ("~update/free_threshold", "_free_threshold"),
)


class OccupancyGrid2d:
    def __init__(self):
        self._initialized = False

        # Set up the TF buffer and a listener that fills it from /tf.
        self._tf_buffer = tf2_ros.Buffer()
        self._tf_listener = tf2_ros.TransformListener(self._tf_buffer)

        # The cubes Visualize last published, kept so that only changed voxels get new colours.
        self._cube_points = None
        self._cube_colors = None
        self._shown = None

    # Initialization and loading parameters.
    def Initialize(self):
        self._name = rospy.get_name() + "/grid_map_2d"

        # Load parameters.
        if not self.LoadParameters():
            rospy.logerr("%s: Error loading parameters.", self._name)
            return False

        # Register callbacks.
        if not self.RegisterCallbacks():
            rospy.logerr("%s: Error registering callbacks.", self._name)
            return False

        # Set up the map: log-odds 0 everywhere, i.e. every voxel unknown.
        self._map = np.zeros((self._x_num, self._y_num))

        self._initialized = True
        return True

    def _param(self, name):
        """The private parameter `name`, or None (with an error naming it) when it is not set."""
        if not rospy.has_param(name):
            rospy.logerr("%s: missing parameter %s.", self._name, rospy.resolve_name(name))
            return None
        return rospy.get_param(name)

    def LoadParameters(self):
        # Random downsampling fraction, i.e. only keep this fraction of rays.
        fraction = self._param("~random_downsample")
        if not isinstance(fraction, int | float):
            if fraction is not None:
                rospy.logerr("%s: random_downsample must be a number: %r.", self._name, fraction)
            return False
        self._random_downsample = float(fraction)

        # Dimensions and bounds. The resolution is not a parameter: `num` voxels span
        # [min, max], so each is (max - min) / num wide.
        for axis in ("x", "y"):
            values = [self._param(f"~{axis}/{key}") for key in ("num", "min", "max")]
            if any(v is None for v in values):
                return False
            try:
                num, low, high = int(values[0]), float(values[1]), float(values[2])
            except (TypeError, ValueError):
                num, low, high = 0, 0.0, 0.0
            if num < 1 or not high > low:
                rospy.logerr(
                    "%s: %s/num must be a positive integer and %s/min a number below %s/max "
                    "(got %r, %r, %r).",
                    self._name, axis, axis, axis, *values,
                )  # fmt: skip
                return False
            setattr(self, f"_{axis}_num", num)
            setattr(self, f"_{axis}_min", low)
            setattr(self, f"_{axis}_max", high)
            setattr(self, f"_{axis}_res", (high - low) / num)

        # Update parameters: probabilities in the launch file, log-odds in the map.
        for name, attribute in _PROBABILITY_PARAMS:
            p = self._param(name)
            if p is None:
                return False
            if not isinstance(p, int | float) or not 0.0 < float(p) < 1.0:
                rospy.logerr("%s: %s must be a probability in (0, 1), got %s.", self._name, name, p)
                return False
            setattr(self, attribute, self.ProbabilityToLogOdds(float(p)))

        # Topics and frames.
        for name, attribute in _TEXT_PARAMS:
            value = self._param(name)
            if value is None:
                return False
            setattr(self, attribute, str(value))

        return True

    def RegisterCallbacks(self):
        # Subscriber.
        self._sensor_sub = rospy.Subscriber(
            self._sensor_topic, LaserScan, self.SensorCallback, queue_size=1
        )

        # Publisher.
        self._vis_pub = rospy.Publisher(self._vis_topic, Marker, queue_size=10)

        return True

    # Callback to process sensor measurements.
    def SensorCallback(self, msg):
        if not self._initialized:
            rospy.logerr("%s: Was not initialized.", self._name)
            return

        # Get our current pose from TF.
        try:
            pose = self._tf_buffer.lookup_transform(
                self._fixed_frame, self._sensor_frame, rospy.Time()
            )
        except (
            tf2_ros.LookupException,
            tf2_ros.ConnectivityException,
            tf2_ros.ExtrapolationException,
        ):
            # Writes an error message to the ROS log but does not raise an exception
            rospy.logerr("%s: Could not extract pose from TF.", self._name)
            return

        # Extract x, y coordinates and heading (yaw) angle of the turtlebot,
        # assuming that the turtlebot is on the ground plane.
        sensor_x = pose.transform.translation.x
        sensor_y = pose.transform.translation.y
        if abs(pose.transform.translation.z) > 0.05:
            rospy.logwarn("%s: Turtlebot is not on ground plane.", self._name)

        q = pose.transform.rotation
        (roll, pitch, yaw) = tf.transformations.euler_from_quaternion([q.x, q.y, q.z, q.w])
        if abs(roll) > 0.1 or abs(pitch) > 0.1:
            rospy.logwarn("%s: Turtlebot roll/pitch is too large.", self._name)

        # The lab's loop draws one random number per ray, in order, before anything else.
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        kept = np.random.rand(ranges.size) <= self._random_downsample
        kept &= ~np.isnan(ranges)
        too_far = kept & (ranges > msg.range_max)
        too_near = kept & (ranges < msg.range_min)
        if too_far.any() or too_near.any():
            rospy.logwarn_throttle(
                5.0,
                "%s: skipped %d ranges > %f and %d ranges < %f (no return) in a scan.",
                self._name, int(too_far.sum()), msg.range_max, int(too_near.sum()),
                msg.range_min,
            )  # fmt: skip
        used = np.flatnonzero(kept & ~too_far & ~too_near)

        # Get angle of each ray in fixed frame, in the lab's order of operations.
        angles = yaw + msg.angle_min + used * msg.angle_increment

        # Walk along each ray from the scan point to the sensor; update every voxel it passes
        # once: the scan point's voxel as occupied, the others as free.
        rays, cells, hits = self.TraceRays(sensor_x, sensor_y, angles, ranges[used])
        self.ApplyUpdates(rays, cells, hits)

        # Visualize.
        self.Visualize()

    def TraceRays(self, sensor_x, sensor_y, angles, ranges):
        """The voxel updates of rays from (sensor_x, sensor_y): flat arrays `(ray, cell, hit)`
        with `cell = ii * y_num + jj` inside the grid, each (ray, cell) once, `hit` True for the
        voxel of the scan point and False for the voxels the ray passes before it.

        In voxel units (u, v) = ((x - x_min) / x_res, (y - y_min) / y_res) the voxel (ii, jj)
        is the unit square [ii, ii + 1) x [jj, jj + 1). The ray's points are sensor + t (end -
        sensor) for t in [0, 1]; it enters a new voxel wherever u or v crosses an integer. Sort
        those crossings along each ray: between two consecutive ones the ray stays inside one
        voxel, the one holding the middle of that stretch.
        """
        u0 = (sensor_x - self._x_min) / self._x_res
        v0 = (sensor_y - self._y_min) / self._y_res
        u1 = (sensor_x + ranges * np.cos(angles) - self._x_min) / self._x_res
        v1 = (sensor_y + ranges * np.sin(angles) - self._y_min) / self._y_res
        n = ranges.size

        ray_u, t_u = _crossings(u0, u1)
        ray_v, t_v = _crossings(v0, v1)
        ray = np.concatenate([np.arange(n), np.arange(n), ray_u, ray_v])
        t = np.concatenate([np.zeros(n), np.ones(n), t_u, t_v])
        order = np.lexsort((t, ray))
        ray, t = ray[order], t[order]
        # Stretches of positive length: a ray through a voxel corner crosses u and v at once,
        # and the two voxels beside the corner are not passed.
        stretch = (ray[1:] == ray[:-1]) & (t[1:] > t[:-1])
        ray_p = ray[:-1][stretch]
        middle = 0.5 * (t[:-1][stretch] + t[1:][stretch])
        ii = np.floor(u0 + middle * (u1[ray_p] - u0))
        jj = np.floor(v0 + middle * (v1[ray_p] - v0))

        # The scan point's voxel, as PointToVoxel gives it.
        end_ii, end_jj = np.floor(u1), np.floor(v1)
        passed = (ii != end_ii[ray_p]) | (jj != end_jj[ray_p])
        free_rays, free_cells = self._inside(ray_p[passed], ii[passed], jj[passed])
        hit_rays, hit_cells = self._inside(np.arange(n), end_ii, end_jj)

        # Once per ray: a ray is straight, so it enters a voxel once, but two stretches around
        # a crossing computed a hair off could fall into one voxel.
        key = np.unique(free_rays * self._map.size + free_cells)
        free_rays, free_cells = key // self._map.size, key % self._map.size

        rays = np.concatenate([hit_rays, free_rays])
        cells = np.concatenate([hit_cells, free_cells])
        hits = np.concatenate([np.ones(hit_rays.size, bool), np.zeros(free_rays.size, bool)])
        return rays, cells, hits

    def _inside(self, rays, ii, jj):
        """The rays and flat cells of voxels (ii, jj) inside the grid (the others are dropped)."""
        inside = (ii >= 0) & (ii < self._x_num) & (jj >= 0) & (jj < self._y_num)
        cells = ii[inside].astype(np.int64) * self._y_num + jj[inside].astype(np.int64)
        return rays[inside].astype(np.int64), cells

    def ApplyUpdates(self, rays, cells, hits):
        """Apply the updates as the lab's loop does: ray after ray, each clamped at once.

        Updates of different voxels commute, so only each voxel's own sequence matters, in ray
        order. Round k applies the k-th update of every voxel that has one: no two updates of a
        round touch the same voxel, and each voxel sees the same float operations in the same
        order as in the sequential loop. A run of m equal updates of one voxel acts as at most
        `cap` of them: once a value reaches its threshold, more of the same leave it there
        exactly. That keeps the rounds few (the sensor's voxel, which every ray passes, takes
        about ten).
        """
        if cells.size == 0:
            return
        order = np.lexsort((rays, cells))
        cells, hits = cells[order], hits[order]
        flat = self._map.reshape(-1)

        runs = np.flatnonzero(
            np.concatenate([[True], (cells[1:] != cells[:-1]) | (hits[1:] != hits[:-1])])
        )
        length = np.diff(np.append(runs, cells.size))
        run_cells, run_hits = cells[runs], hits[runs]
        length = np.minimum(length, self._saturation_caps(flat[run_cells], run_hits))
        op_cells = np.repeat(run_cells, length)
        op_hits = np.repeat(run_hits, length)

        first = np.flatnonzero(np.concatenate([[True], op_cells[1:] != op_cells[:-1]]))
        rank = np.arange(op_cells.size) - np.repeat(first, np.diff(np.append(first, op_cells.size)))
        by_round = np.argsort(rank, kind="stable")
        bounds = np.searchsorted(rank[by_round], np.arange(rank.max() + 2))
        for k in range(rank.max() + 1):
            ops = by_round[bounds[k] : bounds[k + 1]]
            c, h = op_cells[ops], op_hits[ops]
            v = flat[c]
            flat[c] = np.where(
                h,
                np.minimum(self._occupied_threshold, v + self._occupied_update),
                np.maximum(self._free_threshold, v + self._free_update),
            )

    def _saturation_caps(self, values, hits):
        """For each run, how many of its updates can change the voxel: enough to go from the
        lowest to the highest value a voxel can take in this scan (no limit when an update
        does not move towards its threshold)."""
        high = max(self._occupied_threshold, float(values.max()))
        low = min(self._free_threshold, float(values.min()))
        big = np.iinfo(np.int64).max
        occupied = self._occupied_update
        free = -self._free_update
        cap_hit = int(np.ceil((high - low) / occupied)) + 2 if occupied > 0 else big
        cap_free = int(np.ceil((high - low) / free)) + 2 if free > 0 else big
        return np.where(hits, cap_hit, cap_free)

    # Convert (x, y) coordinates in fixed frame to grid coordinates.
    def PointToVoxel(self, x, y):
        grid_x = int((x - self._x_min) / self._x_res)
        grid_y = int((y - self._y_min) / self._y_res)

        return (grid_x, grid_y)

    # Get the center point (x, y) corresponding to the given voxel.
    def VoxelCenter(self, ii, jj):
        center_x = self._x_min + (0.5 + ii) * self._x_res
        center_y = self._y_min + (0.5 + jj) * self._y_res

        return (center_x, center_y)

    # Convert between probabity and log-odds.
    def ProbabilityToLogOdds(self, p):
        return np.log(p / (1.0 - p))

    def LogOddsToProbability(self, l):  # noqa: E741  # the lab's name
        return 1.0 / (1.0 + np.exp(-l))

    # Colormap to take log odds at a voxel to a RGBA color.
    def Colormap(self, ii, jj):
        p = self.LogOddsToProbability(self._map[ii, jj])

        c = ColorRGBA()
        c.r = p
        c.g = 0.1
        c.b = 1.0 - p
        c.a = 0.75
        return c

    # Visualize the map as a collection of flat cubes instead of
    # as a built-in OccupancyGrid message, since that gives us more
    # flexibility for things like color maps and stuff.
    # See http://wiki.ros.org/rviz/DisplayTypes/Marker for a brief tutorial.
    def Visualize(self):
        m = Marker()
        m.header.stamp = rospy.Time.now()
        m.header.frame_id = self._fixed_frame
        m.ns = "map"
        m.id = 0
        m.type = Marker.CUBE_LIST
        m.action = Marker.ADD
        m.scale.x = self._x_res
        m.scale.y = self._y_res
        m.scale.z = 0.01

        # The cubes are the lab's (one per voxel at its centre, ii outer and jj inner, coloured
        # by Colormap), but the centres never move and most colours do not change from one scan
        # to the next: build the points once and a new colour only where the probability moved.
        probability = self.LogOddsToProbability(self._map).ravel()
        if self._cube_points is None:
            ii, jj = np.divmod(np.arange(self._map.size), self._y_num)
            xs, ys = self.VoxelCenter(ii, jj)
            self._cube_points = [
                Point(x, y, 0.0) for x, y in zip(xs.tolist(), ys.tolist(), strict=True)
            ]
            self._cube_colors = [None] * self._map.size
            self._shown = np.full(self._map.size, np.nan)
        changed = np.flatnonzero(probability != self._shown)
        for k, p in zip(changed.tolist(), probability[changed].tolist(), strict=True):
            self._cube_colors[k] = ColorRGBA(p, 0.1, 1.0 - p, 0.75)
        self._shown[changed] = probability[changed]

        # New lists each time: a published message is never changed afterwards.
        m.points = list(self._cube_points)
        m.colors = list(self._cube_colors)
        self._vis_pub.publish(m)


def _crossings(a0, a1):
    """Where each ray from coordinate `a0` (a number) to `a1[k]` crosses an integer: the ray
    index k and the fraction t in (0, 1] of the way, for every integer in (min, max]."""
    low = np.floor(np.minimum(a0, a1))
    count = (np.floor(np.maximum(a0, a1)) - low).astype(np.int64)
    ray = np.repeat(np.arange(a1.size), count)
    step = np.arange(ray.size) - np.repeat(np.cumsum(count) - count, count)
    line = low[ray] + 1.0 + step
    return ray, (line - a0) / (a1[ray] - a0)
