"""Grade one Berkeley C106A lab 6 submission: checkpoint 1 (parameters) and checkpoint 2 (the map).

Every run of the submission's node and of the reference's happens in the sandbox
(`grader.berkeley.runs`); the grader reads back numbers and strings only, and decides here.

Checkpoint 1, on a tiny bag (`grader.berkeley.scenarios`), with the lab's own demo.launch:
- with the launch file's defaults, and again with every arg overridden on the command line
  (`PARAMETER_OVERRIDES`), `Initialize()` returns True and every attribute of the lab's table
  holds the value the grader computes from the launch file itself: the numbers as numbers
  (`_x_num`, `_y_num` integers), `_x_res = (x_max - x_min) / x_num`, the four update values as
  log-odds `log(p / (1 - p))`, topics and frames as strings; the node handles the scans of its
  sensor topic (2 on /scan, 3 on /scan_alt), publishes its map on its vis topic, and its `_map`
  has the shape (x_num, y_num);
- with each of `MISSING_PARAMETERS` left out of the launch file, `Initialize()` returns False
  (it neither raises nor returns True); advice by default (`grader/roles.json`: the course's
  checkoff does not ask it), so these tests do not decide the checkpoint.

Checkpoint 1 of the ROS 2 form (rclpy, `BerkeleyInputs(ros=2)`), with the lab's
demo.launch.xml: the same two runs (`parameters/defaults`, `parameters/overrides`; the
"initialize" is the class's `load_parameters`, which must return True), and, from the defaults'
run, one test per parameter the launch passes (`declared/NAME`, e.g. `declared/x/num`): the node
declared it. rclpy silently ignores a launch parameter the node never declared and runs on the
declared default (the commonest real mistake), so the failure names the launch's name and the
node's: the declared name the launch never set that reads like it (`launch_name_match`: the
same words, in any order, plural or not) or that holds the value the attribute got. The ROS 1
form's `missing/*` tests have no ROS 2 meaning (rclpy gives an undeclared name nothing to miss
and a declared one its default) and are not run.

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

Each test has a role (`grader.roles`): gating tests decide the checkpoints, advice tests are
reported with their hints. Hints come from the results themselves (`find_hints`) and from the
known mistakes' runs (`grader.berkeley.hints`, `find_mistakes`), asked for only when a targeted
scan or a bag failed.

The bag tolerance, measured (lab_room.bag, lab_room_nodrift.bag, bags of seeds 7 and 8812, a 10 s
and a 20 s drive, at 25 x 25 and at 50 x 50 and 40 x 40 voxels): the handout's walk
(`tests/submissions/berkeley/perray_walk.py`, numpy.arange steps of a quarter voxel) and the same
walk with steps of 0.05, 0.1 and 0.5 voxels differ from the reference's exact traversal by more
than one step on at most 8.5 % of the touched voxels (0.5-voxel steps on lab_room_nodrift.bag;
quarter-voxel steps: at most 5.9 %), and in sign on at most 5.9 % (quarter steps: 3.4 %). The
typical bugs differ by more than one step on at least 18.4 % (not once per ray, 40 x 40 voxels;
25 x 25: at least 23.0 %), resolution (max - min) / (num - 1) 27.8 %, pose ignored 42 %, no
clamping 98 %; in sign the bugs other than no clamping differ on at least 14.7 %.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import tempfile
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

import occugrid
from grader.berkeley import scenarios as inputs_
from grader.berkeley.hints import (
    HINT_LOG_ODDS,
    HINT_ONCE_PER_RAY,
    MISTAKES,
    bears_on,
    explains,
    mistake_package,
)
from grader.berkeley.runs import (
    MODULE_FILE,
    PlanOutcome,
    RunSpec,
    copy_run,
    run_berkeley_plan,
)
from grader.berkeley.scenarios import (
    DOWNSAMPLE,
    MISSING_PARAMETERS,
    PARAMETER_BAG_SCANS,
    PARAMETER_OVERRIDES,
    SCENARIO_OVERRIDES,
    SCENARIOS,
    Scenario,
)
from grader.capture_validation import BerkeleyRunCapture, ReportedValue, load_berkeley_run
from grader.limits import WALL_PER_CPU, replay_seconds
from grader.roles import ADVICE, GATING, Roles, load_roles
from grader.runs import pick_submission_file, tree_digest
from grader.sandbox import Limits
from occugrid import paths
from occugrid import sandbox_capture as child
from occugrid.errors import SubmissionError
from occugrid.numpy_compat import describe
from occugrid.ros import node
from occugrid.ros.launch import load_launch
from occugrid.ros.launch_ros2 import load_launch_ros2
from occugrid.sandbox_capture import BERKELEY_ATTRIBUTES

BAG_TOLERANCE = 0.12
SIGN_TOLERANCE = 0.10
EXACT = 1e-9
DOWNSAMPLE_ALPHA = 0.001
BAG_OVERRIDES = {"random_downsample": "1.0"}
MAX_ROWS = 14  # voxels listed per targeted scan


# -- what the parameters must be ----------------------------------------------------------------


@dataclass(frozen=True)
class Expected:
    """The value an attribute must hold after Initialize, and where it comes from."""

    attribute: str
    source: str
    kind: str  # "int", "number" or "str"
    value: Any
    parameter: str | None = None  # the launch parameter it is read from (None: derived)

    def show(self) -> str:
        return repr(self.value) if self.kind != "number" else f"{self.value:.6g}"


def logit(p: float) -> float:
    return math.log(p / (1.0 - p))


LAB_NAME = {1: "berkeley", 2: "berkeley_ros2"}  # the kit's name of each ROS form of the lab
LAUNCH_FILE = {1: "demo.launch", 2: "demo.launch.xml"}
# what the lab's class calls the method that loads the parameters, and the scan callback
INITIALIZE = {1: "Initialize()", 2: "load_parameters()"}
CALLBACK = {1: "SensorCallback", 2: "sensor_callback"}


def lab_package(ros: int = 1) -> Path:
    return paths.template_solution(LAB_NAME[ros])


def lab_launch(ros: int = 1) -> Path:
    return lab_package(ros) / "launch" / LAUNCH_FILE[ros]


def launch_parameters(overrides: Mapping[str, str] | None = None, ros: int = 1) -> dict[str, Any]:
    """The mapper node's (private) parameters (`x/num` -> 25) as the lab's launch file of ROS
    `ros` sets them."""
    packages = {"mapping": lab_package(ros)}
    if ros == 2:
        nodes = load_launch_ros2(lab_launch(2), dict(overrides or {}), packages).nodes
        return dict(next(n for n in nodes if n.package == "mapping").parameters)
    config = load_launch(lab_launch(), overrides, packages=packages)
    mapper = next(n for n in config.nodes if n.type == "mapping_node.py")
    prefix = node.canonicalize(mapper.name) + "/"
    return {k[len(prefix) :]: v for k, v in config.params.items() if k.startswith(prefix)}


def expected_parameters(overrides: Mapping[str, str] | None = None, ros: int = 1) -> list[Expected]:
    """The lab's table of attributes, with the values the launch file (and `overrides`) give;
    the sources name ROS 1's private parameters (`~x/num`), ROS 2's as declared (`x/num`)."""
    p = launch_parameters(overrides, ros)
    t = "~" if ros == 1 else ""
    table = [
        Expected(
            "_random_downsample",
            f"{t}random_downsample",
            "number",
            float(p["random_downsample"]),
            "random_downsample",
        )
    ]
    for axis in ("x", "y"):
        num, low, high = int(p[f"{axis}/num"]), float(p[f"{axis}/min"]), float(p[f"{axis}/max"])
        table += [
            Expected(f"_{axis}_num", f"{t}{axis}/num", "int", num, f"{axis}/num"),
            Expected(f"_{axis}_min", f"{t}{axis}/min", "number", low, f"{axis}/min"),
            Expected(f"_{axis}_max", f"{t}{axis}/max", "number", high, f"{axis}/max"),
            Expected(
                f"_{axis}_res",
                f"({t}{axis}/max - {t}{axis}/min) / {t}{axis}/num",
                "number",
                (high - low) / num,
            ),
        ]
    for attribute, key in (
        ("_occupied_update", "update/occupied"),
        ("_occupied_threshold", "update/occupied_threshold"),
        ("_free_update", "update/free"),
        ("_free_threshold", "update/free_threshold"),
    ):
        table.append(Expected(attribute, f"logit({t}{key})", "number", logit(float(p[key])), key))
    for attribute, key in (
        ("_sensor_topic", "topics/sensor"),
        ("_vis_topic", "topics/vis"),
        ("_sensor_frame", "frames/sensor"),
        ("_fixed_frame", "frames/fixed"),
    ):
        table.append(Expected(attribute, f"{t}{key}", "str", str(p[key]), key))
    assert tuple(e.attribute for e in table) == BERKELEY_ATTRIBUTES
    return table


def attribute_problem(expected: Expected, got: ReportedValue | None) -> str:
    """Why the reported value is wrong (empty when it is right)."""
    if got is None:
        return "not set"
    if expected.kind == "str":
        if got.kind != "str":
            return f"a {got.pytype}, expected a string"
        return "" if got.value == expected.value else "another value"
    if not got.is_number:
        return f"a {got.pytype}, expected a number"
    if expected.kind == "int" and got.kind != "int":
        return f"a {got.pytype}, expected an integer (np.zeros((x_num, y_num)) needs one)"
    close = math.isclose(float(got.value), float(expected.value), rel_tol=1e-9, abs_tol=1e-12)
    return "" if close else "another value"


# -- results ------------------------------------------------------------------------------------


@dataclass(kw_only=True)
class Result:
    """One test of the grade: its checkpoint, name, verdict and what the student reads."""

    checkpoint: str
    name: str
    passed: bool
    detail: str
    hidden: bool = False
    role: str = GATING  # grader.roles: gating counts for the checkpoint, advice does not
    points: float = 1.0

    @property
    def test_id(self) -> str:
        """The name the roles file knows the test by."""
        raise NotImplementedError


@dataclass
class ParameterRow:
    expected: Expected
    got: ReportedValue | None
    problem: str


@dataclass(kw_only=True)
class ParameterResult(Result):
    """A run with all parameters set: the attribute table and how the node used it."""

    overrides: dict[str, str]
    rows: list[ParameterRow] = field(default_factory=list)
    ros: int = 1

    @property
    def test_id(self) -> str:
        return "parameters/overrides" if self.overrides else "parameters/defaults"


@dataclass(kw_only=True)
class DeclaredResult(Result):
    """ROS 2: the node declared a parameter the launch passes (else rclpy ignored it)."""

    parameter: str
    declared_as: str | None = None  # the node's own name for it, when one reads like it

    @property
    def test_id(self) -> str:
        return f"declared/{self.parameter}"


@dataclass(kw_only=True)
class MissingResult(Result):
    parameter: str

    @property
    def test_id(self) -> str:
        return f"missing/{self.parameter}"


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

    @property
    def checkpoints(self) -> dict[str, bool]:
        verdict = {}
        for checkpoint in ("1", "2"):
            mine = [r for r in self.results if r.checkpoint == checkpoint]
            verdict[checkpoint] = bool(mine) and all(r.passed for r in mine if r.role == GATING)
        return verdict

    def of(self, kind: type) -> list[Any]:
        return [r for r in self.results if isinstance(r, kind)]


# -- the grader's own inputs and the reference's runs -------------------------------------------


class BerkeleyInputs:
    """The grader's bags and launch files (written once per grading session) and its runs, for
    the lab's ROS `ros` form: the same bags, the form's own launch file (ROS 2: demo.launch.xml,
    and no launch files without a parameter)."""

    def __init__(self, folder: Path | None = None, *, ros: int = 1) -> None:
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

    def parameter_specs(self) -> list[RunSpec]:
        """The runs without a parameter first: they end at Initialize, before any callback that
        could hang."""
        bag = self.parameter_bag
        specs = [
            RunSpec(f"without_{p.replace('/', '_')}", bag, launch)
            for p, launch in self.launch_without.items()
        ]
        return [
            *specs,
            RunSpec("parameters_defaults", bag, self.launch),
            RunSpec("parameters_overrides", bag, self.launch, dict(PARAMETER_OVERRIDES)),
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


def bag_name(bag: Path) -> str:
    return bag.stem if bag.is_file() else bag.name


def bag_run_name(bag: Path) -> str:
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in bag_name(bag))
    return f"bag_{safe}"


class RunSource(Protocol):
    """Where checkpoint 2's expected maps come from: the reference's runs, or (the students'
    self-check) the shipped correct maps."""

    compared_with: str  # how the results name them: "reference", "correct map"

    def runs(self, specs: list[RunSpec], slot: int = 0) -> dict[str, BerkeleyRunCapture]: ...

    def mistake_runs(
        self, specs: list[RunSpec], slot: int = 0
    ) -> dict[str, dict[str, BerkeleyRunCapture]]:
        """The known mistakes' runs (`grader.berkeley.hints.MISTAKES`), by mistake and run name;
        a mistake or a run that is not to be had is left out (its hint is not given)."""
        ...


class BerkeleyReference:
    """The reference's runs, each done once and cached on disk under a key of the reference, the
    kit's runners and the run (bag, launch file, overrides, seed). `ros`: the lab's form the
    reference is written in (the ROS 2 reference: reference_solution/berkeley_ros2/mapping);
    `mistakes_of`: the ROS 1 reference the known mistakes subclass (default: `reference` for
    ROS 1, the kit's ROS 1 reference for ROS 2)."""

    compared_with = "reference"

    def __init__(
        self,
        reference: Path,
        cache_dir: Path | None,
        limits: Limits,
        *,
        ros: int = 1,
        mistakes_of: Path | None = None,
    ) -> None:
        self.reference = reference
        self.limits = limits
        self.ros = ros
        self.mistakes_of = mistakes_of
        self._tmp = None
        if cache_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="occugrid-berkeley-ref-")
            cache_dir = Path(self._tmp.name)
        cache_dir.mkdir(parents=True, exist_ok=True)
        self.cache_dir = cache_dir
        self._memo: dict[str, BerkeleyRunCapture] = {}
        self._lock = threading.Lock()  # grade-all's workers share one cache
        from occugrid.assignments import berkeley as runner  # noqa: PLC0415
        from occugrid.assignments import berkeley_ros2 as runner_ros2  # noqa: PLC0415

        parts = [tree_digest(reference), occugrid.__version__, str(ros)]
        parts += [tree_digest(Path(m.__file__ or "")) for m in (child, runner, runner_ros2)]
        self._salt = hashlib.sha256("\n".join(parts).encode()).hexdigest()[:12]
        self._mistakes: dict[str, BerkeleyReference] | None = None

    def mistake_runs(
        self, specs: list[RunSpec], slot: int = 0
    ) -> dict[str, dict[str, BerkeleyRunCapture]]:
        """Each known mistake's runs, made (once, cached beside the reference's) by a package
        of the mistake's class over this reference's module (in a temporary folder). The
        mistakes are ROS 1 nodes: for a ROS 2 reference they subclass the kit's ROS 1 reference
        and run the same bags and overrides with the ROS 1 lab's launch file."""
        if self.ros == 2:
            specs = [dataclasses.replace(spec, launch=lab_launch(1)) for spec in specs]
        with self._lock:
            if self._mistakes is None:
                from occugrid.assignments.berkeley import resolve_package  # noqa: PLC0415

                ros1_reference = self.mistakes_of or (
                    self.reference if self.ros == 1 else paths.reference_solution("berkeley")
                )
                module = resolve_package(ros1_reference).module
                # the packages hold copies of the reference: not in the cache, which an
                # autograder zip ships; their runs' keys depend on their bytes, not their place
                self._packages = tempfile.TemporaryDirectory(prefix="occugrid-mistakes-")
                folder = Path(self._packages.name)
                self._mistakes = {
                    name: BerkeleyReference(
                        mistake_package(module, name, folder / name), self.cache_dir, self.limits
                    )
                    for name in MISTAKES
                }
        found = {}
        for name, runs in self._mistakes.items():
            try:
                found[name] = runs.runs(specs, slot)
            except SubmissionError:
                continue  # a hint is a courtesy: a mistake that cannot run gives none
        return found

    def runs(self, specs: list[RunSpec], slot: int = 0) -> dict[str, BerkeleyRunCapture]:
        with self._lock:
            found: dict[str, BerkeleyRunCapture] = {}
            todo: list[tuple[RunSpec, Path]] = []
            for spec in specs:
                key = f"berkeley-{self._salt}-{spec.key()}"
                folder = self.cache_dir / key
                if key in self._memo:
                    found[spec.name] = self._memo[key]
                elif (folder / "complete").exists():
                    found[spec.name] = self._memo[key] = load_berkeley_run(
                        folder, BERKELEY_ATTRIBUTES
                    )
                else:
                    todo.append((spec, folder))
            if todo:
                with tempfile.TemporaryDirectory(prefix=".run-", dir=self.cache_dir) as tmp:
                    outcome = run_berkeley_plan(
                        self.reference,
                        [s for s, _ in todo],
                        Path(tmp),
                        limits=self.limits,
                        slot=slot,
                        ros=self.ros,
                    )
                    for spec, folder in todo:
                        run = outcome.runs.get(spec.name)
                        if run is None or run.failure or run.grid is None:
                            why = outcome.problems.get(spec.name) or (run.message if run else "")
                            msg = f"the reference failed on {spec.name}: {why or 'no map'}"
                            raise SubmissionError(msg)
                        copy_run(Path(tmp) / spec.name, folder)
                        found[spec.name] = self._memo[folder.name] = run
            return found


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


# -- checkpoint 1 -------------------------------------------------------------------------------


def _initialize_story(run: BerkeleyRunCapture) -> str:
    """How Initialize (ROS 2: load_parameters) ended, in a sentence."""
    method = INITIALIZE[run.ros]
    if not run.initialize_called:
        return f"{method} never ran: {_first_line(run.message) or 'the node stopped first'}"
    if run.initialize_raised is not None:
        return f"{method} raised {run.initialize_raised}"
    result = run.initialize_result
    return f"{method} returned {result.show() if result else 'nothing'}"


def _returned(run: BerkeleyRunCapture, value: bool) -> bool:
    result = run.initialize_result
    return (
        run.initialize_called
        and run.initialize_raised is None
        and result is not None
        and result.kind == "bool"
        and result.value is value
    )


def _first_line(text: str) -> str:
    return text.strip().splitlines()[0] if text.strip() else ""


def check_parameters(
    name: str,
    overrides: dict[str, str],
    run: BerkeleyRunCapture | None,
    problem: str,
    ros: int = 1,
) -> ParameterResult:
    """Initialize() (ROS 2: load_parameters()) True, every attribute right, the node on its
    topics, the map's shape."""
    expected = expected_parameters(overrides, ros)
    method, callback = INITIALIZE[ros], CALLBACK[ros]
    result = ParameterResult(
        checkpoint="1", name=name, passed=False, detail="", overrides=overrides, ros=ros
    )
    if run is None:
        result.detail = f"The run gave nothing to check: {problem}"
        return result
    lines: list[str] = []
    if not _returned(run, True):
        lines.append(f"{_initialize_story(run)}, expected True.")
        if run.failure and run.initialize_called and run.initialize_raised is None:
            lines.append(_first_line(run.message))
    for exp in expected:
        got = run.attributes.get(exp.attribute)
        why = attribute_problem(exp, got) if run.initialize_called else "not set"
        result.rows.append(ParameterRow(exp, got, why))
        if why and run.initialize_called:
            shown = got.show() if got is not None else "not set"
            lines.append(
                f"self.{exp.attribute} = {shown}: expected {exp.show()} ({exp.source})"
                + ("" if why in ("another value", "not set") else f": {why}")
            )
    params = {e.attribute: e.value for e in expected}
    if run.initialize_called and run.initialize_raised is None and _returned(run, True):
        topic = params["_sensor_topic"]
        scans = PARAMETER_BAG_SCANS.get(topic, 0)
        if run.scans != scans:
            lines.append(
                f"{callback} ran {run.scans} times; the bag has {scans} scans on "
                f"{topic}, the sensor topic: subscribe to self._sensor_topic."
            )
        vis = params["_vis_topic"]
        if run.marker_topic is not None and run.marker_topic != vis:
            lines.append(
                f"The map was published on {run.marker_topic}, expected {vis}: publish "
                "on self._vis_topic."
            )
        shape = (params["_x_num"], params["_y_num"])
        if run.grid is None:
            lines.append(f"{'Initialize()' if ros == 1 else '__init__'} made no self._map.")
        elif run.grid.shape != shape:
            lines.append(
                f"self._map has shape {run.grid.shape}, expected {shape}: np.zeros((x_num, y_num))."
            )
    result.passed = not lines
    if result.passed:
        result.detail = (
            f"{method} returned True; all {len(expected)} attributes hold the expected "
            "values; the node handled its sensor topic's scans and built a map of shape "
            f"({params['_x_num']}, {params['_y_num']})."
        )
    else:
        result.detail = "\n".join(lines)
    return result


_NAME_FILLERS = {"param", "params", "parameter", "arg", "args"}


def _name_words(name: str) -> frozenset[str]:
    """The words of a parameter's name, singular, without filler: `topics/sensor`,
    `sensor_topic` and `topic/sensor` read alike, as do `x/num`, `x_num` and `x_num_param`."""
    words = (w for w in re.split(r"[^a-z0-9]+", name.lower()) if w and w not in _NAME_FILLERS)
    return frozenset(w[:-1] if len(w) > 3 and w.endswith("s") else w for w in words)


def launch_name_match(
    parameter: str,
    attribute: ReportedValue | None,
    unset: Mapping[str, ReportedValue],
) -> str | None:
    """The node's declared name (of those the launch never set, `unset`: name -> the value it
    got) that stands for the launch's `parameter`: the one whose words are the parameter's;
    else the only one holding the value the parameter's attribute got; None when none does."""
    words = _name_words(parameter)
    alike = [name for name in unset if _name_words(name) == words]
    if alike:
        return alike[0]
    if attribute is None or attribute.kind not in ("int", "float", "str"):
        return None
    same = [name for name, value in unset.items() if value.value == attribute.value]
    return same[0] if len(same) == 1 else None


def check_declared(
    run: BerkeleyRunCapture | None, problem: str, overrides: Mapping[str, str] | None = None
) -> list[DeclaredResult]:
    """ROS 2: one test per parameter the lab's launch file passes, from the run with its
    `overrides`: the node declared it (rclpy ignores a launch parameter that is not declared)."""
    launch = launch_parameters(overrides, 2)
    attribute_of = {e.parameter: e.attribute for e in expected_parameters(overrides, 2)}
    results = []
    for parameter, value in launch.items():
        result = DeclaredResult(
            checkpoint="1",
            name=f"Checkpoint 1: the node declares '{parameter}'",
            passed=False,
            detail="",
            parameter=parameter,
        )
        results.append(result)
        if run is None:
            result.detail = f"The run gave nothing to check: {problem}"
            continue
        if parameter in run.declared:
            got, kind = run.declared[parameter]
            result.passed = True
            result.detail = (
                f"The node declares '{parameter}' ({kind}) and got the launch file's {got.show()}."
            )
            continue
        unset = {n: run.declared[n][0] for n in run.unset if n in run.declared}
        attribute = attribute_of.get(parameter)
        got = run.attributes.get(attribute) if attribute else None
        own = launch_name_match(parameter, got, unset)
        result.declared_as = own
        if own is not None:
            default = unset[own].show()
            result.detail = (
                f"The launch file passes '{parameter}' ({value!r}) but the node declares "
                f"'{own}' (default {default}): rclpy ignores '{parameter}' and the node ran "
                f"with {default}; declare '{parameter}'."
            )
        else:
            listed = ", ".join(f"'{n}'" for n in list(unset)[:6]) or "none"
            result.detail = (
                f"The launch file passes '{parameter}' ({value!r}) but the node declares no "
                f"parameter of that name, nor one like it (declared and not set by the launch: "
                f"{listed}): rclpy ignores '{parameter}'; declare it, "
                f"self.declare_parameter('{parameter}', {value!r})."
            )
    return results


def check_missing(parameter: str, run: BerkeleyRunCapture | None, problem: str) -> MissingResult:
    """Initialize() returns False, without raising, when `parameter` is not set."""
    name = f"Checkpoint 1: Initialize() returns False without ~{parameter}"
    result = MissingResult(checkpoint="1", name=name, passed=False, detail="", parameter=parameter)
    if run is None:
        result.detail = f"The run gave nothing to check: {problem}"
    elif _returned(run, False):
        result.passed = True
        result.detail = f"Initialize() returned False when ~{parameter} was not set."
    elif run.initialize_raised is not None:
        result.detail = (
            f"{_initialize_story(run)} when ~{parameter} was not set: check "
            f"rospy.has_param('~{parameter}') first and return False when it is missing."
        )
    elif _returned(run, True):
        result.detail = (
            f"Initialize() returned True although ~{parameter} was not set: LoadParameters "
            f"must return False when rospy.has_param('~{parameter}') is False (no default "
            "value of your own)."
        )
    else:
        result.detail = f"{_initialize_story(run)} when ~{parameter} was not set, expected False."
    return result


# -- checkpoint 2 -------------------------------------------------------------------------------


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
        return f"The node built no map: {_first_line(run.message) or _initialize_story(run)}"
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
        why = problem if run is None else _first_line(run.message) or "the node built no map"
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
    mine, ref = run.grid, right.grid
    step = max(abs(defaults["_occupied_update"]), abs(defaults["_free_update"]))
    touched = (mine != 0) | (ref != 0) | np.isnan(mine)
    with np.errstate(invalid="ignore"):
        gap = np.where(np.isnan(mine), np.inf, np.abs(mine - ref))
        sign = np.sign(np.round(np.nan_to_num(mine, nan=np.inf), 9)) != np.sign(np.round(ref, 9))
    high, low = defaults["_occupied_threshold"], defaults["_free_threshold"]
    result.touched = int(touched.sum())
    result.beyond_step = int((gap > step + EXACT).sum())
    result.other_sign = int((sign & touched).sum())
    result.outside_thresholds = int(((mine > high + EXACT) | (mine < low - EXACT)).sum())
    n = max(result.touched, 1)
    far, signs = result.beyond_step / n, result.other_sign / n
    result.passed = far <= tolerance and signs <= sign_tolerance and not result.outside_thresholds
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


# -- hints --------------------------------------------------------------------------------------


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
        if isinstance(result, ParameterResult | BagResult) and not result.passed:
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


# -- grading ------------------------------------------------------------------------------------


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
    scenario_specs = inputs.scenario_specs()
    bag_specs = inputs.bag_specs(bags)
    right = reference.runs(scenario_specs + bag_specs, slot)
    # each run's time limit follows from the reference's time on it
    allowed = {
        name: min(limits.wall_seconds, WALL_PER_CPU * replay_seconds(limits, run.callback_seconds))
        for name, run in right.items()
    }
    results: list[Result] = []
    with tempfile.TemporaryDirectory(prefix="occugrid-grade-", dir=workdir) as tmp:
        first = run_berkeley_plan(
            solution,
            inputs.parameter_specs(),
            Path(tmp) / "checkpoint1",
            limits=limits,
            slot=slot,
            ros=ros,
        )
        specs = [*scenario_specs, inputs.downsampling_spec(), *bag_specs]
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
        )
    )
    listed = " ".join(f"{k}:={v}" for k, v in PARAMETER_OVERRIDES.items())
    results.append(
        check_parameters(
            f"Checkpoint 1: parameters under overrides ({listed})",
            dict(PARAMETER_OVERRIDES),
            *get("parameters_overrides"),
            ros=ros,
        )
    )
    if ros == 2:
        results += check_declared(*get("parameters_defaults"))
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
    )
