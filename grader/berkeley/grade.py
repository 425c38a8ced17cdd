"""Grade one Berkeley C106A lab 6 submission: checkpoint 1 (parameters) and checkpoint 2 (the map).

Every run of the submission's node and of the reference's happens in the sandbox
(`grader.berkeley.runs`); the grader reads back numbers and strings only, and decides. A grading
(`grade_berkeley`), in order:
1. the submission's checkpoint 1 runs on the grader's inputs (`BerkeleyInputs`), with its own
   launch file and entry point when it has them, else the course's (`grader.berkeley.launches`);
2. the reference's runs of the targeted scans and the bags (`grader.berkeley.reference`, cached),
   with the values the submission's own launch hands its node, whose times set each of the
   submission's runs' time limit; then, unless checkpoint 1's first run never ended, the
   submission's checkpoint 2 runs, a launch parameter handed under the name the node declares
   for it as well (a misnamed parameter costs checkpoint 1's tests of it, not the maps);
3. checkpoint 1's tests (`grader.berkeley.checkpoint1`: `parameters/*`, ROS 2's `declared/*`,
   ROS 1's `missing/*`) and checkpoint 2's (`grader.berkeley.checkpoint2`: `scan/*`,
   `downsampling`, `bag/*`);
4. the hints (`grader.berkeley.explain`), then each test's role (`grader.roles`, from
   `grader/roles.json`): gating tests decide the checkpoints, advice tests are reported with their
   hints.

The names other modules import from here (the results, the tolerances, the hints, the lab's
names) are those of the modules that define them, re-exported. This module never imports student
code or the reference.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grader.berkeley import scenarios as inputs_
from grader.berkeley.checkpoint1 import (
    MissingResult,
    ParameterResult,
    check_declared,
    check_missing,
    check_overrides,
    check_parameters,
    override_test_names,
    read_aliases,
)
from grader.berkeley.checkpoint2 import (
    BAG_OVERRIDES,
    BAG_TOLERANCE,
    SIGN_TOLERANCE,
    BagResult,
    ScenarioResult,
    bag_name,
    bag_run_name,
    check_bag,
    check_downsampling,
    check_scenario,
    downsampling_band,
)
from grader.berkeley.explain import (
    HINT_CLAMPING,
    HINT_POSE,
    HINT_RESOLUTION,
    explain,
    numpy_lines,
)
from grader.berkeley.lab import (
    EXACT,
    LAB_NAME,
    Result,
    lab_launch,
    launch_parameters,
    logit,
)
from grader.berkeley.launches import CourseLaunch, handed_values, launch_notes, own_launch
from grader.berkeley.reference import BerkeleyReference, RunSource
from grader.berkeley.runs import (
    MODULE_FILE,
    PlanOutcome,
    RunSpec,
    run_berkeley_plan,
)
from grader.berkeley.scenarios import (
    DOWNSAMPLE,
    MISSING_PARAMETERS,
    PARAMETER_OVERRIDES,
    SCENARIO_OVERRIDES,
    SCENARIOS,
)
from grader.capture_validation import BerkeleyRunCapture
from grader.limits import WALL_PER_CPU, replay_seconds
from grader.roles import ADVICE, GATING, Roles, load_roles
from grader.runs import pick_submission_file
from grader.sandbox import Limits
from occugrid.errors import SubmissionError

# what other modules import from here, wherever it is defined
__all__ = [
    "BAG_TOLERANCE",
    "EXACT",
    "HINT_CLAMPING",
    "HINT_POSE",
    "HINT_RESOLUTION",
    "LAB_NAME",
    "SIGN_TOLERANCE",
    "BagResult",
    "BerkeleyGrade",
    "BerkeleyInputs",
    "BerkeleyReference",
    "MissingResult",
    "ParameterResult",
    "Result",
    "RunSpec",
    "ScenarioResult",
    "assign_roles",
    "bag_name",
    "bag_run_name",
    "downsampling_band",
    "find_berkeley_submission",
    "grade_berkeley",
    "launch_parameters",
    "logit",
    "numpy_lines",
]


# -- the grader's own inputs -----------------------------------------------------------------------


class BerkeleyInputs:
    """The grader's bags and launch files (written once per grading session) and its runs, for
    the lab's ROS `ros` form: the same bags, the form's own launch file (ROS 2: demo.launch.xml,
    and no launch files without a parameter). `launch`: the course's launch file (None: the
    kit's), whose names checkpoint 1 checks and which runs a submission without its own; the
    reference's runs (`scenario_specs`, `bag_specs`) always use the kit's, in its names."""

    def __init__(
        self, folder: Path | None = None, *, ros: int = 1, launch: Path | None = None
    ) -> None:
        self.course = CourseLaunch(ros, launch)
        self._tmp = None
        if folder is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="occugrid-berkeley-inputs-")
            folder = Path(self._tmp.name)
        folder.mkdir(parents=True, exist_ok=True)
        self.folder = folder
        self.ros = ros
        self.launch = lab_launch(ros)
        self.parameter_bag = inputs_.write_parameter_bag(folder / "parameters.bag")
        self.scenario_bags = {
            s.name: inputs_.write_scenario_bag(s, folder / f"{s.name}.bag")
            for s in (*SCENARIOS, DOWNSAMPLE)
        }
        self.launch_without = {
            p: inputs_.write_launch_without(
                self.launch, p, folder / f"without_{p.replace('/', '_')}.launch"
            )
            for p in (MISSING_PARAMETERS if ros == 1 else ())
        }

    def parameter_specs(self, own_launch: bool = False) -> list[RunSpec]:
        """Checkpoint 1's runs of a submission, with its own launch file (`own_launch`) or the
        course's. The runs without a parameter first: they end at Initialize, before any
        callback that could hang; with its own launch (ROS 1), the run leaves the parameter
        off the parameter server (the grader never opens the submission's launch file)."""
        bag = self.parameter_bag
        specs = [
            RunSpec(f"without_{p.replace('/', '_')}", bag, launch)
            if not own_launch
            else RunSpec(f"without_{p.replace('/', '_')}", bag, None, without=p)
            for p, launch in self.launch_without.items()
        ]
        launch = None if own_launch else self.course.file
        overrides = self.course.overrides(PARAMETER_OVERRIDES)
        return [
            *specs,
            RunSpec("parameters_defaults", bag, launch),
            RunSpec("parameters_overrides", bag, launch, overrides),
        ]

    def submission_specs(
        self, specs: list[RunSpec], own_launch: bool, aliases: Mapping[str, str]
    ) -> list[RunSpec]:
        """The reference's runs `specs` as a submission's: its own launch file or the course's,
        the overrides in that file's argument names, and `aliases` (ROS 2: a launch
        parameter's value handed under the node's own name as well)."""
        return [
            dataclasses.replace(
                spec,
                launch=None if own_launch else self.course.file,
                overrides=self.course.overrides(spec.overrides),
                aliases=dict(aliases),
            )
            for spec in specs
        ]

    def scenario_specs(self) -> list[RunSpec]:
        return [
            RunSpec(s.name, self.scenario_bags[s.name], self.launch, dict(SCENARIO_OVERRIDES))
            for s in SCENARIOS
        ]

    def downsampling_spec(self) -> RunSpec:
        overrides = dict(inputs_.DOWNSAMPLE_OVERRIDES)
        return RunSpec(DOWNSAMPLE.name, self.scenario_bags[DOWNSAMPLE.name], self.launch, overrides)

    def bag_specs(self, bags: list[Path]) -> list[RunSpec]:
        return [RunSpec(bag_run_name(b), b, self.launch, dict(BAG_OVERRIDES)) for b in bags]


# -- the submission -----------------------------------------------------------------------------


def find_berkeley_submission(path: Path, ros: int = 1) -> Path:
    """The solution to run: the lab's package folder (or the folder holding its
    occupancy_grid_2d.py; ROS 2: the ament_python package holding `mapping/` with it), or one
    .py file used as occupancy_grid_2d.py."""
    if path.is_file():
        if path.suffix != ".py":
            msg = f"{path}: a Berkeley submission is occupancy_grid_2d.py or the mapping package"
            raise SubmissionError(msg)
        return path
    if not path.is_dir():
        msg = f"{path}: no such submission file or folder"
        raise SubmissionError(msg)
    found = sorted(
        p
        for p in path.rglob(MODULE_FILE)
        if "__MACOSX" not in p.parts and not any(part.startswith(".") for part in p.parts[-4:])
    )
    module = pick_submission_file(path, MODULE_FILE, found)
    if module in found:
        package = module.parent.parent
        ros2_package = ros == 2 and any(
            (package / f).is_file() for f in ("package.xml", "setup.py")
        )
        return package if module.parent.name == "src" or ros2_package else module.parent
    return module


@dataclass
class ReplayRun:
    """One run of checkpoint 2 (a targeted scan or a bag) of the submission beside the
    reference's, as the replay viewer shows it: `name` is the scan's name or the bag's as the
    report uses it, `test` the result's name, `exact` True for a targeted scan (compared within
    EXACT) and False for a bag (within one update step), `bounds` the grid's x and y bounds."""

    name: str
    test: str
    bag: Path
    mine: BerkeleyRunCapture | None
    right: BerkeleyRunCapture | None
    problem: str
    exact: bool
    bounds: tuple[float, float, float, float]


def replay_runs(
    results: list[Result],
    *,
    run_of: Mapping[str, str],
    specs: Mapping[str, RunSpec],
    runs: Mapping[str, BerkeleyRunCapture],
    right: Mapping[str, BerkeleyRunCapture],
    problems: Mapping[str, str],
) -> list[ReplayRun]:
    """The targeted scans' and the bags' runs of a grading, beside the reference's."""
    grid = inputs_.GRID
    scan_bounds = (grid["x_min"], grid["x_max"], grid["y_min"], grid["y_max"])
    found = []
    for result in results:
        name = run_of.get(result.name)
        if name is None or not isinstance(result, ScenarioResult | BagResult):
            continue
        exact = isinstance(result, ScenarioResult)
        found.append(
            ReplayRun(
                name=result.scenario.name if isinstance(result, ScenarioResult) else result.bag,
                test=result.name,
                bag=specs[name].bag,
                mine=runs.get(name),
                right=right.get(name),
                problem=problems.get(name, ""),
                exact=exact,
                bounds=scan_bounds if exact else result.bounds,  # type: ignore[union-attr]
            )
        )
    return found


@dataclass
class BerkeleyGrade:
    """The verdict of one submission: every test, the hints, how it was run."""

    submission: Path
    results: list[Result]
    hints: list[str]
    tolerance: float
    sign_tolerance: float
    isolation: str
    isolation_note: str
    callback_seconds: float = 0.0
    compared_with: str = "reference"  # whose maps the bags' maps were compared with
    ros: int = 1  # the lab's form the submission was graded in
    # what the report says once about how it ran: its own launch file, defaults it changes,
    # the names its node declares that checkpoint 2 handed the launch's values under
    notes: list[str] = dataclasses.field(default_factory=list)
    # checkpoint 2's targeted scans and bags, each run beside the reference's (the viewers')
    replays: list[ReplayRun] = dataclasses.field(default_factory=list)
    # the grader's inputs, kept while the grade is: the replays' targeted scans are its bags
    inputs: BerkeleyInputs | None = None

    @property
    def checkpoints(self) -> dict[str, bool]:
        verdict = {}
        for checkpoint in ("1", "2"):
            mine = [r for r in self.results if r.checkpoint == checkpoint]
            verdict[checkpoint] = bool(mine) and all(r.passed for r in mine if r.role == GATING)
        return verdict

    def of(self, kind: type) -> list[Any]:
        return [r for r in self.results if isinstance(r, kind)]


# -- grading ------------------------------------------------------------------------------------


def assign_roles(results: list[Result], roles: Roles) -> None:
    """Give each test its role and points; say so in an advice test's detail."""
    bags_pass = all(r.passed for r in results if isinstance(r, BagResult))
    for result in results:
        role = roles.of("berkeley", result.test_id)
        result.role, result.points = role.role, float(role.points)
        if (
            isinstance(result, ScenarioResult)
            and role.missed_voxels is not None
            and result.only_missed_voxels
            and bags_pass
        ):
            result.role = role.missed_voxels
            if result.role == ADVICE:
                result.detail += (
                    "\nAdvice, not counted: your walk only missed voxels the ray passes (every "
                    "voxel it updated is right) and your bags' maps are within tolerance. Steps "
                    "of at most half a voxel find the voxels a ray clips at a corner."
                )
        elif result.role == ADVICE and not result.passed:
            result.detail += "\nAdvice, not counted for the checkpoint" + (
                f": {role.why}." if role.why else "."
            )


def grade_berkeley(
    submission: Path,
    bags: list[Path],
    reference: RunSource,
    inputs: BerkeleyInputs,
    *,
    tolerance: float = BAG_TOLERANCE,
    sign_tolerance: float = SIGN_TOLERANCE,
    hidden: frozenset[str] = frozenset(),
    limits: Limits | None = None,
    slot: int = 0,
    workdir: Path | None = None,
    roles: Roles | None = None,
) -> BerkeleyGrade:
    """Run the submission's node in the sandbox for both checkpoints and grade every test, each
    in the role `roles` (default: the kit's, `grader/roles.json`) gives it. The submission is
    run in the lab's form of `inputs.ros`; `reference` must be of the same form."""
    ros = inputs.ros
    solution = find_berkeley_submission(submission, ros)
    roles = roles or load_roles()
    limits = limits or Limits()
    own = own_launch(solution, ros)
    course = inputs.course
    results: list[Result] = []
    with tempfile.TemporaryDirectory(prefix="occugrid-grade-", dir=workdir) as tmp:
        first = run_berkeley_plan(
            solution,
            inputs.parameter_specs(own is not None),
            Path(tmp) / "checkpoint1",
            limits=limits,
            slot=slot,
            ros=ros,
        )
        handed = handed_values(first.runs, course) if own is not None else None
        scenario_specs = inputs.scenario_specs()
        bag_specs = inputs.bag_specs(bags)
        if handed is not None:  # the reference runs with what the submission's launch hands
            scenario_specs = [handed.reference_spec(s) for s in scenario_specs]
            bag_specs = [handed.reference_spec(s) for s in bag_specs]
        right = reference.runs(scenario_specs + bag_specs, slot)
        # each run's time limit follows from the reference's time on it
        allowed = {
            name: min(
                limits.wall_seconds, WALL_PER_CPU * replay_seconds(limits, run.callback_seconds)
            )
            for name, run in right.items()
        }
        defaults_run = first.runs.get("parameters_defaults")
        declared = []
        if ros == 2:
            declared = check_declared(
                defaults_run,
                first.problems.get("parameters_defaults", ""),
                course=course,
                values=handed.under({}) if handed is not None else None,
            )
        # a name the node declares for one the launch passes is checkpoint 1's to count: the
        # maps are measured with the value handed under the node's name as well
        aliases = {own_name: r.parameter for r in declared if (own_name := r.declared_as)}
        if ros == 1:
            aliases = read_aliases(defaults_run)
        specs = inputs.submission_specs(
            [*scenario_specs, inputs.downsampling_spec(), *bag_specs], own is not None, aliases
        )
        if first.runs:
            second = run_berkeley_plan(
                solution,
                specs,
                Path(tmp) / "checkpoint2",
                limits=limits,
                slot=slot,
                run_seconds=allowed,
                ros=ros,
            )
        else:  # it hung or died before its first run ended: checkpoint 2 would go the same way
            why = next(iter(first.problems.values()), "").splitlines()[0]
            stopped = f"not run: checkpoint 1's first run stopped ({why})"
            second = PlanOutcome({}, {spec.name: stopped for spec in specs}, first.sandbox)
    runs = {**first.runs, **second.runs}
    problems = {**first.problems, **second.problems}

    def get(name: str) -> tuple[BerkeleyRunCapture | None, str]:
        return runs.get(name), problems.get(name, "")

    results.append(
        check_parameters(
            "Checkpoint 1: parameters with the launch file's defaults",
            {},
            *get("parameters_defaults"),
            ros=ros,
            course=course,
            values=handed.under({}) if handed is not None else None,
        )
    )
    results += check_overrides(
        override_test_names(PARAMETER_OVERRIDES, course),
        dict(PARAMETER_OVERRIDES),
        *get("parameters_overrides"),
        ros=ros,
        course=course,
    )
    results += declared
    for parameter in inputs.launch_without:
        results.append(check_missing(parameter, *get(f"without_{parameter.replace('/', '_')}")))
    basis = None
    run_of: dict[str, str] = {}  # the run of each targeted scan's and bag's test
    for scenario in SCENARIOS:
        done = check_scenario(scenario, *get(scenario.name), right[scenario.name], basis)
        run_of[done.name] = scenario.name
        basis = basis or done
        results.append(done)
    results.append(check_downsampling(*get(DOWNSAMPLE.name), basis))
    for bag, spec in zip(bags, bag_specs, strict=True):
        run, problem = get(spec.name)
        compared = check_bag(
            bag,
            run=run,
            problem=problem,
            right=right[spec.name],
            tolerance=tolerance,
            sign_tolerance=sign_tolerance,
            hidden=bag_name(bag) in hidden,
            compared_with=reference.compared_with,
            ros=ros,
        )
        run_of[compared.name] = spec.name
        results.append(compared)
    hints = explain(results, reference, scenario_specs + bag_specs, run_of, slot, ros=ros)
    assign_roles(results, roles)
    callback = sum(r.callback_seconds for r in second.runs.values())
    return BerkeleyGrade(
        submission=solution,
        results=results,
        hints=hints + numpy_lines(runs.values()),
        tolerance=tolerance,
        sign_tolerance=sign_tolerance,
        isolation=second.sandbox.isolation,
        isolation_note=second.sandbox.isolation_note,
        callback_seconds=callback,
        compared_with=reference.compared_with,
        ros=ros,
        notes=launch_notes(solution, own, handed, aliases, ros),
        replays=replay_runs(
            results,
            run_of=run_of,
            specs={s.name: s for s in specs},
            runs=runs,
            right=right,
            problems=problems,
        ),
        inputs=inputs,
    )
