"""The hints of a Berkeley grading: the mistakes its results show (`find_hints`: a resolution
of (max - min) / (num - 1), update values kept as probabilities, overrides ignored, no clamping,
updates per scan instead of per ray, the pose or yaw ignored) and the known mistakes its maps show
(`find_mistakes`, over the runs of `grader.berkeley.hints.MISTAKES`, asked for only when a
targeted scan or a bag failed); `explain` adds each hint to the failed tests it explains.

It reads results and captures only; it never runs anything itself (the mistakes' runs come from
the `RunSource`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from grader.berkeley import scenarios as inputs_
from grader.berkeley.checkpoint1 import (
    OverriddenNamesResult,
    ParameterResult,
    attribute_problem,
)
from grader.berkeley.checkpoint2 import (
    BagResult,
    ScenarioResult,
)
from grader.berkeley.hints import (
    HINT_LOG_ODDS,
    HINT_ONCE_PER_RAY,
    MISTAKES,
    bears_on,
    explains,
)
from grader.berkeley.lab import (
    EXACT,
    Result,
    launch_parameters,
    logit,
)
from grader.berkeley.reference import RunSource
from grader.berkeley.runs import RunSpec
from grader.capture_validation import BerkeleyRunCapture
from occugrid.numpy_compat import describe


def numpy_lines(runs: Iterable[BerkeleyRunCapture]) -> list[str]:
    """The line saying which names numpy 2 removed the node used (resolved as numpy 1.x did)."""
    names = list(dict.fromkeys(n for run in runs for n in run.numpy_names))
    return [describe(names)] if names else []


HINT_RESOLUTION = (
    "Your resolution is (max - min) / (num - 1): the num voxels span [min, max], so each is "
    "(max - min) / num wide (self._x_res = (self._x_max - self._x_min) / self._x_num)."
)
HINT_CLAMPING = (
    "Your map has log-odds beyond the thresholds: clamp after every update, "
    "min(occupied_threshold, l + occupied_update) and max(free_threshold, l + free_update)."
)
HINT_ONCE_PER_SCAN = (
    "Two rays through the same voxel gave it only one update: the voxels are updated once "
    "per ray, not once per scan (start the set of updated voxels afresh for every ray)."
)
HINT_POSE = {
    "pose": "Your rays start at the origin of the fixed frame, at the angles of the sensor "
    "frame: use the sensor's pose from TF (translation x, y and the yaw from "
    "euler_from_quaternion).",
    "yaw": "Your rays start at the sensor but ignore the robot's heading: the ray's angle is "
    "yaw + angle_min + idx * angle_increment.",
}


def _ray_ends(x: float, y: float, yaw: float, sweep: inputs_.Sweep) -> list[tuple[float, float]]:
    return [
        (
            x + r * math.cos(yaw + sweep.angle_min + k * sweep.angle_increment),
            y + r * math.sin(yaw + sweep.angle_min + k * sweep.angle_increment),
        )
        for k, r in enumerate(sweep.ranges)
    ]


def _occupied_near(grid: np.ndarray, ends: list[tuple[float, float]]) -> bool:
    """Whether the positive voxels of `grid` are the voxels at `ends` (one voxel of slack)."""
    occupied = np.argwhere(grid > 0)
    if len(occupied) != len(ends):
        return False
    origin = np.array([inputs_.GRID["x_min"], inputs_.GRID["y_min"]])
    res = inputs_.RESOLUTION
    centres = origin + (occupied + 0.5) * res
    return all(np.min(np.hypot(*(centres - np.array(e)).T)) < res for e in ends)


def find_hints(grade_results: list[Result], ros: int = 1) -> list[tuple[str, str]]:
    """The mistakes the results show: (the checkpoints whose failed tests they explain, what to
    do about it); `ros` is the form whose launch file the parameters came from."""
    found: list[tuple[str, str]] = []
    params = {r.name: r for r in grade_results if isinstance(r, ParameterResult)}
    defaults = next((r for r in params.values() if not r.overrides), None)
    if defaults is not None:
        got = {row.expected.attribute: row.got for row in defaults.rows}
        lab = launch_parameters(ros=ros)
        for axis in ("x", "y"):
            value = got.get(f"_{axis}_res")
            num, low, high = lab[f"{axis}/num"], lab[f"{axis}/min"], lab[f"{axis}/max"]
            if (
                value is not None
                and value.is_number
                and num > 1
                and math.isclose(float(value.value), (high - low) / (num - 1), rel_tol=1e-9)
            ):
                found.append(("12", HINT_RESOLUTION))
                break
        update = got.get("_occupied_update")
        if update is not None and update.is_number and math.isclose(float(update.value), 0.7):
            found.append(("12", HINT_LOG_ODDS))
    overridden = next((r for r in params.values() if r.overrides), None)
    if overridden is not None and defaults is not None:
        default_values = {row.expected.attribute: row.expected for row in defaults.rows}
        stuck = [
            row.expected
            for row in overridden.rows
            if row.problem
            and row.got is not None
            and default_values[row.expected.attribute].value != row.expected.value
            and attribute_problem(default_values[row.expected.attribute], row.got) == ""
        ]
        if stuck:
            names = ", ".join(f"self.{e.attribute} ({e.source})" for e in stuck)
            read = (
                "Read each from its private parameter, e.g. rospy.get_param('~x/num'), with no "
                "default of your own"
                if overridden.ros == 1
                else "Declare each under the launch file's parameter name and use the value "
                "declare_parameter gives, e.g. self.declare_parameter('x/num', 25).value"
            )
            text = (
                f"These kept the launch file's default under command-line overrides: {names}. "
                f"{read}: the arg names (x_num) are not the parameter names (x/num)."
            )
            found.append(("1", text))
    scenarios = {r.scenario.name: r for r in grade_results if isinstance(r, ScenarioResult)}
    maps = [r.mine for r in scenarios.values() if r.mine is not None]
    maps += [r.mine for r in grade_results if isinstance(r, BagResult) and r.mine is not None]
    high, low = logit(0.97), logit(0.03)
    if any(np.any((m > high + EXACT) | (m < low - EXACT)) for m in maps):
        found.append(("2", HINT_CLAMPING))
    free = logit(0.3)
    single = scenarios.get("ray_along_x")
    if single is not None and single.mine is not None and single.right is not None:
        once = np.abs(single.right - free) <= EXACT
        if single.mine.shape == single.right.shape and np.any(single.mine[once] < free - EXACT):
            found.append(("2", HINT_ONCE_PER_RAY))
    two = scenarios.get("two_rays_same_voxels")
    if (
        two is not None
        and two.mine is not None
        and two.right is not None
        and ("2", HINT_ONCE_PER_RAY) not in found
    ):
        twice = np.abs(two.right - 2 * free) <= EXACT
        if two.mine.shape == two.right.shape and np.any(np.abs(two.mine[twice] - free) <= EXACT):
            found.append(("2", HINT_ONCE_PER_SCAN))
    rotated = scenarios.get("rotated_robot")
    if rotated is not None and not rotated.passed and rotated.mine is not None:
        sweep = rotated.scenario.sweeps[0]
        x, y, _ = rotated.scenario.pose
        for mistake, ends in (
            ("pose", _ray_ends(0.0, 0.0, 0.0, sweep)),
            ("yaw", _ray_ends(x, y, 0.0, sweep)),
        ):
            if rotated.mine.shape == (inputs_.GRID["x_num"], inputs_.GRID["y_num"]) and (
                _occupied_near(rotated.mine, ends)
            ):
                found.append(("2", HINT_POSE[mistake]))
                break
    return list(dict.fromkeys(found))


def find_mistakes(
    grade_results: list[Result],
    mistake_runs: Mapping[str, Mapping[str, BerkeleyRunCapture]],
    run_names: Mapping[str, str],
) -> list[tuple[str, list[Result]]]:
    """The known mistakes the maps show, each with the failed tests it explains: a mistake is
    named when it explains at least one test and at least half of those its maps differ on.
    A targeted scan's map must equal the mistake's voxel by voxel (as it must equal the
    expected one); a bag's may differ by up to one update step. `run_names` gives the run of
    each targeted scan's and bag's test (by test name)."""
    step = abs(logit(0.7))  # the launch defaults', which the bags keep
    found = []
    for mistake, runs in mistake_runs.items():
        bearing, explained = 0, []
        for result in grade_results:
            if not isinstance(result, ScenarioResult | BagResult):
                continue
            run = runs.get(run_names.get(result.name, ""))
            if result.mine is None or result.right is None or run is None or run.grid is None:
                continue
            slack = step if isinstance(result, BagResult) else 0.0
            if not bears_on(result.right, run.grid, slack):
                continue
            bearing += 1
            if not result.passed and explains(result.mine, result.right, run.grid, slack):
                explained.append(result)
        if explained and 2 * len(explained) >= bearing:
            found.append((mistake, explained))
    return found


def explain(
    results: list[Result],
    reference: RunSource,
    specs: list[RunSpec],
    run_of: Mapping[str, str],
    slot: int = 0,
    *,
    ros: int = 1,
) -> list[str]:
    """The hints of a grading, each added to the details of the failed tests it explains: the
    observations of `find_hints`, and the known mistakes the maps show (their runs asked of
    `reference` only when a targeted scan or a bag failed), which replace the observations on
    the maps when there are any."""
    hints = find_hints(results, ros)
    told: dict[int, dict[str, None]] = {id(r): {} for r in results}
    for result in results:
        if isinstance(result, ParameterResult | OverriddenNamesResult | BagResult) and not (
            result.passed
        ):
            told[id(result)].update((h, None) for cps, h in hints if result.checkpoint in cps)
    if any(not r.passed for r in results if isinstance(r, ScenarioResult | BagResult)):
        mistake_runs = reference.mistake_runs(specs, slot)
        mistakes = find_mistakes(results, mistake_runs, run_of)
        if mistakes:
            # a known mistake explains the maps: the observations on them would only distract
            hints = [(cps, h) for cps, h in hints if "1" in cps]
            kept = {h for _, h in hints}
            for result in results:
                told[id(result)] = {h: None for h in told[id(result)] if h in kept}
        for mistake, explained in mistakes:
            hints.append(("2", MISTAKES[mistake]))
            for result in explained:
                told[id(result)][MISTAKES[mistake]] = None
    for result in results:
        result.detail += "".join(f"\n{h}" for h in told[id(result)])
    return list(dict.fromkeys(h for _, h in hints))
