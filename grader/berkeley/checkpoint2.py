"""Checkpoint 2 of the Berkeley grader: the map.

Checkpoint 2 (both forms, the ROS 2 form against the ROS 2 reference's runs on the same inputs;
the known mistakes' maps are the ROS 1 mistakes' on the same bags and overrides):
- targeted scans (`SCENARIOS`, `random_downsample` 1.0): the map equals the reference's on the
  same bag voxel by voxel within `EXACT` (1e-9): one ray along +x, one at 45 degrees, a rotated
  robot away from the origin, hits and misses until saturation, two rays through the same
  voxels, NaN ranges, ranges beyond range_max and below range_min;
- downsampling: with random_downsample 0.3, 480 rays that each end in a voxel of their own; the
  number of rays the map shows kept (an end voxel's log-odds over occupied_update) must be
  inside the central 99.9 % of Binomial(480, 0.3): 112 to 178 rays (`downsampling_band`);
- the bags, with `random_downsample` 1.0 and the launch defaults (25 x 25 voxels of 0.8 m): over
  the voxels either map touched, at most `BAG_TOLERANCE` (12 %) differ from the reference's by
  more than one update step (|logit(0.7)| = 0.847), at most `SIGN_TOLERANCE` (10 %) differ in
  sign (occupied / unknown / free), and no voxel lies beyond the thresholds.

The bag tolerance, measured (lab_room.bag, lab_room_nodrift.bag, bags of seeds 7 and 8812, a 10 s
and a 20 s drive, at 25 x 25 and at 50 x 50 and 40 x 40 voxels): the handout's walk
(`tests/submissions/berkeley/perray_walk.py`, numpy.arange steps of a quarter voxel) and the same
walk with steps of 0.05, 0.1 and 0.5 voxels differ from the reference's exact traversal by more
than one step on at most 8.5 % of the touched voxels (0.5-voxel steps on lab_room_nodrift.bag;
quarter-voxel steps: at most 5.9 %), and in sign on at most 5.9 % (quarter steps: 3.4 %). The
typical bugs differ by more than one step on at least 18.4 % (not once per ray, 40 x 40 voxels;
25 x 25: at least 23.0 %), resolution (max - min) / (num - 1) 27.8 %, pose ignored 42 %, no
clamping 98 %; in sign the bugs other than no clamping differ on at least 14.7 %.

It compares the maps the runs' captures hold (validated arrays); it never runs or imports
the node, and never reads a correct map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from grader.berkeley import scenarios as inputs_
from grader.berkeley.checkpoint1 import expected_parameters
from grader.berkeley.lab import (
    CALLBACK,
    EXACT,
    Result,
    first_line,
    initialize_story,
    logit,
)
from grader.berkeley.scenarios import (
    DOWNSAMPLE,
    Scenario,
)
from grader.capture_validation import BerkeleyRunCapture

BAG_TOLERANCE = 0.12
SIGN_TOLERANCE = 0.10
DOWNSAMPLE_ALPHA = 0.001
BAG_OVERRIDES = {"random_downsample": "1.0"}
MAX_ROWS = 14  # voxels listed per targeted scan


# -- its tests' results --------------------------------------------------------------------------


@dataclass
class VoxelRow:
    ii: int
    jj: int
    expected: float
    got: float

    @property
    def right(self) -> bool:
        return abs(self.expected - self.got) <= EXACT


@dataclass(kw_only=True)
class ScenarioResult(Result):
    scenario: Scenario
    rows: list[VoxelRow] = field(default_factory=list)
    differing: int = 0
    mine: np.ndarray | None = None
    right: np.ndarray | None = None

    @property
    def test_id(self) -> str:
        return f"scan/{self.scenario.name}"

    @property
    def only_missed_voxels(self) -> bool:
        """Failed only by leaving voxels the expected map updated at 0: every voxel this map
        updated holds the expected value (a walk whose steps skip a voxel the ray clips)."""
        if self.passed or self.mine is None or self.right is None:
            return False
        if self.mine.shape != self.right.shape or np.isnan(self.mine).any():
            return False
        wrong = np.abs(self.mine - self.right) > EXACT
        return bool(np.all(self.mine[wrong] == 0.0))


@dataclass(kw_only=True)
class DownsamplingResult(Result):
    kept: int | None
    trials: int
    band: tuple[int, int]

    @property
    def test_id(self) -> str:
        return "downsampling"


@dataclass(kw_only=True)
class BagResult(Result):
    bag: str
    touched: int = 0
    beyond_step: int = 0
    other_sign: int = 0
    outside_thresholds: int = 0
    mine: np.ndarray | None = None
    right: np.ndarray | None = None
    bounds: tuple[float, float, float, float] = (-10.0, 10.0, -10.0, 10.0)

    @property
    def test_id(self) -> str:
        return f"bag/{self.bag}"


def bag_name(bag: Path) -> str:
    return bag.stem if bag.is_file() else bag.name


def bag_run_name(bag: Path) -> str:
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in bag_name(bag))
    return f"bag_{safe}"


# -- the tests ----------------------------------------------------------------------------------


def check_scenario(
    scenario: Scenario,
    run: BerkeleyRunCapture | None,
    problem: str,
    right: BerkeleyRunCapture,
    basis: ScenarioResult | None = None,
) -> ScenarioResult:
    """The map of a targeted scan equals the reference's, voxel by voxel. `basis` is the
    result of the single ray this scan builds on: when that failed, this one's hint is not
    the point."""
    name = f"Checkpoint 2: {scenario.title}"
    result = ScenarioResult(checkpoint="2", name=name, passed=False, detail="", scenario=scenario)
    result.right = right.grid
    missing = _no_map(run, problem, "The run gave nothing to check")
    if missing or run is None:
        result.detail = missing
        return result
    assert right.grid is not None and run.grid is not None
    result.mine = run.grid
    if run.grid.shape != right.grid.shape:
        result.detail = (
            f"The map has shape {run.grid.shape}, expected {right.grid.shape} (x_num:=40 "
            "y_num:=40 on the command line; see checkpoint 1)."
        )
        return result
    differ = np.abs(run.grid - right.grid) > EXACT
    differ |= np.isnan(run.grid)
    shown = differ | (right.grid != 0) | (run.grid != 0)
    wrong_first = sorted(np.argwhere(shown).tolist(), key=lambda c: not differ[c[0], c[1]])
    result.rows = [
        VoxelRow(ii, jj, float(right.grid[ii, jj]), float(run.grid[ii, jj]))
        for ii, jj in wrong_first[:MAX_ROWS]
    ]
    result.differing = int(differ.sum())
    result.passed = result.differing == 0
    lines = [f"{scenario.checks}."]
    if result.passed:
        lines.append(f"All {int(shown.sum())} updated voxels hold the expected log-odds.")
    else:
        lines.append(f"{result.differing} voxels differ from the expected log-odds:")
        lines += [
            f"  voxel ({r.ii}, {r.jj}): expected {r.expected:+.4f}, got {r.got:+.4f}"
            for r in result.rows
            if not r.right
        ][:8]
        if basis is None or basis.passed:
            lines.append(scenario.hint)
        else:
            lines.append(
                f"This scan builds on '{basis.scenario.title}': make that one right first."
            )
    if run.callback_errors:
        lines.append(
            f"{CALLBACK[run.ros]} raised on {run.callback_errors} scans: "
            f"{_last_line(run.first_callback_error)}"
        )
    result.detail = "\n".join(lines)
    return result


def _no_map(run: BerkeleyRunCapture | None, problem: str, nothing: str) -> str:
    """Why a run has no map to compare ("" when it has one): no run at all, or a node that built
    none."""
    if run is None:
        return f"{nothing}: {problem}"
    if run.grid is None:
        return f"The node built no map: {first_line(run.message) or initialize_story(run)}"
    return ""


def _last_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1].strip() if lines else ""


def downsampling_band(trials: int, p: float, alpha: float = DOWNSAMPLE_ALPHA) -> tuple[int, int]:
    """The counts k with P(X < k) and P(X > k) both above alpha / 2, X ~ Binomial(trials, p)."""
    pmf = [math.comb(trials, k) * p**k * (1 - p) ** (trials - k) for k in range(trials + 1)]
    below = np.cumsum(pmf)
    low = int(np.searchsorted(below, alpha / 2, side="right"))
    above = np.cumsum(pmf[::-1])[::-1]
    high = int(np.flatnonzero(above > alpha / 2)[-1])
    return low, high


def check_downsampling(
    run: BerkeleyRunCapture | None, problem: str, basis: ScenarioResult | None = None
) -> DownsamplingResult:
    """The number of rays the map shows kept is plausible for random_downsample 0.3: each kept
    ray adds occupied_update to its own end voxel (when `basis`, one ray, is right)."""
    trials = inputs_.DOWNSAMPLE_BEAMS * inputs_.DOWNSAMPLE_SCANS
    band = downsampling_band(trials, inputs_.DOWNSAMPLE_FRACTION)
    name = "Checkpoint 2: random_downsample honoured"
    result = DownsamplingResult(
        checkpoint="2", name=name, passed=False, detail="", kept=None, trials=trials, band=band
    )
    if run is None or run.grid is None:
        why = problem if run is None else first_line(run.message) or "the node built no map"
        result.detail = f"The run gave nothing to check: {why}"
        return result
    shape = (inputs_.DOWNSAMPLE_GRID["x_num"], inputs_.DOWNSAMPLE_GRID["y_num"])
    if run.grid.shape != shape:
        result.detail = f"The map has shape {run.grid.shape}, expected {shape}."
        return result
    hit = logit(0.7)
    ends = run.grid[run.grid > 0]
    kept = int(np.round(ends / hit).sum()) if ends.size else 0
    result.kept = kept
    result.passed = band[0] <= kept <= band[1]
    share = kept / trials
    lines = [
        f"{DOWNSAMPLE.checks}: the map shows {kept} of {trials} rays kept ({share:.1%}); with "
        f"random_downsample {inputs_.DOWNSAMPLE_FRACTION} a count from {band[0]} to {band[1]} "
        f"is expected (99.9 % of the time)."
    ]
    if not result.passed and (basis is None or basis.passed):
        lines.append(DOWNSAMPLE.hint)
    elif not result.passed:
        lines.append(
            f"The count reads each ray's end voxel, as in '{basis.scenario.title}': make that "
            "one right first."
        )
    result.detail = "\n".join(lines)
    return result


def bag_disagreement(mine: np.ndarray, ref: np.ndarray, ros: int = 1) -> tuple[int, int, int, int]:
    """What the bag test counts of two maps of one shape, with the launch defaults' update step
    and thresholds: the voxels either map updated, those more than one step apart, those of
    another sign (occupied / unknown / free), and those of `mine` beyond the thresholds."""
    defaults = {e.attribute: e.value for e in expected_parameters(BAG_OVERRIDES, ros)}
    step = max(abs(defaults["_occupied_update"]), abs(defaults["_free_update"]))
    touched = (mine != 0) | (ref != 0) | np.isnan(mine)
    with np.errstate(invalid="ignore"):
        gap = np.where(np.isnan(mine), np.inf, np.abs(mine - ref))
        sign = np.sign(np.round(np.nan_to_num(mine, nan=np.inf), 9)) != np.sign(np.round(ref, 9))
    high, low = defaults["_occupied_threshold"], defaults["_free_threshold"]
    return (
        int(touched.sum()),
        int((gap > step + EXACT).sum()),
        int((sign & touched).sum()),
        int(((mine > high + EXACT) | (mine < low - EXACT)).sum()),
    )


def bag_within(counts: tuple[int, int, int, int], tolerance: float, sign_tolerance: float) -> bool:
    """Whether `bag_disagreement`'s counts pass the bag test."""
    touched, beyond, other_sign, outside = counts
    n = max(touched, 1)
    return beyond / n <= tolerance and other_sign / n <= sign_tolerance and not outside


def check_bag(
    bag: Path,
    *,
    run: BerkeleyRunCapture | None,
    problem: str,
    right: BerkeleyRunCapture,
    tolerance: float,
    sign_tolerance: float,
    hidden: bool,
    compared_with: str = "reference",
    ros: int = 1,
) -> BagResult:
    """The map on a bag agrees with the reference's (`compared_with`'s) within the
    tolerance; `ros` is the form whose launch file gives the grid (the ROS 2 form's student
    bundle has no other)."""
    name = f"Checkpoint 2: {bag_name(bag)}: map within tolerance"
    result = BagResult(
        checkpoint="2", name=name, passed=False, detail="", hidden=hidden, bag=bag_name(bag)
    )
    result.right = right.grid
    defaults = {e.attribute: e.value for e in expected_parameters(BAG_OVERRIDES, ros)}
    result.bounds = (defaults["_x_min"], defaults["_x_max"], defaults["_y_min"], defaults["_y_max"])
    missing = _no_map(run, problem, "The run gave nothing to compare")
    if missing or run is None:
        result.detail = missing
        return result
    assert right.grid is not None and run.grid is not None
    result.mine = run.grid
    if run.grid.shape != right.grid.shape:
        result.detail = f"The map has shape {run.grid.shape}, expected {right.grid.shape}."
        return result
    counts = bag_disagreement(run.grid, right.grid, ros)
    result.touched, result.beyond_step, result.other_sign, result.outside_thresholds = counts
    n = max(result.touched, 1)
    far, signs = result.beyond_step / n, result.other_sign / n
    result.passed = bag_within(counts, tolerance, sign_tolerance)
    result.detail = (
        f"Of the {result.touched} voxels either map updated, {result.beyond_step} ({far:.1%}) "
        f"differ from the {compared_with}'s by more than one update step (allowed {tolerance:.0%}) "
        f"and {result.other_sign} ({signs:.1%}) in sign (allowed {sign_tolerance:.0%}); "
        f"{result.outside_thresholds} lie beyond the thresholds (allowed 0)."
    )
    if run.callback_errors:
        result.detail += (
            f"\n{CALLBACK[run.ros]} raised on {run.callback_errors} scans: "
            f"{_last_line(run.first_callback_error)}"
        )
    return result
