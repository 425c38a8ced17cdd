"""The teaching notebooks: each runs from a clean kernel, and the numbers it reports are the ones
the kit's API gives when computed here another way (independently of the notebook's code).

A notebook reports its findings as `RESULT name=<json>` lines printed by its cell tagged
"results"; every cell tagged "figure" must draw exactly one picture.
"""

from __future__ import annotations

import functools
import json
import math
import shutil
import tempfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient

from occugrid import bags, paths
from occugrid.assignments.berkeley import run_berkeley
from occugrid.assignments.kth import read_pairs, run_kth
from occugrid.cli import main as cli_main
from occugrid.grid import KTH_CELLS, KTH_GEOMETRY, KTH_RADIUS, get_yaw, raytrace, raytrace_many
from occugrid.render import load_kth_map
from occugrid.sim.worlds import kth_stage

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
ALL_NOTEBOOKS = sorted(NOTEBOOKS.glob("*.ipynb"))
KTH_NOTEBOOK = NOTEBOOKS / "02_raytracing_updates_cspace.ipynb"
CELL_TIMEOUT_S = 600  # a cell that replays a bag may take minutes with both cores busy
UNK, FREE, CSP, OCC = KTH_CELLS
RES = KTH_GEOMETRY["resolution"]
X0, Y0 = KTH_GEOMETRY["map_origin_x"], KTH_GEOMETRY["map_origin_y"]
W, H = KTH_GEOMETRY["width"], KTH_GEOMETRY["height"]


@functools.cache
def executed(path: Path) -> nbformat.NotebookNode:
    """The notebook run top to bottom in a fresh python3 kernel (this interpreter), cwd
    notebooks/."""
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        timeout=CELL_TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    client.execute()
    return nb


def tagged(nb: nbformat.NotebookNode, tag: str) -> list[Any]:
    return [c for c in nb.cells if tag in c.get("metadata", {}).get("tags", [])]


@functools.cache
def results(path: Path) -> dict[str, Any]:
    """The RESULT lines the notebook's "results" cell printed, values decoded from JSON."""
    found = {}
    for cell in tagged(executed(path), "results"):
        for output in cell.outputs:
            if output.output_type != "stream":
                continue
            for line in output.text.splitlines():
                if line.startswith("RESULT "):
                    name, value = line[len("RESULT ") :].split("=", 1)
                    found[name] = json.loads(value)
    return found


@pytest.mark.parametrize("path", ALL_NOTEBOOKS, ids=lambda p: p.name)
def test_committed_notebook_is_valid_v4_without_outputs(path: Path) -> None:
    nb = nbformat.read(path, as_version=nbformat.NO_CONVERT)
    nbformat.validate(nb)
    assert nb.nbformat == 4
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code
    assert [c.outputs for c in code] == [[]] * len(code)
    assert [c.execution_count for c in code] == [None] * len(code)


@pytest.mark.parametrize("path", ALL_NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_from_clean_kernel_and_reports_results(path: Path) -> None:
    nb = executed(path)
    assert len(tagged(nb, "results")) == 1
    assert results(path)
    figures = tagged(nb, "figure")
    assert figures
    for cell in figures:
        images = [o for o in cell.outputs if "image/png" in o.get("data", {})]
        assert len(images) == 1, cell.get("id")


# --- 01: the log-odds math of the Berkeley lab, recomputed here in plain Python --------------

LOG_ODDS_NOTEBOOK = NOTEBOOKS / "01_log_odds.ipynb"
# The handout's table as printed (facts/berkeley-lab6.md).
HANDOUT_ODDS = [0.111, 0.250, 0.428, 0.667, 1.000, 1.500, 2.333, 4.000, 9.000]
HANDOUT_LOG_ODDS = [-2.197, -1.386, -0.847, -0.405, 0.0, 0.405, 0.847, 1.386, 2.197]


def logit(p: float) -> float:
    return math.log(p / (1 - p))


def hits_until(up: float, ceiling: float) -> int:
    lo, n = 0.0, 0
    while lo < ceiling:
        lo, n = min(ceiling, lo + up), n + 1
    return n


@functools.cache
def log_odds_results() -> dict[str, Any]:
    return results(LOG_ODDS_NOTEBOOK)


def test_log_odds_table_is_computed_and_matches_the_handout() -> None:
    found = log_odds_results()
    p = [k / 10 for k in range(1, 10)]
    assert found["table_p"] == p
    assert found["table_odds"] == [round(q / (1 - q), 6) for q in p]
    assert found["table_log_odds"] == pytest.approx([logit(q) for q in p], abs=1e-6)
    assert max(abs(a - b) for a, b in zip(found["table_odds"], HANDOUT_ODDS, strict=True)) < 1e-3
    assert (
        max(abs(a - b) for a, b in zip(found["table_log_odds"], HANDOUT_LOG_ODDS, strict=True))
        < 1e-3
    )
    assert found["table_matches_handout"] is True
    assert found["table_not_rounded"] == [["odds", 0.3]]  # 3/7 = 0.42857 printed as 0.428
    assert found["log_odds_symmetric"] is True


def test_update_constants_come_from_the_launch_defaults() -> None:
    found = log_odds_results()
    assert found["occupied_update"] == pytest.approx(logit(0.7), rel=1e-12)
    assert found["free_update"] == pytest.approx(logit(0.3), rel=1e-12)
    assert found["occupied_threshold"] == pytest.approx(logit(0.97), rel=1e-12)
    assert found["free_threshold"] == pytest.approx(logit(0.03), rel=1e-12)
    assert [round(found[k], 3) for k in ("occupied_update", "occupied_threshold")] == [0.847, 3.476]
    assert [round(found[k], 3) for k in ("free_update", "free_threshold")] == [-0.847, -3.476]
    assert abs(found["updates_sum"]) < 1e-15


def test_saturation_counts_with_the_defaults() -> None:
    found = log_odds_results()
    up, down, ceiling, floor = logit(0.7), logit(0.3), logit(0.97), logit(0.03)
    assert found["hits_to_saturate"] == hits_until(up, ceiling) == 5
    lo, flip, free = ceiling, 0, 0
    while lo > floor:
        lo, free = max(floor, lo + down), free + 1
        if lo < 0 and not flip:
            flip = free
    assert found["misses_to_flip_back"] == flip == 5
    assert found["misses_to_free_threshold"] == free == 9
    # Unclamped, 20 hits take ceil((20 up - floor) / |down|) misses to reach the free threshold.
    assert found["unclamped_misses_after_20_hits"] == math.ceil((20 * up - floor) / -down) == 25
    # Float64: 1 / (1 + exp(-l)) is exactly 1.0 once exp(-l) < 2**-53, l > 36.7: 44 hits of 0.847.
    assert found["hits_to_probability_exactly_one"] == math.ceil(53 * math.log(2) / up) == 44


def test_one_ray_updated_scan_by_scan() -> None:
    up, down, ceiling, floor = logit(0.7), logit(0.3), logit(0.97), logit(0.03)
    lo = [0.0] * 10
    person = [0.5]
    for end in [3, 3, 3, 7, 7, None, 7, 7, 7, 7]:
        if end is not None:
            lo[:end] = [max(floor, v + down) for v in lo[:end]]
            lo[end] = min(ceiling, lo[end] + up)
        person.append(round(1 / (1 + math.exp(-lo[3])), 4))
    found = log_odds_results()
    assert found["ray_final_p"] == [round(1 / (1 + math.exp(-v)), 4) for v in lo]
    assert found["ray_final_p"] == [0.03, 0.03, 0.03, 0.073, 0.03, 0.03, 0.03, 0.97, 0.5, 0.5]
    assert found["ray_person_voxel_p"] == person


def test_parameter_effects_on_saturation() -> None:
    found = log_odds_results()
    expected = {
        f"{up}/{thr}": hits_until(logit(up), logit(thr))
        for up in (0.6, 0.7, 0.8, 0.9)
        for thr in (0.9, 0.97, 0.99)
    }
    assert found["hits_to_saturate_by_update_threshold"] == expected
    assert found["expected_scans_to_saturate_downsampled"] == 5 / 0.1
    # 4000 negative-binomial draws: standard error 0.34 scans.
    assert abs(found["simulated_mean_scans_to_saturate_downsampled"] - 50) < 2


# --- 01 on the lab's node and bags: the runner run here on the original bags ---------------

BERKELEY_LAUNCH = paths.template_solution("berkeley") / "launch" / "demo.launch"
# Runs of the notebook recomputed here (each takes a second or two).
RECOMPUTED_LAB_RUNS = ["drift 200", "x_num 200", "random_downsample 0.02", "trust misses 0.6/0.1"]


def np_logit(p: float) -> float:
    # The lab's ProbabilityToLogOdds, float for float: what a map's clamped values equal.
    return float(np.log(p / (1.0 - p)))


@functools.cache
def lab_grid(bag: str, overrides: tuple[tuple[str, str], ...]) -> np.ndarray:
    """The reference's map of a kit bag (the whole bag, not the notebook's cut)."""
    run = run_berkeley(
        paths.bags_dir("berkeley") / bag,
        paths.reference_solution("berkeley"),
        overrides=dict(overrides),
    )
    assert run.scans == 517
    return run.grid


def lab_run_grid(label: str) -> np.ndarray:
    found = log_odds_results()["lab_runs"][label]
    assert found["solution"] == "reference"
    return lab_grid(found["bag"], tuple(sorted(found["overrides"].items())))


def test_launch_constants_are_read_from_demo_launch() -> None:
    root = ElementTree.parse(BERKELEY_LAUNCH).getroot()
    defaults = {arg.get("name"): arg.get("default") for arg in root.iter("arg")}
    found = log_odds_results()
    assert len(defaults) == 15
    assert found["launch_args"] == defaults
    assert found["launch_node"] == "/" + root.find("node").get("name") == "/mapper"
    assert found["launch_update_probabilities"] == {
        "occupied": float(defaults["occupied_update"]),
        "occupied_threshold": float(defaults["occupied_threshold"]),
        "free": float(defaults["free_update"]),
        "free_threshold": float(defaults["free_threshold"]),
    }
    assert found["launch_update_probabilities"] == {
        "occupied": 0.7, "occupied_threshold": 0.97, "free": 0.3, "free_threshold": 0.03
    }  # fmt: skip
    assert found["occupied_update"] == np_logit(float(defaults["occupied_update"]))
    assert found["free_threshold"] == np_logit(float(defaults["free_threshold"]))


def test_lab_node_updates_the_one_ray_example_scan_by_scan() -> None:
    up, down, ceiling, floor = logit(0.7), logit(0.3), logit(0.97), logit(0.03)
    lo = [0.0] * 10
    expected = []
    for end in [3, 3, 3, 7, 7, None, 7, 7, 7, 7]:
        if end is not None:
            lo[:end] = [max(floor, v + down) for v in lo[:end]]
            lo[end] = min(ceiling, lo[end] + up)
        expected.append([round(1 / (1 + math.exp(-v)), 4) for v in lo])
    found = log_odds_results()
    assert found["node_ray_scans"] == 10
    assert found["node_ray_p"] == expected
    assert found["node_ray_p"][-1] == found["ray_final_p"]
    assert found["node_ray_exact"] is True
    assert found["node_other_voxels_changed"] == 0


@pytest.mark.parametrize("label", RECOMPUTED_LAB_RUNS)
def test_lab_run_counts_are_the_runners_on_the_kit_bag(label: str) -> None:
    found = log_odds_results()["lab_runs"][label]
    grid = lab_run_grid(label)
    threshold = np_logit(float(found["overrides"].get("occupied_threshold", "0.97")))
    assert found["occupied"] == int(np.count_nonzero(grid > 0))
    assert found["free"] == int(np.count_nonzero(grid < 0))
    assert found["saturated"] == int(np.count_nonzero(grid == threshold))
    assert found["saturated"] > 0


def test_parameter_effects_on_the_lab_bag() -> None:
    found = log_odds_results()
    runs = found["lab_runs"]
    assert found["voxel_size_m"] == {"25": 0.8, "50": 0.4, "100": 0.2, "200": 0.1}
    by_size = [runs[f"x_num {n}"]["occupied"] for n in (25, 50, 100, 200)]
    assert by_size == sorted(set(by_size))  # finer voxels, more of them on the walls
    defaults = runs["x_num 100"]
    assert defaults["overrides"] == {"x_num": "100", "y_num": "100", "random_downsample": "1.0"}
    trust_hits, trust_misses = runs["trust hits 0.9/0.4"], runs["trust misses 0.6/0.1"]
    assert trust_misses["occupied"] < defaults["occupied"] < trust_hits["occupied"]
    for counts in (found["downsample_saturated_at_20s"], found["downsample_saturated_final"]):
        assert counts["0.02"] < counts["0.1"] < counts["1.0"]
    assert found["downsample_saturated_final"] == {
        str(f): runs[label]["saturated"]
        for f, label in ((0.02, "random_downsample 0.02"), (0.1, "random_downsample 0.1"),
                         (1.0, "x_num 100"))
    }  # fmt: skip


def pose_tracks(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """(x, y, yaw) of /odom and /ground_truth at the stamps both have."""
    tracks: dict[str, dict[int, tuple[float, float, float]]] = {"/odom": {}, "/ground_truth": {}}
    for message in bags.read_messages(bag, list(tracks)):
        pose = message.msg.pose.pose
        stamp = message.msg.header.stamp.to_nsec()
        tracks[message.topic][stamp] = (pose.position.x, pose.position.y, get_yaw(pose.orientation))
    shared = sorted(set(tracks["/odom"]) & set(tracks["/ground_truth"]))
    assert len(shared) == len(tracks["/ground_truth"]) == 1034
    odom = np.array([tracks["/odom"][s] for s in shared])
    truth = np.array([tracks["/ground_truth"][s] for s in shared])
    return odom, truth


def test_odometry_drift_measured_on_the_bags() -> None:
    found = log_odds_results()["odometry_errors"]
    for bag in ("lab_room.bag", "lab_room_nodrift.bag"):
        odom, truth = pose_tracks(paths.bags_dir("berkeley") / bag)
        off = [math.dist(a[:2], b[:2]) for a, b in zip(odom, truth, strict=True)]
        turn = [
            abs(math.degrees(math.remainder(a[2] - b[2], math.tau)))
            for a, b in zip(odom, truth, strict=True)
        ]
        assert found[bag] == pytest.approx(
            {"max_m": max(off), "final_m": off[-1], "max_deg": max(turn), "final_deg": turn[-1]},
            abs=6e-4,
        )
    # The bag's README: at worst 0.22 m and 4.8 degrees off, 0.14 m and 0.7 degrees at the end.
    drift = found["lab_room.bag"]
    assert [round(drift["max_m"], 2), round(drift["final_m"], 2)] == [0.22, 0.14]
    assert [round(drift["max_deg"], 1), round(drift["final_deg"], 1)] == [4.8, 0.7]
    assert found["lab_room_nodrift.bag"] == dict.fromkeys(drift, 0.0)


def test_drift_moves_walls_between_the_fine_maps() -> None:
    found = log_odds_results()
    drift, perfect = lab_run_grid("drift 200") > 0, lab_run_grid("x_num 200") > 0
    assert found["drift_only_occupied"] == int(np.count_nonzero(drift & ~perfect))
    assert found["nodrift_only_occupied"] == int(np.count_nonzero(perfect & ~drift))
    assert found["drift_only_occupied"] > 300


def test_latest_transform_lags_the_scan_and_smears_the_map() -> None:
    tf_stamps: list[int] = []
    tf_yaws: list[float] = []
    scans: list[tuple[int, int]] = []  # (scan stamp, index of the last /tf before it)
    bag = paths.bags_dir("berkeley") / "lab_room_nodrift.bag"
    for message in bags.read_messages(bag, ["/tf", "/scan"]):
        if message.topic == "/tf":
            (t,) = message.msg.transforms
            tf_stamps.append(t.header.stamp.to_nsec())
            tf_yaws.append(get_yaw(t.transform.rotation))
        else:
            scans.append((message.msg.header.stamp.to_nsec(), len(tf_stamps) - 1))
    yaws = np.unwrap(tf_yaws)
    lags = [(tf_stamps[k] - s) / 1e9 for s, k in scans]
    turned = [math.degrees(abs(yaws[k] - float(np.interp(s, tf_stamps, yaws)))) for s, k in scans]
    found = log_odds_results()
    assert len(scans) == 517
    assert found["latest_tf_median_lag_s"] == pytest.approx(float(np.median(lags)), abs=6e-5)
    assert found["latest_tf_max_yaw_lag_deg"] == pytest.approx(max(turned), abs=6e-4)
    # The README: about 0.11 s after the scan (less the odometry's 1/30 s), 4-6 degrees.
    assert 0.07 < found["latest_tf_median_lag_s"] < 0.12
    assert 4 < found["latest_tf_max_yaw_lag_deg"] < 7
    runs = found["lab_runs"]
    stamped = runs["x_num 200, TF at the scan's stamp"]
    assert stamped["solution"] == "occupancy_grid_2d.py"
    assert stamped["overrides"] == runs["x_num 200"]["overrides"]
    assert stamped["occupied"] < runs["x_num 200"]["occupied"]
    assert found["latest_only_occupied"] > 2 * found["stamped_only_occupied"]


# --- 02: the DD2410 mechanics, checked against an independent replay of the same stage ------


class StageReplay:
    """The stage replayed here with the course's conventions written out per beam (float64 in
    the course's order, math.cos/sin), with `int` or `round` for world -> cell."""

    def __init__(self, stage: int, bag: Path | None = None) -> None:
        self.stage = stage
        self.bag = bag or paths.bags_dir("kth") / f"stage_{stage}.bag"
        self.pairs, _ = read_pairs(self.bag)

    def cells(self, scan: Any, odom: Any, to_cell: Any) -> tuple[tuple[int, int], np.ndarray]:
        pose = odom.pose.pose
        yaw = get_yaw(pose.orientation)
        px, py = pose.position.x, pose.position.y
        ends = []
        for i, r in enumerate(scan.ranges):
            if scan.range_min < r < scan.range_max:
                angle = scan.angle_min + i * scan.angle_increment + yaw
                ends.append(
                    (
                        to_cell((r * math.cos(angle) + px - X0) / RES),
                        to_cell((r * math.sin(angle) + py - Y0) / RES),
                    )
                )
        robot = (to_cell((px - X0) / RES), to_cell((py - Y0) / RES))
        return robot, np.array(ends, dtype=np.int64).reshape(-1, 2)

    @staticmethod
    def write(grid: np.ndarray, xs: np.ndarray, ys: np.ndarray, value: int) -> None:
        inside = (xs >= 0) & (xs < W) & (ys >= 0) & (ys < H)
        grid[ys[inside], xs[inside]] = value

    def run(self, to_cell: Any, free: bool, stop: int | None = None) -> np.ndarray:
        """The map (row = y) after `stop` scans: free space first for the scan, then endpoints."""
        grid = np.full((H, W), UNK, dtype=np.int8)
        for scan, odom in self.pairs[:stop]:
            robot, ends = self.cells(scan, odom, to_cell)
            if free:
                rays = raytrace_many(robot, ends)
                self.write(grid, rays.x, rays.y, FREE)
            self.write(grid, ends[:, 0], ends[:, 1], OCC)
        return grid

    def interleaved(self) -> tuple[np.ndarray, list[int]]:
        """The map written beam by beam with the course's scalar raytrace (each beam's free ray,
        then its endpoint), and per scan how many endpoints that order loses on an empty map."""
        grid = np.full((H, W), UNK, dtype=np.int8)
        lost = []
        for scan, odom in self.pairs:
            robot, ends = self.cells(scan, odom, int)
            last = {}  # cell -> (beam index, value) of its last write in this scan
            for beam, end in enumerate(map(tuple, ends.tolist())):
                for cell in raytrace(robot, end):
                    last[cell] = (beam, FREE)
                last[end] = (beam, OCC)
            for (x, y), (_, value) in last.items():
                if 0 <= x < W and 0 <= y < H:
                    grid[y, x] = value
            endpoints = {e for e in map(tuple, ends.tolist()) if 0 <= e[0] < W and 0 <= e[1] < H}
            lost.append(sum(1 for e in endpoints if last[e][1] != OCC))
        return grid, lost


@functools.cache
def kth_results() -> dict[str, Any]:
    return results(KTH_NOTEBOOK)


@functools.cache
def stage() -> StageReplay:
    return StageReplay(kth_results()["stage"])


@functools.cache
def correct_map(name: str) -> np.ndarray:
    return load_kth_map(paths.correct_maps_dir("kth") / f"stage_{stage().stage}" / f"{name}.png")


def test_independent_replay_reproduces_the_correct_maps() -> None:
    # What makes the comparisons below meaningful: written out here, the course's rules give
    # the committed correct maps exactly.
    assert np.array_equal(stage().run(int, free=True), correct_map("c_map"))
    assert np.array_equal(stage().run(int, free=False), correct_map("e_map"))


def test_round_vs_int_pixel_difference_on_the_stage() -> None:
    expected_c = int(np.count_nonzero(stage().run(round, free=True) != correct_map("c_map")))
    expected_e = int(np.count_nonzero(stage().run(round, free=False) != correct_map("e_map")))
    assert 1000 < expected_c < 2000  # "round moves ~1000-2000 pixels" on the course's maps
    assert kth_results()["round_vs_int_c_pixels"] == expected_c
    assert kth_results()["round_vs_int_e_pixels"] == expected_e


def test_round_moves_half_the_points_and_centres_them_half_a_cell_off() -> None:
    found = kth_results()
    assert found["robot_cell_int"] == [150, 150]
    assert found["robot_cell_round"] == [150, 150]
    assert found["ahead_moved_fraction"] == 0.5
    assert found["centre_offset_int"] == 0.0
    assert found["centre_offset_round"] == 0.5


def test_raytrace_examples_walk_the_course_cells() -> None:
    found = kth_results()
    # (1, 1) -> (8, 5): dx 7, dy 4, no corner on the line; start included, end excluded.
    assert found["raytrace_example"] == [
        [1, 1], [2, 1], [2, 2], [3, 2], [4, 2], [4, 3], [5, 3], [5, 4], [6, 4], [7, 4], [7, 5]
    ]  # fmt: skip
    # (1, 1) -> (7, 3): ties at the corners (3, 2) and (6, 3) add (3, 1) and (6, 2) along x.
    assert found["raytrace_tie"] == [
        [1, 1], [2, 1], [3, 1], [2, 2], [3, 2], [4, 2], [5, 2], [6, 2], [5, 3], [6, 3]
    ]  # fmt: skip
    assert found["example_walk_is_line_minus_end"] is True
    assert found["tie_corner_cells"] == [[2, 2], [3, 1], [5, 3], [6, 2]]
    assert found["tie_line_cells_missed"] == []
    assert found["raytrace_many_agrees"] is True


def test_interleaving_free_and_occupied_differs_as_computed_beam_by_beam() -> None:
    grid, lost = stage().interleaved()
    c_map = correct_map("c_map")
    names = {UNK: "unknown", FREE: "free", OCC: "occupied"}
    expected = {
        f"{names[a]}->{names[b]}": int(np.count_nonzero((c_map == a) & (grid == b)))
        for a in names
        for b in names
        if a != b
    }
    found = kth_results()
    assert found["order_changes"] == expected
    assert found["order_pixels"] == int(np.count_nonzero(grid != c_map))
    assert found["order_scans_losing_endpoints"] == sum(1 for n in lost if n)
    worst = int(np.argmax(lost))
    assert found["order_worst_scan"] == [worst, lost[worst]]


def test_trail_counts_match_the_correct_maps() -> None:
    world = kth_stage(stage().stage)
    cx, cy = np.meshgrid(X0 + (np.arange(W) + 0.5) * RES, Y0 + (np.arange(H) + 0.5) * RES)
    far = world.distance(np.column_stack([cx.ravel(), cy.ravel()])).reshape(H, W) > 0.10
    found = kth_results()
    assert found["trail_cells_e"] == int(np.count_nonzero((correct_map("e_map") == OCC) & far))
    assert found["trail_cells_c"] == int(np.count_nonzero((correct_map("c_map") == OCC) & far))
    assert found["trail_cells_c"] < found["trail_peak_c"] < found["trail_cells_e"]


def test_update_rectangle_is_the_runners_and_covers_the_scans_changes() -> None:
    found = kth_results()
    k = found["update_scan"]
    update = run_kth(stage().bag, paths.reference_solution("kth")).updates[k]
    assert found["update_rect"] == [update.x, update.y, update.width, update.height]
    before = stage().run(int, free=True, stop=k)
    after = stage().run(int, free=True, stop=k + 1)
    assert found["update_changed_cells"] == int(np.count_nonzero(before != after))
    assert found["update_changed_outside"] == 0
    assert found["update_data_is_map"] is True
    assert found["update_matches_run_kth"] is True


def test_inflation_disc_and_stage_c_space() -> None:
    r = KTH_RADIUS
    offsets = [(dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1)]
    found = kth_results()
    assert found["disc_c_space"] == sum(1 for dx, dy in offsets if 0 < dx * dx + dy * dy <= r * r)
    assert found["disc_c_space"] == 80
    assert found["disc_rim"] == sum(1 for dx, dy in offsets if dx * dx + dy * dy == r * r) == 12
    inflated = correct_map("c_inflated_map")
    assert found["stage_c_space"] == int(np.count_nonzero(inflated == CSP))
    assert found["stage_occupied"] == int(np.count_nonzero(inflated == OCC))


# --- 03: the grading walkthrough, its numbers recomputed on the same short bag --------------

GRADING_NOTEBOOK = NOTEBOOKS / "03_grading_walkthrough.ipynb"
KNOWN_KTH = Path(__file__).resolve().parent / "submissions" / "kth"
SHORT = "stage_4_short"
HIDDEN = "hidden_1"


@functools.cache
def grading_results() -> dict[str, Any]:
    return results(GRADING_NOTEBOOK)


@functools.cache
def short_stage() -> tuple[StageReplay, dict[str, Any]]:
    """The notebook's short bag made again (the simulator writes the same bag for the same
    command), the course's rules replayed on it, and run_kth's runs of the reference and of the
    two buggy submissions, in this process."""
    folder = Path(tempfile.mkdtemp(prefix="occugrid-test-nb03-"))
    try:
        bag = folder / f"{SHORT}.bag"
        args = ["sim", "kth", "--stage", "4", "--duration", "3", "--out", str(bag)]
        assert cli_main(args) == 0
        replay = StageReplay(4, bag)
        solutions = {
            "reference": paths.reference_solution("kth"),
            "round": KNOWN_KTH / "round_instead_of_int.py",
            "interleaved": KNOWN_KTH / "interleaved.py",
        }
        runs = {name: run_kth(bag, path) for name, path in solutions.items()}
    finally:
        shutil.rmtree(folder)
    return replay, runs


def test_walkthrough_grades_are_the_known_ones() -> None:
    found = grading_results()
    assert found["round_grade"] == "F"
    assert found["round_bag_grades"] == {SHORT: "F"}
    assert found["class_grades"] == {"correct": "C", "interleaved": "E"}
    assert found["class_bag_grades"]["correct"] == {SHORT: "C", HIDDEN: "C"}
    assert found["class_bag_grades"]["interleaved"][SHORT] == "E"
    # Every endpoint is written (E at least); whether a random world shows its order is luck.
    assert found["class_bag_grades"]["interleaved"][HIDDEN] in ("E", "C")
    assert [row["student"] for row in found["gradebook"]] == ["correct", "interleaved"]
    for row in found["gradebook"]:
        student = row["student"]
        assert row["grade"] == found["class_grades"][student]
        assert float(row["score"]) == found["class_scores"][student]
        assert {b: row[b] for b in (SHORT, HIDDEN)} == found["class_bag_grades"][student]
    assert found["class_scores"]["correct"] == 8.0
    assert found["round_score"] == 1.0
    assert found["round_statuses"] == {
        f"{SHORT}: occupied cells (E)": "failed",
        f"{SHORT}: map with free space (C)": "failed",
        f"{SHORT}: map updates (C)": "passed",  # round's updates agree with its own map
        f"{SHORT}: inflated map (C)": "failed",
    }


def test_walkthrough_hints_and_reports() -> None:
    found = grading_results()
    assert found["round_hint_given"] is True
    assert found["round_hint_names_round"] is True
    assert found["interleaved_hint_given"] is True
    assert found["correct_report_says_grade_c"] is True
    assert found["round_report_images"] == 9  # yours, correct, difference; three maps


def test_hidden_stage_tests_wait_for_publication() -> None:
    found = grading_results()
    assert found["hidden_files"] == [
        f"correct_maps/{HIDDEN}/c_inflated_map.png",
        f"correct_maps/{HIDDEN}/c_map.png",
        f"correct_maps/{HIDDEN}/e_map.png",
        f"correct_maps/{HIDDEN}/replay.npz",  # the correct map scan by scan, for viewers
        f"{HIDDEN}.bag",
    ]
    assert found["round_visibility"] == {SHORT: ["visible"]}
    for student in ("correct", "interleaved"):
        assert found["class_visibility"][student] == {
            SHORT: ["visible"],
            HIDDEN: ["after_published"],
        }
    assert found["class_summaries_hide_the_hidden_bag"] == {"correct": True, "interleaved": True}


def test_round_diff_images_mark_the_cells_that_differ() -> None:
    replay, runs = short_stage()
    found = grading_results()
    reference, buggy = runs["reference"], runs["round"]
    inside = {(x, y) for x in range(W) for y in range(H)}

    def occupied_ever(to_cell: Any) -> set[tuple[int, int]]:
        cells: set[tuple[int, int]] = set()
        for scan, odom in replay.pairs:
            _, ends = replay.cells(scan, odom, to_cell)
            cells.update(map(tuple, ends.tolist()))
        return cells & inside

    expected = {
        "occupied": len(occupied_ever(round) ^ occupied_ever(int)),
        "final": int(np.count_nonzero(buggy.grid != reference.grid)),
        "inflated": int(np.count_nonzero(buggy.inflated != reference.inflated)),
    }
    assert np.array_equal(reference.grid, replay.run(int, free=True))
    assert found["round_cells_in_results"] == expected
    assert found["round_cells_in_diff_images"] == expected
    assert expected["final"] > 1000


def test_interleaved_differs_in_the_cells_the_image_shows() -> None:
    _, runs = short_stage()
    found = grading_results()
    reference, buggy = runs["reference"], runs["interleaved"]
    differing = np.argwhere(buggy.grid != reference.grid)  # rows (y, x)
    expected = {
        "occupied": 0,
        "final": len(differing),
        "inflated": int(np.count_nonzero(buggy.inflated != reference.inflated)),
    }
    assert found["interleaved_cells_in_results"] == expected
    assert found["interleaved_cells_in_diff_images"] == expected
    assert found["interleaved_differing_cells"] == sorted([int(x), int(y)] for y, x in differing)
    assert 0 < expected["final"] < 10
