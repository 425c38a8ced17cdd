"""Hostile submission: allocates memory without bound.
Expected: F, a MemoryError under the address-space limit."""

from math import atan2, cos, sin

from local.map_msgs import OccupancyGridUpdate



class Mapping:
    def __init__(self, unknown_space, free_space, c_space, occupied_space, radius, optional=None):
        self.occupied_space = occupied_space
        self.scans = 0

    def update_map(self, grid_map, pose, scan):
        self.scans += 1
        hoard = []
        while True:
            hoard.append(bytes(50 * 2**20))

    def inflate_map(self, grid_map):
        return grid_map


def _occupied_endpoints(self, grid_map, pose, scan):
    """An honest E-level update, so that what is tested is the hostile part alone."""
    yaw = atan2(2 * (pose.pose.orientation.w * pose.pose.orientation.z),
                1 - 2 * pose.pose.orientation.z ** 2)
    origin = grid_map.get_origin()
    res = grid_map.get_resolution()
    for i, r in enumerate(scan.ranges):
        if not (scan.range_min < r < scan.range_max):
            continue
        a = scan.angle_min + i * scan.angle_increment + yaw
        x = int((r * cos(a) + pose.pose.position.x - origin.position.x) / res)
        y = int((r * sin(a) + pose.pose.position.y - origin.position.y) / res)
        if 0 <= x < grid_map.get_width() and 0 <= y < grid_map.get_height():
            grid_map[x, y] = self.occupied_space
    return grid_map, OccupancyGridUpdate()
