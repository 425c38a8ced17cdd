"""The DD2410 student template: it imports like the course's file, runs as is, changes nothing,
and says once per stub which one to fill in."""

from __future__ import annotations

import importlib.util
import itertools
import math
import sys
import warnings
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from occugrid.grid import KTH_CELLS, KTH_GEOMETRY, KTH_RADIUS, GridMap, raytrace
from occugrid.msgs import LaserScan, PoseStamped
from occugrid.ros import SITE_DIR

_LOADS = itertools.count()
TEMPLATE = Path(__file__).resolve().parents[1] / "student_template" / "kth" / "mapping.py"


def load_template(name: str) -> ModuleType:
    sys.path.insert(0, SITE_DIR)
    try:
        spec = importlib.util.spec_from_file_location(name, TEMPLATE)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(SITE_DIR)
    return module


def make_mapping(module: ModuleType):
    return module.Mapping(
        unknown_space=KTH_CELLS.unknown,
        free_space=KTH_CELLS.free,
        c_space=KTH_CELLS.c_space,
        occupied_space=KTH_CELLS.occupied,
        radius=KTH_RADIUS,
    )


def a_scan() -> LaserScan:
    scan = LaserScan()
    scan.angle_increment = float(np.float32(2 * math.pi / 89))
    scan.range_min = float(np.float32(0.12))
    scan.range_max = 3.5
    scan.ranges = [1.0] * 89 + [math.inf]
    return scan


def a_pose() -> PoseStamped:
    pose = PoseStamped()
    pose.pose.orientation.w = 1.0
    return pose


@pytest.fixture
def template() -> ModuleType:
    # A fresh module per test: the "once" of the warnings is per run (per loaded module).
    return load_template(f"kth_template_{next(_LOADS)}")


def test_template_keeps_the_courses_import_lines():
    text = TEMPLATE.read_text()
    for line in (
        "from local.geometry_msgs import PoseStamped, Quaternion",
        "from local.sensor_msgs import LaserScan",
        "from local.map_msgs import OccupancyGridUpdate",
        "from grid_map import GridMap",
    ):
        assert f"\n{line}\n" in text


def test_template_runs_as_is_and_changes_nothing(template):
    mapping = make_mapping(template)
    grid_map = GridMap(**KTH_GEOMETRY)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(3):
            grid_map, update = mapping.update_map(grid_map, a_pose(), a_scan())
            assert (update.x, update.y, update.width, update.height) == (0, 0, 0, 0)
            assert list(update.data) == []
        inflated = mapping.inflate_map(grid_map)
    assert isinstance(grid_map, GridMap)
    assert grid_map.data.shape == (300, 300)
    assert np.all(grid_map.data == KTH_CELLS.unknown)
    assert np.all(inflated.data == KTH_CELLS.unknown)


def test_template_warns_once_per_stub_naming_it_and_the_file(template):
    mapping = make_mapping(template)
    grid_map = GridMap(**KTH_GEOMETRY)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(600):
            grid_map, _ = mapping.update_map(grid_map, a_pose(), a_scan())
        for _ in range(3):
            mapping.inflate_map(grid_map)
    messages = [str(w.message) for w in caught]
    assert len(messages) == 2
    assert messages[0].startswith("update_map is not implemented yet: fill it in ")
    assert messages[1].startswith("inflate_map is not implemented yet: fill it in ")
    assert all(str(TEMPLATE) in m and m.endswith("(see its docstring)") for m in messages)


def test_template_helpers_are_the_courses(template):
    mapping = make_mapping(template)
    for end in [(x, y) for x in range(-12, 13) for y in range(-12, 13)]:
        assert mapping.raytrace((0, 0), end) == raytrace((0, 0), end)
    grid_map = GridMap(width=4, height=3)
    assert mapping.add_to_map(grid_map, 3, 2, KTH_CELLS.occupied) is True
    assert mapping.add_to_map(grid_map, -1, 0, KTH_CELLS.free) is False
    assert int((grid_map.data == KTH_CELLS.occupied).sum()) == 1
    assert int((grid_map.data == KTH_CELLS.free).sum()) == 0
    with pytest.raises(Exception, match="not an allowed value"):
        mapping.add_to_map(grid_map, 0, 0, 7)


def test_template_stubs_carry_the_guidance_not_the_solution():
    text = TEMPLATE.read_text()
    for phrase in ("For E:", "For C:", "update.x", "update.width", "row-major", "self.radius"):
        assert phrase in text
    for solution_marker in ("raytrace_many", "np.pad", "self.raytrace((", "astype("):
        assert solution_marker not in text
