"""The Berkeley lab's self-check: a student's package graded by the grader's own tests, in the
grader's sandbox, with the shipped correct maps standing in for the reference's runs.

It must never need the reference solution: a student's copy of the kit has none. Checkpoint 1
needs none anyway (the expected values come from the launch file); checkpoint 2 compares the
targeted scans with `correct_maps/berkeley/scenarios/NAME.npy` and the public bags with
`correct_maps/berkeley/BAG/map.npy`, which `occugrid maps berkeley` made from the reference with
the runs the grader makes. The hints of known mistakes come from the maps those mistakes make
on the same runs, shipped (maps only, never their code) in `correct_maps/berkeley/mistakes/`.

The ROS 2 form (`ros=2`) compares the bags with `correct_maps/berkeley_ros2/BAG/map.npy` and,
unless that folder has its own `scenarios/`, the targeted scans with the ROS 1 form's
scenario maps, which the ROS 2 reference makes identically (a test pins it); the mistakes'
maps are the ROS 1 form's in both (the ROS 2 grader compares with the same mistakes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grader.berkeley.grade import (
    BagResult,
    BerkeleyGrade,
    BerkeleyInputs,
    RunSpec,
    bag_name,
    bag_run_name,
    grade_berkeley,
)
from grader.berkeley.hints import MISTAKES
from grader.berkeley.scenarios import SCENARIOS
from grader.berkeley.viewer import write_berkeley_viewers
from grader.capture_validation import (
    BerkeleyRunCapture,
    CaptureError,
    ScanChanges,
    load_scan_replay,
)
from grader.report import berkeley_bag_diff, write_berkeley_report
from grader.roles import ADVICE
from grader.sandbox import Limits
from occugrid import paths
from occugrid.errors import OccugridError
from occugrid.render import save_berkeley_map, save_png

SCENARIO_MAPS = "scenarios"
MISTAKE_MAPS = "mistakes"  # one folder per known mistake, laid out as the correct maps
MAP_FILE = "map.npy"
REPLAY_FILE = "replay.npz"  # beside a bag's map.npy: the correct map after every scan
SCENARIO_REPLAY = "_replay.npz"  # scenarios/NAME_replay.npz: the same of a targeted scan
CHECK_IMAGES = ("map.png", "map_diff.png")
ADVICE_MARK = " (advice: not counted for the checkpoint)"


class CorrectMapsError(OccugridError):
    """The shipped correct maps of a bag or a targeted scan are missing or not a map."""


def _load_map(path: Path, what: str) -> np.ndarray:
    if not path.is_file():
        msg = (
            f"{path}: missing; the correct map of {what} (instructors make the correct maps "
            "with `occugrid maps berkeley`)"
        )
        raise CorrectMapsError(msg)
    try:
        grid = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        msg = f"{path}: not a map written by numpy.save ({exc})"
        raise CorrectMapsError(msg) from exc
    if grid.ndim != 2 or grid.dtype != np.float64 or not np.isfinite(grid).all():
        msg = f"{path}: not a 2-D float64 log-odds map ({grid.dtype}, shape {grid.shape})"
        raise CorrectMapsError(msg)
    return grid


def _load_replay(path: Path, grid: np.ndarray) -> tuple[ScanChanges | None, str]:
    """The shipped per-scan changes of a correct map, or None and why."""
    if not path.is_file():
        return None, f"{path} is missing (made by `occugrid maps berkeley`)"
    try:
        return load_scan_replay(path, grid), ""
    except CaptureError as exc:
        return None, f"{path}: {exc}"


class ShippedMaps:
    """Stands in for the grader's BerkeleyReference: the runs it would make, read from the
    correct maps in `folder` (one subfolder per bag) and in `shared` (`scenarios/` and
    `mistakes/`; default `folder`)."""

    compared_with = "correct map"

    def __init__(self, folder: Path, bags: list[Path], shared: Path | None = None) -> None:
        self.grids: dict[str, np.ndarray] = {}
        self.replays: dict[str, tuple[ScanChanges | None, str]] = {}
        shared = shared or folder
        for scenario in SCENARIOS:
            path = shared / SCENARIO_MAPS / f"{scenario.name}.npy"
            grid = _load_map(path, f"the targeted scan {scenario.name}")
            self.grids[scenario.name] = grid
            replay = shared / SCENARIO_MAPS / f"{scenario.name}{SCENARIO_REPLAY}"
            self.replays[scenario.name] = _load_replay(replay, grid)
        for bag in bags:
            path = folder / bag_name(bag) / MAP_FILE
            grid = _load_map(path, f"the bag {bag_name(bag)}")
            self.grids[bag_run_name(bag)] = grid
            self.replays[bag_run_name(bag)] = _load_replay(path.with_name(REPLAY_FILE), grid)
        self.shared = shared

    def runs(self, specs: list[RunSpec], slot: int = 0) -> dict[str, BerkeleyRunCapture]:
        return {
            spec.name: BerkeleyRunCapture.of_map(self.grids[spec.name], *self.replays[spec.name])
            for spec in specs
        }

    def mistake_runs(
        self, specs: list[RunSpec], slot: int = 0
    ) -> dict[str, dict[str, BerkeleyRunCapture]]:
        """The maps the known mistakes make, from `mistakes/NAME/` (scenarios/ and one folder
        per bag, as the correct maps): those of a mistake or a bag not shipped are left out."""
        found: dict[str, dict[str, BerkeleyRunCapture]] = {}
        for mistake in MISTAKES:
            runs = {}
            for spec in specs:
                path = self.shared / MISTAKE_MAPS / mistake / _map_file(spec)
                if path.is_file():
                    runs[spec.name] = BerkeleyRunCapture.of_map(
                        _load_map(path, f"{mistake}'s {spec.name}")
                    )
            if runs:
                found[mistake] = runs
        return found


def _map_file(spec: RunSpec) -> Path:
    """Where, under a folder of maps, the map of a run is: scenarios/NAME.npy, BAG/map.npy."""
    if spec.name == bag_run_name(spec.bag):
        return Path(bag_name(spec.bag)) / MAP_FILE
    return Path(SCENARIO_MAPS) / f"{spec.name}.npy"


def check_berkeley(
    solution: Path,
    bags: list[Path],
    maps_dir: Path,
    *,
    limits: Limits | None = None,
    ros: int = 1,
    launch: Path | None = None,
) -> BerkeleyGrade:
    """Run the student's package (or occupancy_grid_2d.py) of the lab's ROS `ros` form on the
    grader's own inputs and the public `bags` in the sandbox, and grade it against the correct
    maps in `maps_dir` (ROS 2: the ROS 1 form's scenario and mistake maps unless `maps_dir`
    has its own scenarios/); `launch`: the course's launch file (ROS 2; None: the kit's)."""
    shared = None
    if ros == 2 and not (maps_dir / SCENARIO_MAPS).is_dir():
        shared = paths.correct_maps_dir("berkeley")
    maps = ShippedMaps(maps_dir, bags, shared)
    inputs = BerkeleyInputs(ros=ros, launch=launch)
    return grade_berkeley(solution, bags, maps, inputs, limits=limits)


def check_summary(grade: BerkeleyGrade) -> str:
    """What `occugrid check berkeley` prints: every test with its verdict (an advice test marked
    so), the details of those that failed, the hints, and the checkpoints these inputs give."""
    lines = [f"Berkeley lab 6 self-check of {grade.submission}"]
    shown: set[str] = set()
    for checkpoint in ("1", "2"):
        verdict = "passed" if grade.checkpoints[checkpoint] else "not passed"
        lines.append(f"Checkpoint {checkpoint}: {verdict}")
        for result in grade.results:
            if result.checkpoint != checkpoint:
                continue
            name = result.name.removeprefix(f"Checkpoint {checkpoint}: ")
            advice = ADVICE_MARK if result.role == ADVICE else ""
            lines.append(f"  {'passed' if result.passed else 'FAILED'}  {name}{advice}")
            # a bag's counts tell how close a passing map is; a crash repeats on every run
            if result.passed and not isinstance(result, BagResult):
                continue
            if result.detail in shown:
                lines.append("      (the same as above)")
                continue
            lines.extend(f"      {line}" for line in result.detail.splitlines())
            shown.add(result.detail)
    lines.extend(f"note: {note}" for note in grade.notes)
    lines.extend(f"hint: {hint}" for hint in grade.hints)
    lines.append(
        "On these bags: "
        + ", ".join(
            f"checkpoint {k} {'passed' if ok else 'not passed'}"
            for k, ok in grade.checkpoints.items()
        )
        + " (the course's grade also counts its hidden bags)"
    )
    if grade.isolation_note:
        lines.append(f"Sandbox: {grade.isolation_note}")
    return "\n".join(lines)


def write_check_files(grade: BerkeleyGrade, out: Path, *, mcap: bool = False) -> list[Path]:
    """report.html; per bag with a map, the solution's map and the diff image:
    `out/<bag>/map.png` and `out/<bag>/map_diff.png` (as in the report: the correct map, light
    orange where yours is within one update step of it, blue where more occupied by more,
    magenta where more free by more); and the replay viewer of each targeted scan and bag,
    `out/viewers/<run>.html` (listed last; with `mcap`, also `out/viewers/<run>_replay/`)."""
    out.mkdir(parents=True, exist_ok=True)
    viewers, no_viewer = write_berkeley_viewers(grade, out, mcap=mcap)
    report = write_berkeley_report(grade, out / "report.html", "self-check", viewers, no_viewer)
    written = [report]
    for result in grade.of(BagResult):
        folder = out / result.bag
        for stale in CHECK_IMAGES:
            (folder / stale).unlink(missing_ok=True)
        if result.mine is None or result.right is None:
            continue
        mine = np.nan_to_num(result.mine, nan=0.0)
        title = f"{result.bag}: your map, P(occupied)"
        written.append(save_berkeley_map(mine, folder / "map.png", result.bounds, title))
        if result.mine.shape == result.right.shape:
            diff = berkeley_bag_diff(result.mine, result.right)
            written.append(save_png(diff, folder / "map_diff.png"))
    return written + [out / entry["path"] for entry in viewers]
