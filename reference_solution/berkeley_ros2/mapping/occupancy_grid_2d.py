"""Berkeley C106A "Building Occupancy Grids with TurtleBot", ROS 2 Humble: the reference
`OccupancyGrid2d`.

The course's ROS 2 starter, solved: the same class, methods, imports and given helpers, in the
starter's own layout (its `lab6/` folder: this file beside the lab's others), so the lab's
`mapping_node.py`, `demo.launch.xml` and package files run it as they run a student's package
(the kit takes them from the lab's package, student_template/berkeley_ros2/mapping: this folder
holds only what a student writes). Never shipped to students and never readable by their code.

`load_parameters` declares every parameter under the name `demo.launch.xml` passes, with the
launch file's default (so a parameter the launch does not set still has the lab's value); a value
of the wrong type (rclpy's InvalidParameterTypeException: an int where a float is declared) or
out of range is an error naming the parameter, and the node does not initialize.

What `sensor_callback` computes for each scan, and how (vectorized across the rays, with the
per-ray semantics of the lab's loop kept exactly), is in `ray_updates.py`: the core this
reference shares with the ROS 1 one (`reference_solution/berkeley/mapping/src/ray_updates.py`,
which `ray_updates.py` beside this file links to). Given the same scans and poses both make the
same map, bit for bit.
"""

from __future__ import annotations

import numpy as np
import rclpy
import tf2_ros
from geometry_msgs.msg import Point
from mapping.ray_updates import RayUpdates
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import LaserScan
from std_msgs.msg import ColorRGBA
from transforms3d.euler import quat2euler
from visualization_msgs.msg import Marker

# (parameter, the launch file's default, attribute) of the values used as they are; the update
# probabilities and the grid's dimensions are read apart because they are converted.
_TEXT_PARAMS = (
    ("topics/sensor", "/scan", "_sensor_topic"),
    ("topics/vis", "/vis/map", "_vis_topic"),
    ("frames/sensor", "base_link", "_sensor_frame"),
    ("frames/fixed", "odom", "_fixed_frame"),
)
_PROBABILITY_PARAMS = (
    ("update/occupied", 0.7, "_occupied_update"),
    ("update/occupied_threshold", 0.97, "_occupied_threshold"),
    ("update/free", 0.3, "_free_update"),
    ("update/free_threshold", 0.03, "_free_threshold"),
)
_GRID_DEFAULTS = {"num": 25, "min": -10.0, "max": 10.0}


class OccupancyGrid2d(Node, RayUpdates):
    def __init__(self):
        super().__init__("occupancy_grid_2d")
        self._initialized = False

        # Set up the TF buffer and a listener that fills it from /tf.
        self._tf_buffer = tf2_ros.Buffer()
        self._tf_listener = tf2_ros.TransformListener(self._tf_buffer, self)

        # Load parameters.
        if not self.load_parameters():
            self.get_logger().error("Error loading parameters.")
            return

        # Register callbacks.
        if not self.register_callbacks():
            self.get_logger().error("Error registering callbacks.")
            return

        # Set up the map: log-odds 0 everywhere, i.e. every voxel unknown.
        self._map = np.zeros((self._x_num, self._y_num))
        self.prepare_rays()

        self._initialized = True

    def _parameter(self, name, default):
        """Declare `name` with the launch file's default; its value (the launch's, if it sets
        it), or None with an error naming it when the launch's value has another type."""
        try:
            return self.declare_parameter(name, default).value
        except ParameterException as e:
            self.get_logger().error(f"parameter {name}: {e}")
            return None

    def load_parameters(self):
        # Random downsampling fraction, i.e. only keep this fraction of rays.
        fraction = self._parameter("random_downsample", 0.1)
        if fraction is None:
            return False
        self._random_downsample = fraction

        # Dimensions and bounds. The resolution is not a parameter: `num` voxels span
        # [min, max], so each is (max - min) / num wide.
        for axis in ("x", "y"):
            values = [self._parameter(f"{axis}/{key}", d) for key, d in _GRID_DEFAULTS.items()]
            if any(v is None for v in values):
                return False
            num, low, high = values
            if num < 1 or not high > low:
                self.get_logger().error(
                    f"{axis}/num must be a positive integer and {axis}/min below {axis}/max "
                    f"(got {num}, {low}, {high})."
                )
                return False
            setattr(self, f"_{axis}_num", num)
            setattr(self, f"_{axis}_min", low)
            setattr(self, f"_{axis}_max", high)
            setattr(self, f"_{axis}_res", (high - low) / num)

        # Update parameters: probabilities in the launch file, log-odds in the map.
        for name, default, attribute in _PROBABILITY_PARAMS:
            p = self._parameter(name, default)
            if p is None:
                return False
            if not 0.0 < p < 1.0:
                self.get_logger().error(f"{name} must be a probability in (0, 1), got {p}.")
                return False
            setattr(self, attribute, self.probability_to_logodds(p))

        # Topics and frames.
        for name, default, attribute in _TEXT_PARAMS:
            value = self._parameter(name, default)
            if value is None:
                return False
            setattr(self, attribute, value)

        return True

    def register_callbacks(self):
        # Subscriber.
        qos_profile = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._sensor_sub = self.create_subscription(
            LaserScan, self._sensor_topic, self.sensor_callback, qos_profile
        )

        # Publisher.
        self._vis_pub = self.create_publisher(Marker, self._vis_topic, 10)

        return True

    # Callback to process sensor measurements.
    def sensor_callback(self, msg):
        if not self._initialized:
            self.get_logger().error("Was not initialized.")
            return

        # Get our current pose from TF.
        try:
            pose = self._tf_buffer.lookup_transform(
                self._fixed_frame, self._sensor_frame, rclpy.time.Time()
            )
        except Exception as e:
            # Writes an error message to the ROS log but does not raise an exception
            self.get_logger().error(f"TF lookup failed: {e}")
            return

        # Extract x, y coordinates and heading (yaw) angle of the turtlebot,
        # assuming that the turtlebot is on the ground plane.
        sensor_x = pose.transform.translation.x
        sensor_y = pose.transform.translation.y
        if abs(pose.transform.translation.z) > 0.05:
            self.get_logger().warn("Robot not on ground plane.")

        q = pose.transform.rotation
        roll, pitch, yaw = quat2euler([q.w, q.x, q.y, q.z])
        if abs(roll) > 0.1 or abs(pitch) > 0.1:
            self.get_logger().warn("Robot roll/pitch too large.")

        # Loop over all ranges in the LaserScan, all at once: update every voxel each kept ray
        # passes, once per ray (ray_updates.py). As in the starter, skipped rays go unreported.
        self.update_map(sensor_x, sensor_y, yaw, msg)

        # Visualize.
        self.visualize()

    # Convert (x, y) coordinates in fixed frame to grid coordinates.
    def point_to_voxel(self, x, y):
        grid_x = int((x - self._x_min) / self._x_res)
        grid_y = int((y - self._y_min) / self._y_res)

        if 0 <= grid_x < self._x_num and 0 <= grid_y < self._y_num:
            return (grid_x, grid_y)
        return None

    # Get the center point (x, y) corresponding to the given voxel.
    def voxel_center(self, ii, jj):
        center_x = self._x_min + (0.5 + ii) * self._x_res
        center_y = self._y_min + (0.5 + jj) * self._y_res

        return (center_x, center_y)

    # Convert between probabity and log-odds.
    def probability_to_logodds(self, p):
        return np.log(p / (1.0 - p))

    def logodds_to_probability(self, l):  # noqa: E741  # the lab's name
        return 1.0 / (1.0 + np.exp(-l))

    # Colormap to take log odds at a voxel to a RGBA color.
    def colormap(self, ii, jj):
        p = self.logodds_to_probability(self._map[ii, jj])

        return ColorRGBA(r=p, g=0.1, b=1.0 - p, a=0.75)

    # Visualize the map as a collection of flat cubes instead of
    # as a built-in OccupancyGrid message, since that gives us more
    # flexibility for things like color maps and stuff.
    def visualize(self):
        m = Marker()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = self._fixed_frame
        m.ns = "map"
        m.id = 0
        m.type = Marker.CUBE_LIST
        m.action = Marker.ADD
        m.scale.x = self._x_res
        m.scale.y = self._y_res
        m.scale.z = 0.01

        # The lab's cubes, with colormap's colours, kept from scan to scan (ray_updates.py).
        points, colours = self.cubes(self.voxel_center, self._point, self._colour)
        m.points.extend(points)
        m.colors.extend(colours)
        self._vis_pub.publish(m)

    @staticmethod
    def _point(x, y):
        return Point(x=x, y=y, z=0.0)

    def _colour(self, l):  # noqa: E741  # the lab's name for a log-odds value
        p = float(self.logodds_to_probability(l))
        return ColorRGBA(r=p, g=0.1, b=1.0 - p, a=0.75)
