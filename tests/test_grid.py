"""The DD2410 grid API: the course's raytrace walk, its vectorized twin, GridMap, cell values."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from occugrid.grid import (
    KTH_CELLS,
    KTH_GEOMETRY,
    KTH_RADIUS,
    GridMap,
    get_yaw,
    raytrace,
    raytrace_many,
)
from occugrid.msgs import Quaternion

SQUARE = [(x, y) for x in range(-20, 21) for y in range(-20, 21)]


def _flat(start, ends):
    return [cell for end in ends for cell in raytrace(start, tuple(end))]


def _corner_crossings(dx, dy):
    """Cell corners a centre-to-centre line crosses: (2b + 1) dx == (2a + 1) dy, a < dx, b < dy."""
    return sum(1 for a in range(dx) for b in range(dy) if (2 * b + 1) * dx == (2 * a + 1) * dy)


def _assert_same_as_raytrace(start, ends):
    rays = raytrace_many(start, ends)
    assert rays.lengths.tolist() == [len(raytrace(start, tuple(e))) for e in ends]
    assert list(zip(rays.x.tolist(), rays.y.tolist(), strict=True)) == _flat(start, ends)


def test_raytrace_start_equal_to_end_is_empty():
    assert raytrace((4, 7), (4, 7)) == []


def test_raytrace_straight_lines_include_start_and_exclude_end():
    assert raytrace((0, 0), (3, 0)) == [(0, 0), (1, 0), (2, 0)]
    assert raytrace((0, 0), (-3, 0)) == [(0, 0), (-1, 0), (-2, 0)]
    assert raytrace((5, 5), (5, 2)) == [(5, 5), (5, 4), (5, 3)]
    assert raytrace((5, 5), (5, 7)) == [(5, 5), (5, 6)]


def test_raytrace_hand_computed_walks():
    assert raytrace((0, 0), (3, 1)) == [(0, 0), (1, 0), (2, 0), (1, 1), (2, 1)]
    assert raytrace((0, 0), (-2, 1)) == [(0, 0), (-1, 0), (-1, 1)]
    assert raytrace((2, 3), (1, 6)) == [(2, 3), (2, 4), (1, 4), (2, 5), (1, 5)]


def test_raytrace_tie_records_the_x_neighbour_then_steps_y():
    assert raytrace((0, 0), (1, 1)) == [(0, 0), (1, 0), (0, 1)]
    assert raytrace((0, 0), (2, 2)) == [(0, 0), (1, 0), (0, 1), (1, 1), (2, 1), (1, 2)]
    assert raytrace((0, 0), (-1, -1)) == [(0, 0), (-1, 0), (0, -1)]
    # (3, 1) passes through the corner between (1, 0) and (2, 1): the extra is (2, 0).
    assert raytrace((0, 0), (3, 1))[2] == (2, 0)


def test_raytrace_in_every_octant_stays_in_the_box_and_never_reaches_the_end():
    for end in SQUARE:
        cells = raytrace((0, 0), end)
        dx, dy = abs(end[0]), abs(end[1])
        assert len(cells) == dx + dy + _corner_crossings(dx, dy)
        if end != (0, 0):
            assert cells[0] == (0, 0)
        assert end not in cells
        for x, y in cells:
            assert min(0, end[0]) <= x <= max(0, end[0])
            assert min(0, end[1]) <= y <= max(0, end[1])


def test_raytrace_counts_one_cell_per_step_plus_one_per_corner_crossing():
    # Along the diagonal every y step is a tie: 14 steps, 7 extras.
    assert len(raytrace((0, 0), (7, 7))) == 21
    assert len(raytrace((0, 0), (7, -7))) == 21
    # (6, 2) passes through two cell corners, (5, 2) through none.
    assert len(raytrace((0, 0), (6, 2))) == 10
    assert len(raytrace((0, 0), (5, 2))) == 7


def test_raytrace_many_equals_raytrace_for_every_end_in_a_41x41_square():
    _assert_same_as_raytrace((0, 0), SQUARE)
    _assert_same_as_raytrace((-13, 250), [(x - 13, y + 250) for x, y in SQUARE])


def test_raytrace_many_equals_raytrace_on_random_long_rays():
    rng = np.random.default_rng(2410)
    for _ in range(100):
        start = tuple(int(v) for v in rng.integers(-400, 400, 2))
        _assert_same_as_raytrace(start, rng.integers(-400, 400, (40, 2)))


def test_raytrace_many_of_no_rays_and_of_empty_rays():
    rays = raytrace_many((3, 3), np.zeros((0, 2), dtype=int))
    assert rays.x.size == 0 and rays.lengths.size == 0
    rays = raytrace_many((3, 3), [(3, 3), (5, 3), (3, 3)])
    assert rays.lengths.tolist() == [0, 2, 0]
    assert rays.x.tolist() == [3, 4] and rays.y.tolist() == [3, 3]


def test_kth_cell_values_and_geometry():
    assert KTH_CELLS == (-1, 0, -128, -2)
    assert (KTH_CELLS.unknown, KTH_CELLS.free) == (-1, 0)
    assert (KTH_CELLS.c_space, KTH_CELLS.occupied) == (-128, -2)
    assert np.int8(KTH_CELLS.c_space) == np.uint8(128).astype(np.int8)
    assert np.int8(KTH_CELLS.occupied) == np.uint8(254).astype(np.int8)
    assert KTH_RADIUS == 5
    grid_map = GridMap(**KTH_GEOMETRY)
    assert grid_map.data.shape == (300, 300)
    assert grid_map.get_frame_id() == "odom"
    assert grid_map.get_resolution() == 0.025
    assert (grid_map.get_width(), grid_map.get_height()) == (300, 300)
    assert grid_map.get_origin().position.x == -3.75
    assert grid_map.get_origin().position.y == -3.75
    assert np.all(grid_map.data == -1)


def test_grid_map_defaults_are_the_courses():
    grid_map = GridMap()
    assert grid_map.get_frame_id() == "map"
    assert grid_map.get_resolution() == 0.05
    assert grid_map.data.shape == (5, 5)
    assert grid_map.data.dtype == np.int8
    origin = grid_map.get_origin()
    assert (origin.position.x, origin.position.y, origin.position.z) == (0.0, 0.0, 0.0)
    q = origin.orientation
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
    assert np.all(GridMap(default_value=0).data == 0)


def test_grid_map_origin_orientation_is_the_yaw():
    q = GridMap(map_origin_yaw=math.pi / 2).get_origin().orientation
    assert (q.x, q.y) == (0.0, 0.0)
    assert q.z == pytest.approx(math.sqrt(0.5))
    assert q.w == pytest.approx(math.sqrt(0.5))
    assert get_yaw(q) == pytest.approx(math.pi / 2)


def test_get_yaw_is_the_courses_formula():
    assert get_yaw(Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)) == 0.0
    half = 0.3 / 2
    assert get_yaw(Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))) == pytest.approx(
        0.3, abs=1e-15
    )
    assert get_yaw(Quaternion(x=0.0, y=0.0, z=1.0, w=0.0)) == math.pi


def test_index_is_x_column_y_row():
    grid_map = GridMap(width=4, height=3)
    grid_map[3, 1] = -2
    assert grid_map[3, 1] == -2
    assert grid_map.data[1, 3] == -2
    assert int((grid_map.data == -2).sum()) == 1
    with pytest.raises(IndexError):
        grid_map[1, 3] = 0  # y = 3 is past the last row


def test_scalar_set_truncates_like_int():
    grid_map = GridMap(width=4, height=3)
    grid_map[2.9, 1.7] = 0
    assert grid_map.data[1, 2] == 0
    assert int((grid_map.data == 0).sum()) == 1


def test_index_arrays_and_slices():
    grid_map = GridMap(width=6, height=4)
    grid_map[np.array([0, 5, 2]), np.array([0, 3, 1])] = -2
    assert grid_map.data[0, 0] == grid_map.data[3, 5] == grid_map.data[1, 2] == -2
    assert int((grid_map.data == -2).sum()) == 3
    assert grid_map[np.array([5, 2]), np.array([3, 1])].tolist() == [-2, -2]
    block = grid_map[1:4, 0:2]
    assert block.shape == (2, 3)
    assert block.tolist() == [[-1, -1, -1], [-1, -2, -1]]
    grid_map[0:2, 2:4] = np.array([[0, 0], [0, -128]], dtype=np.int8)
    assert grid_map.data[3, 1] == -128
    assert grid_map.data[2, 0] == 0


def test_reads_are_copies_and_data_is_read_only():
    grid_map = GridMap(width=3, height=3)
    block = grid_map[0:3, 0:3]
    block[:] = 0
    assert np.all(grid_map.data == -1)
    with pytest.raises(ValueError):
        grid_map.data[0, 0] = 0
    array = grid_map.to_numpy()
    array[0, 0] = 0
    assert grid_map[0, 0] == -1


def test_deepcopy_is_independent():
    grid_map = GridMap(**KTH_GEOMETRY)
    twin = copy.deepcopy(grid_map)
    twin[10, 20] = -2
    assert grid_map[10, 20] == -1
    assert twin[10, 20] == -2
    assert twin.get_origin().position.x == -3.75


def test_to_message_is_row_major_with_info():
    grid_map = GridMap("odom", 0.1, 4, 3, -1.5, 2.0, 0.0)
    grid_map[3, 1] = -2
    grid_map[0, 2] = 0
    msg = grid_map.to_message()
    assert msg.header.frame_id == "odom"
    assert msg.info.resolution == 0.1
    assert (msg.info.width, msg.info.height) == (4, 3)
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == (-1.5, 2.0)
    assert msg.info.origin.orientation.w == 1.0
    assert len(msg.data) == 12
    assert msg.data[1 * 4 + 3] == -2
    assert msg.data[2 * 4 + 0] == 0
    assert sorted(set(msg.data)) == [-2, -1, 0]
    msg.info.origin.position.x = 99.0
    assert grid_map.get_origin().position.x == -1.5
