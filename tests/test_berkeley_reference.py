"""The Berkeley reference solution: the lab's parameters, its update rule voxel by voxel on
hand-made scans, the exact ray traversal, ray-order clamping, edges, and the cube list."""

from __future__ import annotations

import importlib.util
import itertools
import math
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from berkeley_bags import SEC, scan, still_records, write

from occugrid.assignments.berkeley import run_berkeley
from occugrid.ros import SITE_DIR, node
from occugrid.ros.launch import load_launch

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"
TEMPLATE = ROOT / "student_template" / "berkeley" / "mapping"
LAUNCH = TEMPLATE / "launch" / "demo.launch"


def logit(p: float) -> float:
    """The lab's ProbabilityToLogOdds."""
    return float(np.log(p / (1.0 - p)))


A, H = logit(0.7), logit(0.97)  # occupied_update, occupied_threshold
B, L = logit(0.3), logit(0.03)  # free_update, free_threshold
ONE = {"random_downsample": "1.0"}
_LOADS = itertools.count()

if SITE_DIR not in sys.path:
    sys.path.insert(0, SITE_DIR)

import rospy  # noqa: E402  # from SITE_DIR, as student code gets it


def load_module(package: Path) -> ModuleType:
    """A fresh import of the package's occupancy_grid_2d.py, with rospy from SITE_DIR and its
    own folder first on sys.path."""
    path = package / "src" / "occupancy_grid_2d.py"
    spec = importlib.util.spec_from_file_location(f"berkeley_grid_{next(_LOADS)}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(path.parent))  # as rosrun has it: the reference imports ray_updates
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(path.parent))
    return module


def new_grid(
    overrides: dict[str, str] | None = None, drop: str | None = None, package: Path = REFERENCE
) -> tuple[Any, node.Master]:
    """An OccupancyGrid2d of `package` in a fresh graph, named /mapper as the launch file names
    it, with the launch file's parameters (minus `drop`); not initialized yet."""
    params = load_launch(LAUNCH, overrides).params
    if drop is not None:
        del params[drop]
    master = node.reset()
    master.params.update(params)
    master.configure_node("/mapper")
    rospy.init_node("mapping_node")
    return load_module(package).OccupancyGrid2d(), master


def wall_scan(extra: list[float] | None = None) -> Any:
    """Three rays at -5, 0 and +5 degrees ending on a wall 2.2 m ahead, then `extra` rays."""
    step = math.radians(5.0)
    ranges = [2.2 / math.cos(step), 2.2, 2.2 / math.cos(step), *(extra or [])]
    return scan(0, ranges, angle_min=-step, angle_increment=step)


def run_still(tmp_path: Path, pose: tuple[float, float, float], scans: list[Any], **kw: Any):
    bag = write(tmp_path / f"still_{next(_LOADS)}.bag", still_records(pose, scans))
    return run_berkeley(bag, REFERENCE, overrides={**ONE, **kw.pop("overrides", {})}, **kw)


def sequential(value: float, update: float, times: int) -> float:
    for _ in range(times):
        value = min(H, value + update) if update > 0 else max(L, value + update)
    return value


# -- parameters -------------------------------------------------------------------------------


def test_defaults_are_loaded_with_their_types_and_log_odds() -> None:
    grid, _ = new_grid()
    assert grid.Initialize() is True
    assert grid._name == "/mapper/grid_map_2d"
    assert (grid._x_num, grid._y_num) == (25, 25)
    assert isinstance(grid._x_num, int) and isinstance(grid._y_num, int)
    assert (grid._x_min, grid._x_max, grid._y_min, grid._y_max) == (-10.0, 10.0, -10.0, 10.0)
    assert (grid._x_res, grid._y_res) == (0.8, 0.8)
    assert grid._random_downsample == 0.1
    assert grid._occupied_update == pytest.approx(0.8472978603872037, abs=1e-15)
    assert grid._occupied_threshold == pytest.approx(3.4760986898352733, abs=1e-15)
    assert grid._free_update == pytest.approx(-0.8472978603872037, abs=1e-15)
    assert grid._free_threshold == pytest.approx(-3.4760986898352733, abs=1e-15)
    assert (grid._sensor_topic, grid._vis_topic) == ("/scan", "/vis/map")
    assert (grid._sensor_frame, grid._fixed_frame) == ("base_link", "odom")
    assert grid._map.shape == (25, 25) and grid._map.dtype == np.float64
    assert not grid._map.any()


def test_command_line_overrides_change_the_grid() -> None:
    grid, _ = new_grid({"x_num": "50", "y_max": "6.0", "occupied_update": "0.9"})
    assert grid.Initialize() is True
    assert (grid._x_num, grid._x_res) == (50, 0.4)
    assert grid._y_res == pytest.approx(16.0 / 25)
    assert grid._map.shape == (50, 25)
    assert grid._occupied_update == pytest.approx(math.log(9.0))


@pytest.mark.parametrize(
    "param",
    [
        "/mapper/random_downsample",
        "/mapper/x/num",
        "/mapper/y/max",
        "/mapper/update/free_threshold",
        "/mapper/topics/vis",
        "/mapper/frames/fixed",
    ],
)
def test_initialize_returns_false_and_names_a_missing_parameter(param: str) -> None:
    grid, master = new_grid(drop=param)
    assert grid.Initialize() is False
    errors = [r.text for r in master.log if r.level == "ERROR"]
    assert errors == [
        f"/mapper/grid_map_2d: missing parameter {param}.",
        "/mapper/grid_map_2d: Error loading parameters.",
    ]
    assert not hasattr(grid, "_map")


def test_initialize_returns_false_on_values_it_cannot_use() -> None:
    for overrides in ({"x_num": "abc"}, {"x_num": "0"}, {"y_min": "20"}, {"free_update": "1.0"}):
        grid, master = new_grid(overrides)
        assert grid.Initialize() is False, overrides
        assert master.log[-1].text == "/mapper/grid_map_2d: Error loading parameters."


# -- the map, voxel by voxel ------------------------------------------------------------------


def test_one_wall_gets_exact_log_odds_and_saturates_after_five_updates(tmp_path: Path) -> None:
    # base_link at (0.8, 0.8), the centre of voxel (13, 13); the rays end at x = 3.0 in voxel
    # (16, 13) and stay inside row jj = 13 (y within 0.8 +- 0.19)
    for scans, updates in ((1, 3), (2, 6)):
        run = run_still(tmp_path, (0.8, 0.8, 0.0), [wall_scan() for _ in range(scans)])
        grid = run.grid
        assert grid is not None
        expected = np.zeros((25, 25))
        expected[16, 13] = sequential(0.0, A, updates)
        expected[13:16, 13] = sequential(0.0, B, updates)
        assert np.array_equal(grid, expected)
    assert sequential(0.0, A, 4) < H == sequential(0.0, A, 5)
    assert grid[16, 13] == H and grid[13, 13] == L


def test_the_yaw_of_the_pose_turns_the_rays(tmp_path: Path) -> None:
    run = run_still(tmp_path, (0.8, 0.8, math.pi / 2), [wall_scan()])
    assert run.grid is not None
    expected = np.zeros((25, 25))
    expected[13, 16] = sequential(0.0, A, 3)
    expected[13, 13:16] = sequential(0.0, B, 3)
    assert np.array_equal(run.grid, expected)


def test_nan_no_return_and_out_of_range_rays_are_ignored(tmp_path: Path) -> None:
    extra = [math.nan, 0.0, math.inf, 5.0, 0.05]
    run = run_still(tmp_path, (0.8, 0.8, 0.0), [wall_scan(extra)])
    assert run.grid is not None
    assert np.count_nonzero(run.grid) == 4  # the wall's voxel and the three before it
    warnings = [r.text for r in run.log if r.level == "WARN"]
    assert warnings == [
        "/mapper/grid_map_2d: skipped 2 ranges > 3.500000 and 2 ranges < 0.120000 "
        "(no return) in a scan."
    ]


def test_a_range_equal_to_range_max_is_a_hit(tmp_path: Path) -> None:
    run = run_still(tmp_path, (0.8, 0.8, 0.0), [scan(0, [3.5], angle_increment=0.1)])
    assert run.grid is not None
    # from x = 0.8 to x = 4.3, in voxel (4.3 + 10) / 0.8 = 17.875 -> 17: 13..16 free
    assert run.grid[17, 13] == A
    assert np.array_equal(run.grid[13:17, 13], [B] * 4)
    assert np.count_nonzero(run.grid) == 5


def test_each_voxel_is_updated_once_per_ray(tmp_path: Path) -> None:
    # one ray 3 m along +x from the centre of voxel (13, 13): it spends 0.4 or 0.8 m in each
    # voxel, i.e. many walk steps, and each voxel still gets one update
    run = run_still(tmp_path, (0.8, 0.8, 0.0), [scan(0, [3.0], angle_increment=0.1)])
    assert run.grid is not None
    assert np.array_equal(run.grid[13:17, 13], [B, B, B, B])
    assert run.grid[17, 13] == A  # x = 3.8: (13.8 / 0.8) = 17.25


def test_rays_leaving_the_grid_never_wrap(tmp_path: Path) -> None:
    # from voxel (0, 0) rays go -x and -y out of the grid (the lab's int() would give index -3,
    # which numpy wraps to 22); from voxel (24, 24) rays go +x and +y out of it
    quarter = scan(0, [math.nan, math.nan, 3.0, 3.0], angle_increment=math.pi / 2)
    low = run_still(tmp_path, (-9.6, -9.6, 0.0), [quarter]).grid
    expected = np.zeros((25, 25))
    expected[0, 0] = sequential(0.0, B, 2)
    assert np.array_equal(low, expected)
    ahead = scan(0, [3.0, 3.0], angle_increment=math.pi / 2)
    high = run_still(tmp_path, (9.6, 9.6, 0.0), [ahead]).grid
    expected = np.zeros((25, 25))
    expected[24, 24] = sequential(0.0, B, 2)
    assert np.array_equal(high, expected)


def test_a_sensor_outside_the_grid_updates_only_the_voxels_inside(tmp_path: Path) -> None:
    # from x = -10.4 (outside: int() would fold it into voxel 0) 2.2 m along +x to x = -8.2
    run = run_still(tmp_path, (-10.4, 0.8, 0.0), [scan(0, [2.2], angle_increment=0.1)])
    assert run.grid is not None
    expected = np.zeros((25, 25))
    expected[0:2, 13] = B
    expected[2, 13] = A
    assert np.array_equal(run.grid, expected)


def test_same_seed_keeps_the_same_rays_as_the_labs_loop(tmp_path: Path) -> None:
    rays = 360
    ranges = [1.0 + 0.5 * math.sin(k / 7) for k in range(rays)]
    ranges[::9] = [math.nan] * len(ranges[::9])  # NaN rays draw their random number too
    scans = [scan(0, ranges)]
    sparse = run_still(tmp_path, (0.4, 0.4, 0.3), scans, overrides={"x_num": "200",
               "y_num": "200", "random_downsample": "0.3"}, seed=7).grid  # fmt: skip
    np.random.seed(7)
    kept = [k for k in range(rays) if np.random.rand() <= 0.3 and not math.isnan(ranges[k])]
    chosen = [r if k in kept else math.nan for k, r in enumerate(ranges)]
    exact = run_still(tmp_path, (0.4, 0.4, 0.3), [scan(0, chosen)],
                      overrides={"x_num": "200", "y_num": "200"}).grid  # fmt: skip
    assert 80 < len(kept) < 130
    assert np.array_equal(sparse, exact)


# -- the traversal and the ray-order updates, directly ----------------------------------------


def test_traversal_is_the_limit_of_a_fine_walk() -> None:
    grid, _ = new_grid()
    assert grid.Initialize()
    rng = np.random.default_rng(3)
    n = 300
    sx, sy = 0.37, -1.21
    angles = rng.uniform(-math.pi, math.pi, n)
    ranges = rng.uniform(0.12, 3.5, n)
    rays, cells, hits = grid.trace_rays(sx, sy, angles, ranges)
    assert len(set(zip(rays.tolist(), cells.tolist(), strict=True))) == rays.size
    step = 0.8 / 4000
    extra = 0
    for k in range(n):
        mine = set(cells[(rays == k) & ~hits].tolist())
        end = set(cells[(rays == k) & hits].tolist())
        d = np.arange(ranges[k], 0.0, -step)
        ii = ((sx + d * np.cos(angles[k]) + 10.0) / 0.8).astype(int)
        jj = ((sy + d * np.sin(angles[k]) + 10.0) / 0.8).astype(int)
        walked = set((ii * 25 + jj).tolist())
        assert end == {int(ii[0]) * 25 + int(jj[0])}
        walked -= end
        assert walked <= mine, k
        extra += len(mine - walked)
    # a walk misses only voxels a ray clips at a corner for less than its step: with a step of
    # 1/4000 voxel, none of these rays
    assert extra == 0


@pytest.mark.parametrize(
    ("count", "n_rays", "n_voxels"),
    [(30, 20, 10), (900, 60, 40), (6000, 360, 600)],  # in Python only, mixed, mostly rounds
)
def test_ray_order_updates_equal_the_sequential_loop_bit_for_bit(
    count: int, n_rays: int, n_voxels: int
) -> None:
    grid, _ = new_grid()
    assert grid.Initialize()
    rng = np.random.default_rng(11)
    flat = grid._map.reshape(-1)
    for _ in range(20):
        flat[:] = rng.choice([L, H, 0.0, 1.3, -2.9], flat.size)
        pairs = {(int(r), int(c)) for r, c in rng.integers(0, [n_rays, n_voxels], size=(count, 2))}
        rays = np.array([r for r, _ in sorted(pairs)])
        cells = np.array([c for _, c in sorted(pairs)])
        hits = rng.random(rays.size) < 0.4
        expected = flat.copy()
        for c, h in zip(cells.tolist(), hits.tolist(), strict=True):  # ray after ray
            if h:
                expected[c] = min(grid._occupied_threshold, expected[c] + grid._occupied_update)
            else:
                expected[c] = max(grid._free_threshold, expected[c] + grid._free_update)
        order = rng.permutation(rays.size)  # the order given must not matter, only the rays'
        grid.apply_updates(rays[order], cells[order], hits[order])
        assert np.array_equal(flat, expected)


def test_clamping_order_matters_and_follows_the_rays() -> None:
    grid, _ = new_grid()
    assert grid.Initialize()
    grid._map[0, 0] = 3.0
    grid.apply_updates(np.array([0, 1]), np.array([0, 0]), np.array([True, False]))
    assert grid._map[0, 0] == H + B  # capped first, then freed
    grid._map[0, 0] = 3.0
    grid.apply_updates(np.array([0, 1]), np.array([0, 0]), np.array([False, True]))
    assert grid._map[0, 0] == 3.0 + B + A


# -- the cube list ----------------------------------------------------------------------------


def test_visualize_publishes_the_labs_cube_list() -> None:
    grid, master = new_grid({"x_num": "6", "y_num": "4"})
    assert grid.Initialize()
    grid._map[:] = np.random.default_rng(5).uniform(L, H, grid._map.shape)
    grid.Visualize()
    grid._map[2, 3] = H
    grid.Visualize()
    # the lab's given Visualize, run on the same object, publishes the same cubes
    load_module(TEMPLATE).OccupancyGrid2d.Visualize(grid)
    first, second, lab = (p.msg for p in master.published)
    assert {p.topic for p in master.published} == {"/vis/map"}
    assert (second.type, second.ns, second.id, second.header.frame_id) == (6, "map", 0, "odom")
    assert (second.scale.x, second.scale.y, second.scale.z) == (20 / 6, 5.0, 0.01)
    for ours in (second,):
        assert [(p.x, p.y, p.z) for p in ours.points] == [(p.x, p.y, p.z) for p in lab.points]
        colours = np.array([(c.r, c.g, c.b, c.a) for c in ours.colors])
        lab_colours = np.array([(c.r, c.g, c.b, c.a) for c in lab.colors])
        assert np.allclose(colours, lab_colours, rtol=0, atol=1e-15)
    assert second.points[0].x == -10.0 + 10 / 6 and second.points[1].y == -10.0 + 7.5
    changed = [k for k, (a, b) in enumerate(zip(first.colors, second.colors, strict=True))
               if (a.r, a.b) != (b.r, b.b)]  # fmt: skip
    assert changed == [2 * 4 + 3]


def test_map_starts_unknown_and_the_bag_time_stamps_the_marker(tmp_path: Path) -> None:
    run = run_still(tmp_path, (0.8, 0.8, 0.0), [wall_scan()])
    assert run.marker is not None
    assert run.marker.stamp == SEC + SEC // 5
    assert len(run.marker.points) == 625
    assert run.scans == 1
