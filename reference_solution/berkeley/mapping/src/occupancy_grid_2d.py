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
        self._colour_of = None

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
        # The grid as columns (rows u = x, v = y) for TraceRays, which works on both at once.
        self._origin = np.array([[self._x_min], [self._y_min]])
        self._res = np.array([[self._x_res], [self._y_res]])
        self._shape = np.array([[self._x_num], [self._y_num]], dtype=np.uint64)
        # (value, hit, count) -> value after `count` such updates, filled by ApplyUpdates.
        self._run_ends = {}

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
        # A NaN range fails every comparison, so the rays below are never NaN.
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        kept = np.random.rand(ranges.size) <= self._random_downsample
        too_far = np.count_nonzero(kept & (ranges > msg.range_max))
        too_near = np.count_nonzero(kept & (ranges < msg.range_min))
        if too_far or too_near:
            rospy.logwarn_throttle(
                5.0,
                "%s: skipped %d ranges > %f and %d ranges < %f (no return) in a scan.",
                self._name, too_far, msg.range_max, too_near, msg.range_min,
            )  # fmt: skip
        used = np.flatnonzero(kept & (ranges >= msg.range_min) & (ranges <= msg.range_max))

        # Get angle of each ray in fixed frame, in the lab's order of operations.
        angles = yaw + msg.angle_min + used * msg.angle_increment

        # Walk along each ray from the scan point to the sensor; update every voxel it passes
        # once: the scan point's voxel as occupied, the others as free.
        # TraceRays' updates come by voxel, then ray: the order ApplyUpdates sorts them into,
        # so they go to its second half directly, as TraceRays' keys with the ray bits cleared.
        key, bits = self._TraceKeys(sensor_x, sensor_y, angles, ranges[used])
        ray_bits = ((1 << bits) - 1) << 1
        self._ApplyRuns(key & ~ray_bits, bits + 1)

        # Visualize.
        self.Visualize()

    def TraceRays(self, sensor_x, sensor_y, angles, ranges):
        """The voxel updates of rays from (sensor_x, sensor_y): flat arrays `(ray, cell, hit)`
        with `cell = ii * y_num + jj` inside the grid, each (ray, cell) once, `hit` True for the
        voxel of the scan point and False for the voxels the ray passes before it; sorted by
        cell, then ray.

        In voxel units (u, v) = ((x - x_min) / x_res, (y - y_min) / y_res) the voxel (ii, jj)
        is the unit square [ii, ii + 1) x [jj, jj + 1) and the ray is (u0, v0) + t (du, dv) for
        t in [0, 1]. It passes the voxel it starts in, and one more wherever u or v crosses an
        integer: the voxel just past that crossing, both coordinates taken just past it (so a
        ray through a voxel corner goes on diagonally, not through the voxels beside the corner).
        """
        key, bits = self._TraceKeys(sensor_x, sensor_y, angles, ranges)
        return (key >> 1) & ((1 << bits) - 1), key >> (bits + 1), (key & 1).astype(bool)

    def _TraceKeys(self, sensor_x, sensor_y, angles, ranges):
        """TraceRays' updates packed as sorted keys `cell << (bits + 1) | ray << 1 | hit`, and
        `bits`."""
        n = ranges.size
        # rows: u, v; columns: rays. a0 is the sensor, a1 the scan points.
        origin, res = self._origin, self._res
        sensor = np.array([[sensor_x], [sensor_y]])
        a0 = (sensor - origin) / res
        # a1 = (sensor + ranges * (cos, sin) - origin) / res, the same operations in place.
        a1 = np.empty((2, n))
        np.cos(angles, out=a1[0])
        np.sin(angles, out=a1[1])
        a1 *= ranges
        a1 += sensor
        a1 -= origin
        a1 /= res
        d = a1 - a0
        first, last = np.floor(a0), np.floor(a1)  # the sensor's cell, the scan points' cells

        # The integers a ray crosses on an axis are low + 1, ..., low + count. List them all:
        # the u crossings ray by ray, then the v crossings, and where on the ray they lie.
        count = np.abs(last - first).astype(np.int64).ravel()
        total = count.cumsum()
        index = np.arange(2 * n).repeat(count)  # axis * n + ray
        u_count = int(total[n - 1]) if n else 0
        line = (np.minimum(first, last).ravel() + 1.0 - (total - count))[index]
        line += np.arange(index.size)
        t = (line - a0.ravel().repeat((u_count, index.size - u_count))) / d.ravel()[index]
        ray = index
        ray[u_count:] -= n

        # Each crossing's point, taken exactly on the integer it crosses, and the voxel past it.
        step = d.take(ray, axis=1)
        point = a0 + t * step
        point[0, :u_count] = line[:u_count]
        point[1, u_count:] = line[u_count:]

        # Every voxel a ray passes (the one it starts in, then one past each crossing), then
        # the one it ends in: the scan point's voxel, as PointToVoxel gives it. A tag per
        # voxel: ray << 1 | hit.
        start = np.where(d < 0, np.ceil(a0) - 1.0, first)  # _voxel_past(a0, d)
        voxels = np.concatenate([start, _voxel_past(point, step), last], axis=1)
        voxels = voxels.astype(np.int64)
        twice = np.arange(0, 2 * n, 2)
        tags = np.concatenate([twice, ray << 1, twice + 1])
        # Inside the grid: 0 <= voxel < shape on both axes. Read as unsigned, a negative voxel
        # is huge, so one comparison does both bounds.
        ok = voxels.view(np.uint64) < self._shape
        inside = ok[0] & ok[1]

        # Sorted by (cell, ray, hit), the entries of one ray in one voxel are next to each
        # other: keep only the last. That is the hit where the ray ends in the voxel (so it is
        # not also passed there), and one of the two entries where the ray passes a corner
        # (both of its crossings there give the voxel past it).
        bits = max(n, 1).bit_length()
        key = ((voxels[0] * self._y_num + voxels[1]) << (bits + 1) | tags)[inside]
        if (self._x_num * self._y_num) << (bits + 1) <= 1 << 31:
            key = key.astype(np.int32)  # every key fits, and 32-bit keys sort twice as fast
        key.sort()
        voxel_ray = key >> 1
        return np.concatenate((key[:-1][voxel_ray[1:] != voxel_ray[:-1]], key[-1:])), bits

    def ApplyUpdates(self, rays, cells, hits):
        """Apply the updates as the lab's loop does: ray after ray, each clamped at once.

        Updates of different voxels commute, so only each voxel's own sequence matters, in ray
        order. That sequence is a few runs of equal updates (free while rays pass the voxel,
        occupied while they end in it), and m equal updates from the value l always end at the
        same value: `_RunEnd` computes it with the lab's float operations, one update after the
        other, and it is remembered. The map takes few distinct values (sums of the updates,
        clamped), so after a few scans nearly every run is one dictionary look-up.
        """
        if cells.size == 0:
            return
        order = (cells * (int(rays.max()) + 1) + rays).argsort(kind="stable")
        self._ApplyRuns(cells[order].astype(np.int64) << 1 | hits[order], 1)

    def _ApplyRuns(self, codes, shift):
        """ApplyUpdates of the updates `cell << shift | hit`, sorted by voxel and by ray within
        a voxel."""
        if codes.size == 0:
            return
        # A run starts at each new voxel and wherever the kind of update changes: wherever the
        # code changes.
        edges = np.concatenate(([True], codes[1:] != codes[:-1], [True])).nonzero()[0]
        starts = edges[:-1]
        run_codes = codes[starts]
        run_cells = run_codes >> shift
        new_voxel = np.ones(starts.size, bool)
        new_voxel[1:] = run_cells[1:] != run_cells[:-1]
        voxels = run_cells[new_voxel]

        # Each voxel's value, taken from the map once and put back once.
        values = self._map.reshape(-1)[voxels].tolist()
        ends = self._run_ends
        if len(ends) > 65536:  # only with parameters that make the map take many values
            ends.clear()
        runs = zip(
            (new_voxel.cumsum() - 1).tolist(),
            (run_codes & 1).tolist(),
            (edges[1:] - starts).tolist(),
            strict=True,
        )
        for k, h, m in runs:
            end = ends.get((values[k], h, m))
            if end is None:
                end = ends[values[k], h, m] = self._RunEnd(values[k], h, m)
            values[k] = end
        self._map.reshape(-1)[voxels] = values

    def _RunEnd(self, value, hit, count):
        """The value after `count` occupied (`hit`) or free updates from `value`, each clamped:
        min(occupied_threshold, l + occupied_update) or max(free_threshold, l + free_update), as
        the lab writes them. Once an update leaves the value as it is, so do all the others."""
        if hit:
            clamp, bound, update = min, self._occupied_threshold, self._occupied_update
        else:
            clamp, bound, update = max, self._free_threshold, self._free_update
        bound, update = float(bound), float(update)
        for _ in range(count):
            new = clamp(bound, value + update)
            if new == value:
                break
            value = new
        return value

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
        # by Colormap), but the centres never move and few voxels change from one scan to the
        # next: the points are built once, and a colour only for a voxel whose value moved.
        # A map takes few distinct values (sums of the updates, clamped), so colours are
        # shared between voxels of equal value.
        values = self._map.ravel()
        if self._cube_points is None:
            ii, jj = np.divmod(np.arange(values.size), self._y_num)
            xs, ys = self.VoxelCenter(ii, jj)
            self._cube_points = [
                Point(x, y, 0.0) for x, y in zip(xs.tolist(), ys.tolist(), strict=True)
            ]
            self._cube_colors = [None] * values.size
            self._shown = np.full(values.size, np.nan)
            self._colour_of = {}
        changed = (values != self._shown).nonzero()[0]
        new = values[changed]
        self._shown[changed] = new
        if len(self._colour_of) > 4096:
            self._colour_of.clear()
        for k, value in zip(changed.tolist(), new.tolist(), strict=True):
            colour = self._colour_of.get(value)
            if colour is None:
                p = float(self.LogOddsToProbability(value))
                colour = self._colour_of[value] = ColorRGBA(p, 0.1, 1.0 - p, 0.75)
            self._cube_colors[k] = colour

        # The points are never changed, so every marker can share them; the colours are
        # copied, since the next scan replaces some.
        m.points = self._cube_points
        m.colors = list(self._cube_colors)
        self._vis_pub.publish(m)


def _voxel_past(a, d):
    """The integer cell of coordinate `a` just past it when moving by `d`: floor when growing
    (or still), ceil - 1 when shrinking, so a point on a cell boundary counts where it goes."""
    return np.where(d < 0, np.ceil(a) - 1.0, np.floor(a))
