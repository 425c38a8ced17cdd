"""The DD2410 reference solution: the course's conventions on hand-made scans, its helpers, and
cell-for-cell agreement with a per-cell student-style solution on random scans."""

from __future__ import annotations

import copy
import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from occugrid.grid import KTH_CELLS, KTH_GEOMETRY, KTH_RADIUS, GridMap, raytrace
from occugrid.msgs import LaserScan, PoseStamped
from occugrid.ros import SITE_DIR

ROOT = Path(__file__).resolve().parents[1]
CENTRE = (0.05, 0.05)
UNK, FREE, CSP, OCC = KTH_CELLS  # unknown, free, c-space, occupied


def load_mapping_file(path: Path) -> ModuleType:
    """Import a course-style mapping.py the way the runner does: with SITE_DIR on sys.path."""
    sys.path.insert(0, SITE_DIR)
    try:
        name = f"kth_{path.parent.name}_{path.stem}"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(SITE_DIR)
    return module


@pytest.fixture(scope="module")
def reference() -> ModuleType:
    return load_mapping_file(ROOT / "reference_solution" / "kth" / "mapping.py")


@pytest.fixture(scope="module")
def percell() -> ModuleType:
    return load_mapping_file(ROOT / "tests" / "submissions" / "kth" / "percell_c.py")


@pytest.fixture(scope="module")
def e_only() -> ModuleType:
    return load_mapping_file(ROOT / "tests" / "submissions" / "kth" / "e_only.py")


def make(module: ModuleType, cls: str = "Mapping"):
    return getattr(module, cls)(
        unknown_space=UNK, free_space=FREE, c_space=CSP, occupied_space=OCC, radius=KTH_RADIUS
    )


def f32(values) -> list[float]:
    """Ranges as a bag delivers them: float32 values in a list of Python floats."""
    return np.asarray(values, dtype=np.float32).astype(np.float64).tolist()


def scan(ranges, angle_min=0.0, increment=math.pi / 2, range_min=0.12, range_max=3.5):
    msg = LaserScan()
    msg.angle_min = float(np.float32(angle_min))
    msg.angle_increment = float(np.float32(increment))
    msg.range_min = float(np.float32(range_min))
    msg.range_max = float(np.float32(range_max))
    msg.ranges = f32(ranges)
    return msg


def pose(x: float, y: float, yaw: float = 0.0) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = "odom"
    msg.pose.position.x = x
    msg.pose.position.y = y
    msg.pose.orientation.z = math.sin(yaw / 2)
    msg.pose.orientation.w = math.cos(yaw / 2)
    return msg


def small_map() -> GridMap:
    """20 x 20 cells of 0.1 m, corner at (-1, -1): the robot at CENTRE sits mid-cell (10, 10).

    Mid-cell, because the float32 angles of a scan put cos(pi/2) at -4e-8, not 0: a robot on
    a cell border would see its beams' endpoints flip to the neighbouring cell."""
    return GridMap("odom", 0.1, 20, 20, -1.0, -1.0, 0.0)


def cells_with(grid_map: GridMap, value: int) -> list[tuple[int, int]]:
    """(x, y) of every cell holding `value`, sorted."""
    ys, xs = np.nonzero(grid_map.data == value)
    return sorted(zip(xs.tolist(), ys.tolist(), strict=True))


# -- the given helpers ------------------------------------------------------------------------


def test_given_raytrace_is_occugrids(reference):
    mapping = make(reference)
    for end in [(x, y) for x in range(-20, 21) for y in range(-20, 21)]:
        assert mapping.raytrace((3, -2), (end[0] + 3, end[1] - 2)) == raytrace(
            (3, -2), (end[0] + 3, end[1] - 2)
        )


def test_add_to_map_raises_on_a_value_not_in_the_map_values(reference):
    mapping = make(reference)
    grid_map = small_map()
    with pytest.raises(ValueError, match="not an allowed value"):
        mapping.add_to_map(grid_map, 1, 1, 100)
    assert np.all(grid_map.data == UNK)


def test_add_to_map_writes_in_bounds_only(reference):
    mapping = make(reference)
    grid_map = small_map()
    assert mapping.add_to_map(grid_map, 19, 0, OCC) is True
    assert grid_map[19, 0] == OCC
    # Negative indices would wrap around a numpy array: they must not be written.
    assert mapping.add_to_map(grid_map, -1, 0, FREE) is False
    assert mapping.add_to_map(grid_map, 0, -1, FREE) is False
    assert mapping.add_to_map(grid_map, 20, 0, FREE) is False
    assert mapping.add_to_map(grid_map, 0, 20, FREE) is False
    assert cells_with(grid_map, FREE) == []
    assert cells_with(grid_map, OCC) == [(19, 0)]


def test_is_in_bounds_is_half_open(reference):
    mapping = make(reference)
    grid_map = GridMap(width=4, height=3)
    assert mapping.is_in_bounds(grid_map, 0, 0)
    assert mapping.is_in_bounds(grid_map, 3, 2)
    assert not mapping.is_in_bounds(grid_map, 4, 2)
    assert not mapping.is_in_bounds(grid_map, 3, 3)
    assert not mapping.is_in_bounds(grid_map, -1, 0)


# -- which beams count ------------------------------------------------------------------------


def test_range_equal_to_max_is_no_return(reference):
    grid_map, update = make(reference).update_map(small_map(), pose(*CENTRE), scan([3.5]))
    assert np.all(grid_map.data == UNK)
    assert (update.x, update.y, update.width, update.height, update.data) == (0, 0, 0, 0, [])


def test_range_just_below_max_is_a_return(reference):
    below = float(np.nextafter(np.float32(3.5), np.float32(0)))
    grid_map = GridMap("odom", 0.1, 100, 100, -5.0, -5.0, 0.0)
    grid_map, _ = make(reference).update_map(grid_map, pose(0.0, 0.0), scan([below]))
    assert cells_with(grid_map, OCC) == [(84, 50)]


def test_range_equal_to_min_is_no_return(reference):
    grid_map, _ = make(reference).update_map(small_map(), pose(*CENTRE), scan([0.12, 0.05]))
    assert np.all(grid_map.data == UNK)


def test_inf_and_nan_are_ignored(reference):
    ranges = [math.inf, math.nan, 0.3, -math.inf]
    grid_map, _ = make(reference).update_map(small_map(), pose(*CENTRE), scan(ranges))
    # Only beam 2 (angle pi) counts: x = int((0.05 - 0.3 + 1) / 0.1) = int(7.5) = 7.
    assert cells_with(grid_map, OCC) == [(7, 10)]
    assert cells_with(grid_map, FREE) == [(8, 10), (9, 10), (10, 10)]


# -- points to cells --------------------------------------------------------------------------


def test_endpoint_is_truncated_not_rounded(reference):
    # (0.31 + 0.05 + 1) / 0.1 = 13.6: int() gives 13, round() would give 14.
    grid_map, _ = make(reference).update_map(small_map(), pose(*CENTRE), scan([0.31]))
    assert cells_with(grid_map, OCC) == [(13, 10)]


def test_endpoint_left_of_the_origin_is_truncated_toward_zero(reference):
    # (0.05 - 1.1 + 1) / 0.1 = -0.5: int() gives cell 0, floor() would give -1 (off the map).
    grid_map, _ = make(reference).update_map(
        small_map(), pose(*CENTRE), scan([1.1], angle_min=math.pi)
    )
    assert cells_with(grid_map, OCC) == [(0, 10)]


def test_yaw_turns_the_beams(reference):
    grid_map, _ = make(reference).update_map(
        small_map(), pose(*CENTRE, yaw=math.pi / 2), scan([0.3])
    )
    assert cells_with(grid_map, OCC) == [(10, 13)]


def test_float32_angles_are_taken_as_they_are(reference):
    # float32(pi / 2) is a little more than pi / 2: the beam leans to -x by 1.3e-8 m, and from a
    # robot on a cell border that is the neighbouring column, as in the course's maps.
    grid_map, _ = make(reference).update_map(
        small_map(), pose(0.0, 0.0), scan([0.3, 0.3], increment=math.pi / 2)
    )
    assert cells_with(grid_map, OCC) == [(9, 13), (13, 10)]


def test_beam_angles_follow_angle_min_and_increment(reference):
    ranges = [0.3, 0.3, 0.3, 0.3]
    grid_map, _ = make(reference).update_map(
        small_map(), pose(*CENTRE), scan(ranges, angle_min=-math.pi / 2)
    )
    # Beams at -pi/2, 0, pi/2, pi.
    assert cells_with(grid_map, OCC) == [(7, 10), (10, 7), (10, 13), (13, 10)]


# -- free space and order ---------------------------------------------------------------------


def test_free_along_the_beam_then_occupied_at_the_end(reference):
    grid_map, _ = make(reference).update_map(small_map(), pose(*CENTRE), scan([0.3]))
    assert cells_with(grid_map, FREE) == [(10, 10), (11, 10), (12, 10)]
    assert cells_with(grid_map, OCC) == [(13, 10)]


def test_a_free_ray_never_clears_an_endpoint_of_the_same_scan(reference):
    # Both beams point along +x; the second one's ray crosses the first one's endpoint (13, 10).
    # Interleaving free and occupied beam by beam would leave (13, 10) free.
    grid_map, _ = make(reference).update_map(
        small_map(), pose(*CENTRE), scan([0.3, 0.7], increment=0.0)
    )
    assert cells_with(grid_map, OCC) == [(13, 10), (17, 10)]
    assert cells_with(grid_map, FREE) == [(x, 10) for x in (10, 11, 12, 14, 15, 16)]


def test_free_space_of_a_later_scan_clears_older_occupied_cells(reference):
    mapping = make(reference)
    grid_map, _ = mapping.update_map(small_map(), pose(*CENTRE), scan([0.3]))
    assert grid_map[13, 10] == OCC
    grid_map, _ = mapping.update_map(grid_map, pose(*CENTRE), scan([0.7]))
    assert grid_map[13, 10] == FREE
    assert cells_with(grid_map, OCC) == [(17, 10)]


def test_rays_leaving_the_map_mark_only_cells_inside(reference):
    # Robot in cell (1, 10); the beam ends at cell -3.
    grid_map, update = make(reference).update_map(
        small_map(), pose(-0.85, 0.05), scan([0.5], angle_min=math.pi)
    )
    assert cells_with(grid_map, FREE) == [(0, 10), (1, 10)]
    assert cells_with(grid_map, OCC) == []
    assert grid_map[19, 10] == UNK  # nothing wrapped around
    assert (update.x, update.y, update.width, update.height) == (0, 10, 2, 1)
    assert update.data.tolist() == [FREE, FREE]


# -- the update -------------------------------------------------------------------------------


def test_update_is_the_rectangle_with_its_current_values_row_major(reference):
    # Beams at 0 and pi/2: endpoints (13, 10) and (10, 12), robot at (10, 10).
    grid_map, update = make(reference).update_map(small_map(), pose(*CENTRE), scan([0.3, 0.2]))
    assert (update.x, update.y, update.width, update.height) == (10, 10, 4, 3)
    assert update.data.tolist() == [
        FREE, FREE, FREE, OCC,
        FREE, UNK, UNK, UNK,
        OCC, UNK, UNK, UNK,
    ]  # fmt: skip
    block = grid_map[10:14, 10:13]
    assert block.reshape(-1).tolist() == update.data.tolist()


def test_update_covers_the_robot_cell_when_the_endpoints_do_not(reference):
    _, update = make(reference).update_map(small_map(), pose(*CENTRE), scan([0.3]))
    assert (update.x, update.y, update.width, update.height) == (10, 10, 4, 1)
    assert update.data.tolist() == [FREE, FREE, FREE, OCC]


def test_update_is_empty_when_no_beam_returns(reference):
    _, update = make(reference).update_map(small_map(), pose(*CENTRE), scan([math.inf] * 4))
    assert (update.x, update.y, update.width, update.height, update.data) == (0, 0, 0, 0, [])


def test_update_fields_are_ints_and_data_an_int8_copy(reference):
    grid_map, update = make(reference).update_map(small_map(), pose(*CENTRE), scan([0.3]))
    assert all(type(v) is int for v in [update.x, update.y, update.width, update.height])
    # int8[] data as a numpy array (a valid int8[] value, and no per-cell Python objects),
    # a copy: later writes to the map leave a sent update as it was.
    assert update.data.dtype == np.int8
    grid_map[10, 10] = OCC
    assert update.data[0] == FREE


# -- inflation --------------------------------------------------------------------------------


def occupied_at(*cells: tuple[int, int], fill: int = UNK, size: int = 30) -> GridMap:
    grid_map = GridMap("odom", 0.1, size, size, 0.0, 0.0, 0.0, default_value=fill)
    for x, y in cells:
        grid_map[x, y] = OCC
    return grid_map


def test_inflation_is_inclusive_of_the_radius(reference):
    inflated = make(reference).inflate_map(occupied_at((15, 15)))
    for x, y in [(20, 15), (10, 15), (15, 20), (15, 10), (18, 19), (12, 11), (19, 12)]:
        assert inflated[x, y] == CSP, (x, y)
    for x, y in [(21, 15), (15, 9), (19, 19), (11, 11)]:
        assert inflated[x, y] == UNK, (x, y)
    # The disk of radius 5 holds 81 cells, one of them the occupied one.
    assert len(cells_with(inflated, CSP)) == 80
    assert cells_with(inflated, OCC) == [(15, 15)]


def test_inflation_never_overwrites_occupied_cells(reference):
    inflated = make(reference).inflate_map(occupied_at((15, 15), (17, 15), (15, 12)))
    assert cells_with(inflated, OCC) == [(15, 12), (15, 15), (17, 15)]


def test_inflation_turns_free_and_unknown_into_c_space(reference):
    grid_map = occupied_at((15, 15), fill=FREE)
    grid_map[16, 15] = UNK
    inflated = make(reference).inflate_map(grid_map)
    assert inflated[16, 15] == CSP
    assert inflated[14, 15] == CSP
    assert inflated[21, 15] == FREE
    assert len(cells_with(inflated, CSP)) == 80


def test_inflation_ignores_cells_outside_the_map(reference):
    inflated = make(reference).inflate_map(occupied_at((0, 0)))
    # The quarter disk inside the map: 26 cells with dx, dy >= 0, one of them occupied.
    assert len(cells_with(inflated, CSP)) == 25
    assert inflated[29, 29] == UNK
    assert inflated[29, 0] == UNK
    assert inflated[0, 29] == UNK


def test_inflation_works_on_a_copy(reference):
    grid_map = occupied_at((15, 15))
    inflated = make(reference).inflate_map(grid_map)
    assert isinstance(inflated, GridMap)
    assert cells_with(grid_map, CSP) == []
    assert len(cells_with(inflated, CSP)) == 80


def test_inflation_of_the_course_map_keeps_its_geometry(reference):
    grid_map = GridMap(**KTH_GEOMETRY)
    grid_map[150, 150] = OCC
    inflated = make(reference).inflate_map(grid_map)
    assert inflated.data.shape == (300, 300)
    assert inflated.get_origin().position.x == -3.75
    assert len(cells_with(inflated, CSP)) == 80


# -- E level ----------------------------------------------------------------------------------


def test_e_level_marks_only_endpoints_and_returns_an_empty_update(reference):
    grid_map, update = make(reference, "MappingE").update_map(
        small_map(), pose(*CENTRE), scan([0.3, 0.2])
    )
    assert cells_with(grid_map, OCC) == [(10, 12), (13, 10)]
    assert cells_with(grid_map, FREE) == []
    assert update.data == []


# -- agreement with a per-cell solution -------------------------------------------------------


def random_scan(rng: np.random.Generator) -> LaserScan:
    n = int(rng.integers(1, 91))
    ranges = rng.uniform(0.0, 4.0, n).astype(np.float32)
    specials = rng.integers(0, n, int(rng.integers(0, 6)))
    choices = np.array([np.inf, np.nan, 3.5, 0.12, -np.inf], dtype=np.float32)
    ranges[specials] = rng.choice(choices, specials.size)
    return scan(
        ranges,
        angle_min=float(rng.uniform(-math.pi, math.pi)),
        increment=float(rng.choice([2 * math.pi / 89, math.pi / 180, 0.07])),
    )


def random_pose(rng: np.random.Generator) -> PoseStamped:
    x, y = rng.uniform(-2.0, 2.2, 2)
    return pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))


def test_reference_equals_a_per_cell_solution_on_random_scans(reference, percell):
    rng = np.random.default_rng(2410)
    fast, slow = make(reference), make(percell)
    # 64 x 48 cells of 5 cm, corner at (-1.3, -1.1): many rays leave it, some poses are off it.
    geometry = ("odom", 0.05, 64, 48, -1.3, -1.1, 0.0)
    fast_map, slow_map = GridMap(*geometry), GridMap(*geometry)
    for k in range(300):
        p, s = random_pose(rng), random_scan(rng)
        fast_map, fast_update = fast.update_map(fast_map, p, s)
        slow_map, slow_update = slow.update_map(slow_map, p, s)
        assert np.array_equal(fast_map.data, slow_map.data), k
        assert (fast_update.x, fast_update.y) == (slow_update.x, slow_update.y), k
        assert (fast_update.width, fast_update.height) == (slow_update.width, slow_update.height)
        assert list(fast_update.data) == [int(v) for v in slow_update.data], k
        if k % 30 == 29:
            fast_inflated = fast.inflate_map(fast_map)
            slow_inflated = slow.inflate_map(copy.deepcopy(slow_map))
            assert np.array_equal(fast_inflated.data, slow_inflated.data), k
    assert len(cells_with(fast_map, OCC)) > 50
    assert len(cells_with(fast_map, FREE)) > 1000


def test_reference_equals_a_per_cell_solution_on_the_course_map(reference, percell):
    rng = np.random.default_rng(89)
    fast, slow = make(reference), make(percell)
    fast_map, slow_map = GridMap(**KTH_GEOMETRY), GridMap(**KTH_GEOMETRY)
    for _ in range(20):
        p = random_pose(rng)
        ranges = rng.uniform(0.1, 3.6, 90).astype(np.float32)
        s = scan(ranges, angle_min=0.0, increment=2 * math.pi / 89)
        fast_map, fast_update = fast.update_map(fast_map, p, s)
        slow_map, slow_update = slow.update_map(slow_map, p, s)
        assert list(fast_update.data) == [int(v) for v in slow_update.data]
    assert np.array_equal(fast_map.data, slow_map.data)
    assert np.array_equal(fast.inflate_map(fast_map).data, slow.inflate_map(slow_map).data)


def test_e_level_reference_equals_a_per_cell_e_solution(reference, e_only):
    rng = np.random.default_rng(7)
    fast, slow = make(reference, "MappingE"), make(e_only)
    geometry = ("odom", 0.05, 64, 48, -1.3, -1.1, 0.0)
    fast_map, slow_map = GridMap(*geometry), GridMap(*geometry)
    for _ in range(200):
        p, s = random_pose(rng), random_scan(rng)
        fast_map, fast_update = fast.update_map(fast_map, p, s)
        slow_map, _ = slow.update_map(slow_map, p, s)
        assert fast_update.data == []
    assert np.array_equal(fast_map.data, slow_map.data)
    assert len(cells_with(fast_map, OCC)) > 50
    assert cells_with(fast_map, FREE) == []
