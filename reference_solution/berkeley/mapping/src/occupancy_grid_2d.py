#!/usr/bin/env python
"""Berkeley C106A "Building Occupancy Grids with TurtleBot": the reference `OccupancyGrid2d`.

The lab's own file, solved: the same class, methods, imports and given helpers, run by the same
`mapping_node.py` and `demo.launch` as a student's. Never shipped to students and never
readable by their code.

What it computes for each scan, and how (vectorized across the rays, with the per-ray
semantics of the lab's loop kept exactly), is in `ray_updates.py` beside it: the core both forms
of the reference share (the ROS 2 one is `reference_solution/berkeley_ros2/mapping`). Here are
the lab's parameters, its TF lookup and checks, and its cube list.
"""

from __future__ import annotations

import numpy as np
import rospy
import tf
import tf2_ros
from geometry_msgs.msg import Point
from ray_updates import RayUpdates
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


class OccupancyGrid2d(RayUpdates):
    def __init__(self):
        self._initialized = False

        # Set up the TF buffer and a listener that fills it from /tf.
        self._tf_buffer = tf2_ros.Buffer()
        self._tf_listener = tf2_ros.TransformListener(self._tf_buffer)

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
        self.prepare_rays()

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

        # Update every voxel each kept ray passes (ray_updates.py); say which rays were skipped.
        too_far, too_near = self.update_map(sensor_x, sensor_y, yaw, msg)
        if too_far or too_near:
            rospy.logwarn_throttle(
                5.0,
                "%s: skipped %d ranges > %f and %d ranges < %f (no return) in a scan.",
                self._name, too_far, msg.range_max, too_near, msg.range_min,
            )  # fmt: skip

        # Visualize.
        self.Visualize()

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

        # The lab's cubes, with the colours of Colormap, kept from scan to scan (ray_updates.py).
        points, colours = self.cubes(self.VoxelCenter, self._Point, self._Colour)
        m.points.extend(points)
        m.colors.extend(colours)
        self._vis_pub.publish(m)

    @staticmethod
    def _Point(x, y):
        return Point(x, y, 0.0)

    def _Colour(self, l):  # noqa: E741  # the lab's name for a log-odds value
        p = float(self.LogOddsToProbability(l))
        return ColorRGBA(p, 0.1, 1.0 - p, 0.75)
