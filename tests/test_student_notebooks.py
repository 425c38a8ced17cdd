"""The students' notebooks: each runs the student's own solution (the template by default, another
file through OCCUGRID_SOLUTION) without the reference solution, and the numbers it reports are
the ones the kit gives when computed here independently.

Each notebook is executed twice, with the template and with a known correct submission of
tests/submissions/; the Berkeley one twice more in the lab's ROS 2 form: in a kit that holds only
the ROS 2 form (as its student bundle does, where the ROS 2 template is the default) and with a
correct ROS 2 package. The six runs go two at a time (the correct kth submission's replay alone
takes about half a minute). A notebook reports its findings as `RESULT name=<json>` lines printed by
its cell tagged "results", as the other notebooks do (tests/test_notebooks.py).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient

from grader.release import LABS, lab_secrets, notebook_needs_reference, reference_leaks
from occugrid import paths
from occugrid.assignments.berkeley import run_berkeley
from occugrid.assignments.berkeley_ros2 import run_berkeley_ros2
from occugrid.assignments.kth import read_pairs
from occugrid.grid import KTH_CELLS, raytrace
from occugrid.render import load_kth_map
from occugrid.ros.launch import load_launch
from occugrid.ros.launch_ros2 import load_launch_ros2

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
KTH_NOTEBOOK = NOTEBOOKS / "kth_student.ipynb"
BERKELEY_NOTEBOOK = NOTEBOOKS / "berkeley_student.ipynb"
STUDENT_NOTEBOOKS = [KTH_NOTEBOOK, BERKELEY_NOTEBOOK]
SUBMISSIONS = ROOT / "tests" / "submissions"
# a correct mapping.py: the reference runs in 0.2 s where percell_c.py takes 21 s (the notebook
# itself never names the reference; a student runs their own file)
KTH_CORRECT = ROOT / "reference_solution" / "kth" / "mapping.py"
BERKELEY_CORRECT = SUBMISSIONS / "berkeley" / "perray_walk.py"
ROS2_CORRECT = SUBMISSIONS / "berkeley_ros2" / "perray_walk"  # lab6/ holding src/mapping
# Started in this order, two at a time: the slow one first.
RUNS = {
    "kth correct": (KTH_NOTEBOOK, KTH_CORRECT),
    "kth template": (KTH_NOTEBOOK, None),
    "berkeley template": (BERKELEY_NOTEBOOK, None),
    "berkeley correct": (BERKELEY_NOTEBOOK, BERKELEY_CORRECT),
    "berkeley ros2 correct": (BERKELEY_NOTEBOOK, ROS2_CORRECT),
    "berkeley ros2 template": (BERKELEY_NOTEBOOK, None),  # in a kit of the ROS 2 form only
}
# What the ROS 2 form's student bundle holds of the kit's data folders.
ROS2_KIT = ("student_template/berkeley_ros2", "bags/berkeley_ros2", "correct_maps/berkeley_ros2")
CELL_TIMEOUT_S = 600  # a cell that replays a bag may take minutes with both cores busy
UNK, FREE, CSP, OCC = KTH_CELLS
KTH_MAPS = paths.correct_maps_dir("kth") / "stage_1"
BERKELEY_BAG = paths.bags_dir("berkeley") / "lab_room_nodrift.bag"
BERKELEY_MAP = paths.correct_maps_dir("berkeley") / "lab_room_nodrift" / "map.npy"
ROS2_BAG = paths.bags_dir("berkeley_ros2") / "lab_room_nodrift"
ROS2_MAP = paths.correct_maps_dir("berkeley_ros2") / "lab_room_nodrift" / "map.npy"

pytestmark = pytest.mark.slow  # the notebooks replay whole bags


async def _execute(
    path: Path, solution: Path | None, kit: Path | None, slots: asyncio.Semaphore
) -> Any:
    async with slots:
        nb = nbformat.read(path, as_version=4)
        env = dict(os.environ)
        env.pop("OCCUGRID_SOLUTION", None)
        env.pop("OCCUGRID_ROOT", None)
        if solution is not None:
            env["OCCUGRID_SOLUTION"] = str(solution)
        if kit is not None:
            env["OCCUGRID_ROOT"] = str(kit)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
        client = NotebookClient(
            nb,
            timeout=CELL_TIMEOUT_S,
            kernel_name="python3",
            resources={"metadata": {"path": str(NOTEBOOKS)}},
        )
        await client.async_execute(env=env)
        return nb


def _ros2_kit(folder: Path) -> Path:
    """A kit that, like the ROS 2 form's student bundle, holds only that form's template, bags
    and correct maps (linked to the checkout's)."""
    for name in ROS2_KIT:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).symlink_to(ROOT / name)
    return folder


@functools.cache
def executed() -> dict[str, Any]:
    """Every run of RUNS, executed in fresh python3 kernels (cwd notebooks/), two at a time."""

    async def run_all(ros2_kit: Path) -> list[Any]:
        slots = asyncio.Semaphore(2)
        kits = {run: ros2_kit if run == "berkeley ros2 template" else None for run in RUNS}
        return await asyncio.gather(
            *(_execute(p, s, kits[run], slots) for run, (p, s) in RUNS.items())
        )

    with tempfile.TemporaryDirectory(prefix="occugrid-ros2-kit-") as folder:
        done = asyncio.run(run_all(_ros2_kit(Path(folder))))
    return dict(zip(RUNS, done, strict=True))


@functools.cache
def results(run: str) -> dict[str, Any]:
    """The RESULT lines the run's "results" cell printed, values decoded from JSON."""
    nb = executed()[run]
    cells = [c for c in nb.cells if "results" in c.get("metadata", {}).get("tags", [])]
    assert len(cells) == 1
    found = {}
    for output in cells[0].outputs:
        if output.output_type == "stream":
            for line in output.text.splitlines():
                if line.startswith("RESULT "):
                    name, value = line[len("RESULT ") :].split("=", 1)
                    found[name] = json.loads(value)
    return found


def printed(run: str) -> str:
    """Everything the run's code cells printed."""
    return "".join(
        output.text
        for cell in executed()[run].cells
        if cell.cell_type == "code"
        for output in cell.outputs
        if output.output_type == "stream"
    )


# --- both notebooks ------------------------------------------------------------------------------


@pytest.mark.parametrize("path", STUDENT_NOTEBOOKS, ids=lambda p: p.name)
def test_student_notebook_does_not_need_the_reference(path: Path) -> None:
    assert notebook_needs_reference(path) is False
    assert "reference_solution" not in path.read_text(encoding="utf-8")


@pytest.mark.parametrize("path", STUDENT_NOTEBOOKS, ids=lambda p: p.name)
def test_student_notebook_holds_no_line_of_the_reference(path: Path, tmp_path: Path) -> None:
    # The release's leak check, as build_bundle runs it (Berkeley: both forms' references), on
    # a folder holding only this notebook.
    shutil.copy(path, tmp_path / path.name)
    for secret in lab_secrets(ROOT, "kth" if path == KTH_NOTEBOOK else "berkeley"):
        assert reference_leaks(tmp_path, *secret) == []


@pytest.mark.parametrize("lab", ["kth", "berkeley", "berkeley_ros2"])
def test_the_labs_bundle_takes_its_student_notebook(lab: str) -> None:
    chosen = {p for pattern in LABS[lab].notebooks for p in NOTEBOOKS.glob(pattern)}
    name = f"{lab.removesuffix('_ros2')}_student.ipynb"
    assert name in {p.name for p in chosen if not notebook_needs_reference(p)}


@pytest.mark.parametrize("run", RUNS)
def test_every_cell_runs_and_the_solution_is_the_one_asked_for(run: str) -> None:
    nb = executed()[run]
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"
    ]
    assert errors == []
    _, solution = RUNS[run]
    found = results(run)
    assert found["solution_is_template"] is (solution is None)
    assert found["solution"] == (
        "mapping.py" if run == "kth template" else "mapping" if solution is None else solution.name
    )
    for cell in nb.cells:
        if "figure" in cell.get("metadata", {}).get("tags", []):
            images = [o for o in cell.outputs if "image/png" in o.get("data", {})]
            assert len(images) == 1, cell.get("id")


# --- kth_student: the course's conventions, the student's map against the correct maps --------


@functools.cache
def kth_correct_maps() -> dict[str, np.ndarray]:
    return {
        name: load_kth_map(KTH_MAPS / f"{name}.png")
        for name in ("e_map", "c_map", "c_inflated_map")
    }


def kth_census(grid: np.ndarray) -> dict[str, int]:
    return {name: int(np.count_nonzero(grid == v)) for name, v in KTH_CELLS._asdict().items()}


def kth_differences(mine: np.ndarray, right: np.ndarray) -> dict[str, int]:
    # The diff image's classes (occugrid.render.kth_diff_rgb): magenta, blue, orange.
    missing = int(np.count_nonzero((right == OCC) & (mine != OCC)))
    extra = int(np.count_nonzero((mine == OCC) & (right != OCC)))
    differing = int(np.count_nonzero(mine != right))
    return {
        "differing": differing,
        "missing": missing,
        "extra": extra,
        "other": differing - missing - extra,
    }


def test_kth_map_indices_and_cell_values() -> None:
    found = results("kth template")
    assert found["map_shape"] == [300, 300]
    assert found["map_corner"] == [-3.75, -3.75]
    tiny = np.full((3, 4), UNK, dtype=np.int8)
    tiny[0, 3], tiny[2, 0] = OCC, FREE  # [row y, column x]
    assert found["tiny_array"] == tiny.tolist()
    assert found["tiny_message_data"] == tiny.reshape(-1).tolist()
    assert found["cell_values"] == {"unknown": -1, "free": 0, "c_space": -128, "occupied": -2}
    assert found["cell_bytes"] == {"unknown": 255, "free": 0, "c_space": 128, "occupied": 254}


def test_kth_world_to_cell_truncates_and_round_moves_points() -> None:
    found = results("kth template")
    points = [
        (0.0, 0.0),
        (0.012, 0.031),
        (0.049, 0.006),
        (0.037, 0.044),
        (0.071, 0.088),
        (-3.76, 0.0),
    ]
    assert found["world_cells_int"] == [
        [int((x + 3.75) / 0.025), int((y + 3.75) / 0.025)] for x, y in points
    ]
    assert found["world_cells_int"] == [
        [150, 150],
        [150, 151],
        [151, 150],
        [151, 151],
        [152, 153],
        [0, 150],
    ]
    assert found["world_cells_round"] == [
        [150, 150],
        [150, 151],
        [152, 150],
        [151, 152],
        [153, 154],
        [0, 150],
    ]


def test_kth_raytrace_is_the_courses_walk() -> None:
    found = results("kth template")
    examples = [((1, 1), (8, 5)), ((1, 1), (7, 3))]
    assert found["raytrace_walks"] == [[list(c) for c in raytrace(s, e)] for s, e in examples]
    assert found["raytrace_walks"][1] == [
        [1, 1], [2, 1], [3, 1], [2, 2], [3, 2], [4, 2], [5, 2], [6, 2], [5, 3], [6, 3]
    ]  # fmt: skip
    assert found["raytrace_same_cell"] == []


def test_kth_update_example_is_the_rectangle_row_major() -> None:
    scene = np.full((5, 7), UNK, dtype=np.int8)  # [y, x]
    for x, y in [(1, 1), (2, 1), (2, 2), (3, 2), (4, 2)]:
        scene[y, x] = FREE
    scene[3, 5] = OCC
    found = results("kth template")["update_example"]
    assert [found[k] for k in ("x", "y", "width", "height")] == [1, 1, 5, 3]
    assert found["data"] == scene[1:4, 1:6].reshape(-1).tolist()


def test_kth_c_space_toy_and_the_courses_disc() -> None:
    found = results("kth template")
    assert found["toy_robots_in_c_space"] == {"A": False, "B": True}
    offsets = [(dx, dy) for dx in range(-6, 7) for dy in range(-6, 7)]
    assert (
        found["course_disc_c_space"]
        == sum(1 for dx, dy in offsets if 0 < dx * dx + dy * dy <= 25)
        == 80
    )
    assert found["course_disc_rim"] == sum(1 for dx, dy in offsets if dx * dx + dy * dy == 25) == 12


def test_kth_template_map_is_empty_and_every_known_cell_differs() -> None:
    found = results("kth template")
    assert found["run_scans"] == 599
    assert found["run_skipped_scans"] == 1
    assert found["run_updates_with_data"] == 0
    assert found["stubs"] == ["inflate_map", "update_map"]
    assert found["map_empty"] is True
    assert (
        found["census_map"]
        == found["census_inflated"]
        == {"unknown": 90000, "free": 0, "c_space": 0, "occupied": 0}
    )
    assert found["occupied_written"] == 0
    maps = kth_correct_maps()
    assert found["correct_census"] == {name: kth_census(grid) for name, grid in maps.items()}
    empty = np.full((300, 300), UNK, dtype=np.int8)
    expected = {name: kth_differences(empty, grid) for name, grid in maps.items()}
    assert found["differences"] == expected
    assert expected["e_map"] == {"differing": 3714, "missing": 3714, "extra": 0, "other": 0}
    assert expected["c_map"]["differing"] == int(np.count_nonzero(maps["c_map"] != UNK)) == 33896
    assert found["e_maps_equal"] is found["c_maps_equal"] is False
    text = printed("kth template")
    assert "Your map is empty: all 90000 cells are still unknown." in text
    assert "update_map is still the template's stub" in text


def test_kth_correct_submission_differs_in_no_pixel() -> None:
    found = results("kth correct")
    maps = kth_correct_maps()
    assert found["differences"] == {
        name: dict.fromkeys(("differing", "missing", "extra", "other"), 0) for name in maps
    }
    assert found["e_maps_equal"] is found["c_maps_equal"] is True
    assert found["map_empty"] is False
    assert found["stubs"] == []
    assert found["census_map"] == kth_census(maps["c_map"])
    assert found["census_inflated"] == kth_census(maps["c_inflated_map"])
    assert found["occupied_written"] == int(np.count_nonzero(maps["e_map"] == OCC)) == 3714
    assert found["run_scans"] == 599
    pairs, _ = read_pairs(paths.bags_dir("kth") / "stage_1.bag")
    with_returns = [s for s, _ in pairs if any(s.range_min < r < s.range_max for r in s.ranges)]
    assert found["run_updates_with_data"] == len(with_returns) == 599
    assert found["zoom_focus"] is None


# --- berkeley_student: the log-odds math, the student's map against the correct map ------------


def logit(p: float) -> float:
    return math.log(p / (1 - p))


def launch_defaults() -> dict[str, float]:
    config = load_launch(paths.template_solution("berkeley") / "launch" / "demo.launch")
    return {
        name: float(config.args[name])
        for name in ("occupied_update", "occupied_threshold", "free_update", "free_threshold")
    }


def berkeley_counts(mine: np.ndarray, right: np.ndarray) -> dict[str, int]:
    """The grader's measures of a bag map (grader/berkeley/grade.py), written out."""
    d = launch_defaults()
    step = max(abs(logit(d["occupied_update"])), abs(logit(d["free_update"])))
    high, low = logit(d["occupied_threshold"]), logit(d["free_threshold"])
    touched = (mine != 0) | (right != 0)
    gap = np.abs(mine - right)
    return {
        "touched": int(touched.sum()),
        "equal": int((touched & (gap <= 1e-9)).sum()),
        "beyond_one_step": int((touched & (gap > step + 1e-9)).sum()),
        "other_side": int((touched & (np.sign(mine.round(9)) != np.sign(right.round(9)))).sum()),
        "beyond_thresholds": int(((mine > high + 1e-9) | (mine < low - 1e-9)).sum()),
    }


def test_berkeley_table_and_bayes_rule() -> None:
    found = results("berkeley template")
    p = [k / 10 for k in range(1, 10)]
    assert found["table_p"] == p
    assert found["table_odds"] == [round(q / (1 - q), 6) for q in p]
    assert found["table_log_odds"] == pytest.approx([logit(q) for q in p], abs=1e-6)
    assert found["log_odds_symmetric"] is True
    # hit, hit, miss, hit, hit: the odds are (7/3) ** (hits - misses)
    net = [1, 2, 1, 2, 3]
    assert found["bayes_probabilities"] == pytest.approx(
        [(7 / 3) ** n / (1 + (7 / 3) ** n) for n in net], abs=1e-12
    )
    assert found["bayes_equals_log_odds"] is True


def test_berkeley_constants_are_the_logits_of_demo_launch() -> None:
    found = results("berkeley template")
    d = launch_defaults()
    assert found["launch_node"] == "/mapper"
    assert found["launch_probabilities"] == {
        "occupied": d["occupied_update"], "occupied_threshold": d["occupied_threshold"],
        "free": d["free_update"], "free_threshold": d["free_threshold"],
    }  # fmt: skip
    assert found["launch_probabilities"] == {
        "occupied": 0.7,
        "occupied_threshold": 0.97,
        "free": 0.3,
        "free_threshold": 0.03,
    }
    for key, p in found["launch_probabilities"].items():
        assert found["launch_logits"][key] == pytest.approx(logit(p), rel=1e-12)


def test_berkeley_saturation_counts() -> None:
    found = results("berkeley template")
    up, down, ceiling, floor = logit(0.7), logit(0.3), logit(0.97), logit(0.03)

    def updates(start: float, step: float, done: Any) -> int:
        # the lab's capped updates, one at a time, until done(log-odds)
        lo, n = start, 0
        while not done(lo):
            lo, n = min(ceiling, max(floor, lo + step)), n + 1
        return n

    assert found["hits_to_saturate"] == updates(0.0, up, lambda lo: lo >= ceiling) == 5
    assert found["misses_to_free_threshold"] == updates(0.0, down, lambda lo: lo <= floor) == 5
    assert found["misses_to_flip_back"] == updates(ceiling, down, lambda lo: lo < 0) == 5
    assert (
        found["misses_occupied_to_free_threshold"]
        == updates(ceiling, down, lambda lo: lo <= floor)
        == 9
    )


def test_berkeley_template_builds_no_map_and_compares_all_zeros() -> None:
    found = results("berkeley template")
    source = (paths.template_solution("berkeley") / "src" / "occupancy_grid_2d.py").read_text()
    todos = [
        line.strip()[len('_todo("') : -len('")')]
        for line in source.splitlines()
        if line.strip().startswith('_todo("')
    ]
    assert len(todos) == 5
    assert found["todos_left"] == todos
    assert found["scans"] == 0
    assert found["node_built_map"] is False
    assert found["node_problem"].startswith("the node crashed: ")
    assert "fill the TODOs in LoadParameters" in found["node_problem"]
    assert found["map_all_zeros"] is True
    right = np.load(BERKELEY_MAP, allow_pickle=False)
    assert found["correct_shape"] == found["map_shape"] == list(right.shape) == [25, 25]
    assert found["correct_touched"] == int(np.count_nonzero(right))
    expected = berkeley_counts(np.zeros_like(right), right)
    assert found["comparison"] == expected
    assert expected["touched"] == expected["other_side"] and expected["equal"] == 0
    text = printed("berkeley template")
    assert "The map is all zeros: SensorCallback is still a stub" in text
    assert "Your node built no map" in text


def test_berkeley_correct_walk_counts_are_the_runners_on_the_whole_bag() -> None:
    found = results("berkeley correct")
    with contextlib.redirect_stderr(io.StringIO()):  # a warning per no-return ray
        run = run_berkeley(BERKELEY_BAG, BERKELEY_CORRECT, overrides={"random_downsample": "1.0"})
    right = np.load(BERKELEY_MAP, allow_pickle=False)
    expected = berkeley_counts(run.grid, right)
    assert found["comparison"] == expected
    assert 0 < expected["beyond_one_step"] < expected["touched"] - expected["equal"]
    assert expected["beyond_thresholds"] == 0
    assert found["scans"] == run.scans == 517
    assert found["node_built_map"] is True
    assert found["node_problem"] is None
    assert found["todos_left"] == []
    assert found["map_all_zeros"] is False


# --- berkeley_student in the lab's ROS 2 form ------------------------------------------------


def test_berkeley_ros2_template_is_the_default_of_a_ros2_kit_and_maps_nothing() -> None:
    found = results("berkeley ros2 template")
    assert found["ros"] == 2
    assert found["solution_is_template"] is True
    # the math is the same: demo.launch.xml's values, read by the ROS 2 launch reader
    launch = paths.template_solution("berkeley_ros2") / "launch" / "demo.launch.xml"
    params = load_launch_ros2(launch).nodes[0].parameters
    assert found["launch_node"] == "/mapper"
    assert found["launch_probabilities"] == {
        key: params[f"update/{key}"]
        for key in ("occupied", "occupied_threshold", "free", "free_threshold")
    }
    assert found["launch_logits"] == results("berkeley template")["launch_logits"]
    source = (
        paths.template_solution("berkeley_ros2") / "mapping" / "occupancy_grid_2d.py"
    ).read_text()
    todos = [
        line.strip().split('"')[1]
        for line in source.splitlines()
        if line.strip().startswith('_todo(self, "')
    ]
    assert len(todos) == 5
    assert found["todos_left"] == todos
    # the starter's placeholders run: a 1 x 1 map, no scan on /todo/sensor_topic
    assert found["scans"] == 0
    assert found["node_built_map"] is True
    assert found["node_problem"] is None
    assert found["map_all_zeros"] is True
    assert found["map_shape"] == [1, 1]
    assert found["correct_shape"] == [25, 25]
    assert found["correct_touched"] == int(np.count_nonzero(np.load(ROS2_MAP))) == 118
    assert found["comparison"] is None
    # the launch parameters the TODOs would declare, each named by the kit's note
    declared = {"random_downsample", *(f"update/{k}" for k in found["launch_probabilities"])}
    ignored = sorted(set(params) - declared)
    assert len(ignored) == 10
    assert [note.split("'")[1] for note in found["parameter_notes"]] == ignored
    assert all(
        "which the node never declares: rclpy ignores it" in note
        for note in found["parameter_notes"]
    )
    text = printed("berkeley ros2 template")
    assert "(ROS 2)" in text.splitlines()[0]
    assert "The map is all zeros: sensor_callback is still a stub" in text
    assert "your map has shape (1, 1), the correct map (25, 25): check x_num and y_num" in text


def test_berkeley_ros2_correct_package_counts_are_the_ros2_runners() -> None:
    found = results("berkeley ros2 correct")
    assert found["ros"] == 2
    with contextlib.redirect_stderr(io.StringIO()):
        run = run_berkeley_ros2(ROS2_BAG, ROS2_CORRECT, overrides={"random_downsample": "1.0"})
    right = np.load(ROS2_MAP, allow_pickle=False)
    # the same drive as the ROS 1 form's bag: the same correct map
    assert np.array_equal(right, np.load(BERKELEY_MAP, allow_pickle=False))
    expected = berkeley_counts(run.grid, right)
    assert found["comparison"] == expected
    assert expected["touched"] > expected["equal"] > 0
    assert expected["beyond_thresholds"] == 0
    assert found["scans"] == run.scans == 517
    assert found["node_built_map"] is True
    assert found["node_problem"] is None
    assert found["todos_left"] == []
    assert found["parameter_notes"] == []
    assert found["map_all_zeros"] is False
    assert found["map_shape"] == [25, 25]
