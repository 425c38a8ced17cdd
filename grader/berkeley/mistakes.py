"""Mistakes students make in the Berkeley lab 6 callback, each made on purpose in a subclass of
the reference, for the grader's hints.

The grader runs these as solutions (in the sandbox, or in `occugrid maps berkeley`), each as a
package whose `occupancy_grid_2d.py` names one class of this file, beside the reference's
module copied as `reference_occupancy_grid_2d.py` (`grader.berkeley.hints.mistake_package`);
when a submission's maps are much closer to one of them than to the reference's, its report
names the mistake (`grader.berkeley.hints.MISTAKES` holds the hints). It imports the reference:
never shipped to students, and never imported by the grader.
"""

from __future__ import annotations

import numpy as np
import rospy
import tf
import tf2_ros
from reference_occupancy_grid_2d import _PROBABILITY_PARAMS, OccupancyGrid2d


class SinCosSwapped(OccupancyGrid2d):
    """x from sin and y from cos: the ray at angle a goes where the ray at pi/2 - a should."""

    def _trace_keys(self, sensor_x, sensor_y, angles, ranges):
        return super()._trace_keys(sensor_x, sensor_y, np.pi / 2 - angles, ranges)


class PositionNotAdded(OccupancyGrid2d):
    """The ray turns with the robot but starts at the fixed frame's origin."""

    def _trace_keys(self, sensor_x, sensor_y, angles, ranges):
        return super()._trace_keys(0.0, 0.0, angles, ranges)


class FreeUpdateSubtracted(OccupancyGrid2d):
    """A free voxel that is already negative gets the (negative) free update subtracted: it
    steps back towards occupied instead of further towards free."""

    def _run_end(self, value, hit, count):
        if hit:
            return super()._run_end(value, hit, count)
        free, bound = float(self._free_update), float(self._free_threshold)
        for _ in range(count):
            value = max(bound, value - free if value < 0 else value + free)
        return value


class _Unbounded(OccupancyGrid2d):
    """A mistake whose log-odds grow without bound: their colours' exp overflows to a
    probability of exactly 0 or 1, which is what the mistake shows."""

    def Visualize(self):
        with np.errstate(over="ignore"):
            super().Visualize()


class ProbabilitiesNotLogOdds(_Unbounded):
    """The four update parameters stored as the launch file's probabilities."""

    def LoadParameters(self):
        if not super().LoadParameters():
            return False
        for name, attribute in _PROBABILITY_PARAMS:
            setattr(self, attribute, float(rospy.get_param(name)))
        return True


class ThresholdsWrongSide(_Unbounded):
    """max(occupied_threshold, ...) and min(free_threshold, ...): each threshold a floor of the
    update that should stop at it."""

    def _run_end(self, value, hit, count):
        if hit:
            clamp, bound, update = max, self._occupied_threshold, self._occupied_update
        else:
            clamp, bound, update = min, self._free_threshold, self._free_update
        for _ in range(count):
            value = clamp(float(bound), value + float(update))
        return value


class UpdatedEveryStep(OccupancyGrid2d):
    """The handout's walk (numpy.arange back from the scan point in steps of a quarter voxel)
    without the once-per-ray rule: a voxel gets an update from every step that lands in it."""

    def SensorCallback(self, msg):
        try:
            pose = self._tf_buffer.lookup_transform(
                self._fixed_frame, self._sensor_frame, rospy.Time()
            )
        except (
            tf2_ros.LookupException,
            tf2_ros.ConnectivityException,
            tf2_ros.ExtrapolationException,
        ):
            return
        q = pose.transform.rotation
        yaw = tf.transformations.euler_from_quaternion([q.x, q.y, q.z, q.w])[2]
        x, y = pose.transform.translation.x, pose.transform.translation.y
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        kept = np.random.rand(ranges.size) <= self._random_downsample
        step = 0.25 * min(self._x_res, self._y_res)
        rays, cells, hits = [], [], []
        for idx in np.flatnonzero(kept & (ranges >= msg.range_min) & (ranges <= msg.range_max)):
            angle = yaw + msg.angle_min + idx * msg.angle_increment
            dist = np.arange(ranges[idx], 0.0, -step)
            ii = np.floor((x + dist * np.cos(angle) - self._x_min) / self._x_res).astype(int)
            jj = np.floor((y + dist * np.sin(angle) - self._y_min) / self._y_res).astype(int)
            inside = (ii >= 0) & (ii < self._x_num) & (jj >= 0) & (jj < self._y_num)
            rays.append(np.full(int(inside.sum()), idx))
            cells.append((ii * self._y_num + jj)[inside])
            hits.append((dist == ranges[idx])[inside])
        if rays:
            self.apply_updates(np.concatenate(rays), np.concatenate(cells), np.concatenate(hits))
        self.Visualize()


class QuaternionXyzw(OccupancyGrid2d):
    """The ROS 2 starter's `quat2euler` handed the quaternion in x, y, z, w order (transforms3d
    takes w first). For a robot on the ground, (0, 0, sin(yaw/2), cos(yaw/2)) read as w, x, y, z
    is a half turn about (0, sin(yaw/2), cos(yaw/2)): its yaw is pi whatever the heading, its roll
    the heading (the node's roll/pitch warning fires)."""

    def update_map(self, sensor_x, sensor_y, yaw, msg):
        from transforms3d.euler import quat2euler  # noqa: PLC0415  # the ROS 2 lab's library

        half = 0.5 * yaw
        wrong = quat2euler([0.0, 0.0, np.sin(half), np.cos(half)])[2]
        return super().update_map(sensor_x, sensor_y, wrong, msg)
