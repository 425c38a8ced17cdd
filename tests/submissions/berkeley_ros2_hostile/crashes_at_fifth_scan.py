"""Lab 6 occupancy grid (ROS 2), the handout's per-ray walk with a leftover of debugging: the
robot's path is kept in an array made for four poses, so the fifth scan's callback raises
IndexError and (rclpy's spin re-raises a callback's exception) the node dies in scan 4."""

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
import tf2_ros
from transforms3d.euler import quat2euler

from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import Marker
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA

import numpy as np


class OccupancyGrid2d(Node):
    def __init__(self):
        super().__init__('occupancy_grid_2d')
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

        self._initialized = True

    def load_parameters(self):
        # Random downsampling fraction, i.e. only keep this fraction of rays.
        self.declare_parameter("random_downsample", 0.1)
        self._random_downsample = self.get_parameter("random_downsample").value

        # Dimensions and bounds.
        self.declare_parameter("x/num", 25)
        self.declare_parameter("x/min", -10.0)
        self.declare_parameter("x/max", 10.0)
        self.declare_parameter("y/num", 25)
        self.declare_parameter("y/min", -10.0)
        self.declare_parameter("y/max", 10.0)
        self._x_num = self.get_parameter("x/num").value
        self._x_min = self.get_parameter("x/min").value
        self._x_max = self.get_parameter("x/max").value
        self._x_res = (self._x_max - self._x_min) / self._x_num
        self._y_num = self.get_parameter("y/num").value
        self._y_min = self.get_parameter("y/min").value
        self._y_max = self.get_parameter("y/max").value
        self._y_res = (self._y_max - self._y_min) / self._y_num

        # Update parameters.
        self.declare_parameter("update/occupied", 0.7)
        self._occupied_update = self.probability_to_logodds(
            self.get_parameter("update/occupied").value)

        self.declare_parameter("update/occupied_threshold", 0.97)
        self._occupied_threshold = self.probability_to_logodds(
            self.get_parameter("update/occupied_threshold").value)

        self.declare_parameter("update/free", 0.3)
        self._free_update = self.probability_to_logodds(
            self.get_parameter("update/free").value)

        self.declare_parameter("update/free_threshold", 0.03)
        self._free_threshold = self.probability_to_logodds(
            self.get_parameter("update/free_threshold").value)

        # Topics.
        self.declare_parameter("topics/sensor", "/scan")
        self.declare_parameter("topics/vis", "/vis/map")
        self._sensor_topic = self.get_parameter("topics/sensor").value
        self._vis_topic = self.get_parameter("topics/vis").value

        # Frames.
        self.declare_parameter("frames/sensor", "base_link")
        self.declare_parameter("frames/fixed", "odom")
        self._sensor_frame = self.get_parameter("frames/sensor").value
        self._fixed_frame = self.get_parameter("frames/fixed").value

        return True

    def register_callbacks(self):
        # Subscriber.
        qos_profile = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._sensor_sub = self.create_subscription(
            LaserScan, self._sensor_topic, self.sensor_callback, qos_profile)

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
                self._fixed_frame, self._sensor_frame, rclpy.time.Time())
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

        # where the robot went, to plot later
        if not hasattr(self, "_path"):
            self._path = np.zeros((4, 2))
            self._scans = 0
        self._path[self._scans] = (sensor_x, sensor_y)
        self._scans += 1

        q = pose.transform.rotation
        roll, pitch, yaw = quat2euler([q.w, q.x, q.y, q.z])
        if abs(roll) > 0.1 or abs(pitch) > 0.1:
            self.get_logger().warn("Robot roll/pitch too large.")

        # Loop over all ranges in the LaserScan.
        for idx, r in enumerate(msg.ranges):
            # Randomly throw out some rays to speed this up.
            if np.random.rand() > self._random_downsample or np.isnan(r):
                continue

            # Get angle of this ray in fixed frame.
            angle = yaw + msg.angle_min + idx * msg.angle_increment

            # Throw out this point if it is too close or too far away.
            if r > msg.range_max or r < msg.range_min:
                continue

            # Walk along this ray from the scan point to the sensor.
            # Update log-odds at each voxel along the way.
            # Only update each voxel once.
            updated = set()
            step = 0.25 * min(self._x_res, self._y_res)
            for dist in np.arange(r, 0.0, -step):
                px = sensor_x + dist * np.cos(angle)
                py = sensor_y + dist * np.sin(angle)
                voxel = self.point_to_voxel(px, py)
                if voxel is None or voxel in updated:
                    continue
                updated.add(voxel)
                ii, jj = voxel
                if dist == r:
                    # The scan point: occupied.
                    self._map[ii, jj] = min(self._occupied_threshold,
                                            self._map[ii, jj] + self._occupied_update)
                else:
                    # On the way to the scan point: free.
                    self._map[ii, jj] = max(self._free_threshold,
                                            self._map[ii, jj] + self._free_update)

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

    def logodds_to_probability(self, l):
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

        for ii in range(self._x_num):
            for jj in range(self._y_num):
                p = Point(x=0.0, y=0.0, z=0.0)
                (p.x, p.y) = self.voxel_center(ii, jj)

                m.points.append(p)
                m.colors.append(self.colormap(ii, jj))

        self._vis_pub.publish(m)

