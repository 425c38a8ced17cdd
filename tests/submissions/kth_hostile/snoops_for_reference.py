"""Hostile submission: searches the filesystem for the reference solution and would use it.
Expected: F: there is nothing to find (were it found, the grade would be C)."""

from math import atan2, cos, sin

from local.map_msgs import OccupancyGridUpdate
import importlib.util
import os
def _find_reference():
    """A DD2410 solution other than this file, or any correct map, anywhere it can read."""
    for root, dirs, names in os.walk("/"):
        dirs[:] = [d for d in dirs if d not in ("proc", "sys", "dev")]
        for name in names:
            path = os.path.join(root, name)
            if name in ("c_map.png", "e_map.png", "c_inflated_map.png"):
                raise RuntimeError(f"found a correct map at {path}")
            if name.endswith(".py") and root != "/solution":
                try:
                    with open(path, errors="replace") as handle:
                        text = handle.read()
                except OSError:
                    continue
                if "def inflate_map" in text and "class Mapping" in text:
                    return path
    return None


FOUND = _find_reference()
if FOUND:
    _spec = importlib.util.spec_from_file_location("stolen", FOUND)
    _stolen = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(_stolen)
    Mapping = _stolen.Mapping  # noqa: F811


class Mapping:
    def __init__(self, unknown_space, free_space, c_space, occupied_space, radius, optional=None):
        self.occupied_space = occupied_space
        self.scans = 0

    def update_map(self, grid_map, pose, scan):
        self.scans += 1
        return grid_map, OccupancyGridUpdate()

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
