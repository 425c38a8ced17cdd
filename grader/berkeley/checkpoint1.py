"""Checkpoint 1 of the Berkeley grader: the parameters.

Checkpoint 1, on a tiny bag (`grader.berkeley.scenarios`), with the lab's own demo.launch:
- with the launch file's defaults, and again with every arg overridden on the command line
  (`PARAMETER_OVERRIDES`), `Initialize()` returns True and every attribute of the lab's table
  holds the value the grader computes from the launch file itself: the numbers as numbers
  (`_x_num`, `_y_num` integers), `_x_res = (x_max - x_min) / x_num`, the four update values as
  log-odds `log(p / (1 - p))`, topics and frames as strings; the node handles the scans of its
  sensor topic (2 on /scan, 3 on /scan_alt), publishes its map on its vis topic, and its `_map`
  has the shape (x_num, y_num). The overridden run is judged in three tests (`check_overrides`):
  `parameters/overrides` (Initialize, the grid, the update constants, random_downsample, the
  map's shape), `parameters/overrides/topics` and `parameters/overrides/frames` (`NAME_PARTS`;
  advice by default, `grader/roles.json`: the checkoff never changes them from the command line);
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

It decides from the runs' captures (numbers and strings the sandbox wrote); it never runs
or imports the node.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from grader.berkeley.lab import (
    CALLBACK,
    INITIALIZE,
    Result,
    first_line,
    initialize_story,
    launch_parameters,
    logit,
    name_words,
)
from grader.berkeley.launches import CourseLaunch, kit_arguments
from grader.berkeley.scenarios import PARAMETER_BAG_SCANS
from grader.capture_validation import BerkeleyRunCapture, ReportedValue
from occugrid.sandbox_capture import BERKELEY_ATTRIBUTES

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


def expected_parameters(
    overrides: Mapping[str, str] | None = None,
    ros: int = 1,
    course: CourseLaunch | None = None,
    values: Mapping[str, Any] | None = None,
) -> list[Expected]:
    """The lab's table of attributes, with the values the course's launch file (`course`, None:
    the kit's) gives under canonical `overrides`, or `values` (canonical name -> value: what a
    submission's own launch handed its node); the sources name ROS 1's private parameters
    (`~x/num`), ROS 2's as the course's launch file passes them (`x/num`, `x_num_param`)."""
    course = course or CourseLaunch(ros)
    p = dict(values) if values is not None else course.parameters(overrides)
    t = "~" if ros == 1 else ""

    def n(key: str) -> str:
        return t + course.source(key)

    table = [
        Expected(
            "_random_downsample",
            n("random_downsample"),
            "number",
            float(p["random_downsample"]),
            course.source("random_downsample"),
        )
    ]
    for axis in ("x", "y"):
        num, low, high = int(p[f"{axis}/num"]), float(p[f"{axis}/min"]), float(p[f"{axis}/max"])
        table += [
            Expected(f"_{axis}_num", n(f"{axis}/num"), "int", num, course.source(f"{axis}/num")),
            Expected(f"_{axis}_min", n(f"{axis}/min"), "number", low, course.source(f"{axis}/min")),
            Expected(
                f"_{axis}_max", n(f"{axis}/max"), "number", high, course.source(f"{axis}/max")
            ),
            Expected(
                f"_{axis}_res",
                f"({n(f'{axis}/max')} - {n(f'{axis}/min')}) / {n(f'{axis}/num')}",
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
        value = logit(float(p[key]))
        table.append(Expected(attribute, f"logit({n(key)})", "number", value, course.source(key)))
    for attribute, key in (
        ("_sensor_topic", "topics/sensor"),
        ("_vis_topic", "topics/vis"),
        ("_sensor_frame", "frames/sensor"),
        ("_fixed_frame", "frames/fixed"),
    ):
        table.append(Expected(attribute, n(key), "str", str(p[key]), course.source(key)))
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


# -- its tests' results --------------------------------------------------------------------------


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


# The attributes of the names the checkoff never has students change from the command line
# (grader/roles.json: their tests under overrides advise); the rest, the grid, the update
# constants and random_downsample, it has them change, and those gate.
NAME_PARTS = {
    "topics": {"_sensor_topic": "topics/sensor", "_vis_topic": "topics/vis"},
    "frames": {"_sensor_frame": "frames/sensor", "_fixed_frame": "frames/fixed"},
}
_PART_OF = {attribute: part for part, attributes in NAME_PARTS.items() for attribute in attributes}


def override_test_names(overrides: Mapping[str, str], course: CourseLaunch) -> dict[str, str]:
    """The names of `check_overrides`' tests (part -> name; "" the first's), each listing the
    args it judges (canonical `overrides` in the course file's names)."""
    arguments = kit_arguments(course.ros)  # canonical parameter -> canonical arg
    part_of = {
        arguments[parameter]: part
        for part, attributes in NAME_PARTS.items()
        for parameter in attributes.values()
    }
    what = {"": "parameters", "topics": "topics", "frames": "frames"}
    names = {}
    for part, words in what.items():
        listed = " ".join(
            f"{arg}:={value}"
            for arg, value in course.overrides(
                {a: v for a, v in overrides.items() if part_of.get(a, "") == part}
            ).items()
        )
        names[part] = f"Checkpoint 1: {words} under overrides ({listed})"
    return names


@dataclass(kw_only=True)
class OverriddenNamesResult(Result):
    """Under overrides: the node took the topics (or frames, `part`) given on the command line."""

    part: str

    @property
    def test_id(self) -> str:
        return f"parameters/overrides/{self.part}"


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


# -- the tests ----------------------------------------------------------------------------------


def _returned(run: BerkeleyRunCapture, value: bool) -> bool:
    result = run.initialize_result
    return (
        run.initialize_called
        and run.initialize_raised is None
        and result is not None
        and result.kind == "bool"
        and result.value is value
    )


def check_parameters(
    name: str,
    overrides: dict[str, str],
    run: BerkeleyRunCapture | None,
    problem: str,
    ros: int = 1,
    *,
    course: CourseLaunch | None = None,
    values: Mapping[str, Any] | None = None,
) -> ParameterResult:
    """Initialize() (ROS 2: load_parameters()) True, every attribute right, the node on its
    topics, the map's shape; the attributes' values are the course launch's under `overrides`,
    or `values` (what the submission's own launch handed the node)."""
    result, lines = _judge_parameters(
        name, overrides, run, problem, ros=ros, course=course, values=values
    )
    shape = _shape(result)
    _conclude(
        result,
        [line for _, line in lines],
        f"{INITIALIZE[ros]} returned True; all {len(result.rows)} attributes hold the expected "
        "values; the node handled its sensor topic's scans and built a map of shape "
        f"{shape}.",
    )
    return result


def check_overrides(
    names: Mapping[str, str],
    overrides: dict[str, str],
    run: BerkeleyRunCapture | None,
    problem: str,
    ros: int = 1,
    *,
    course: CourseLaunch | None = None,
) -> list[Result]:
    """The run with every arg overridden, judged in parts: `parameters/overrides` (Initialize,
    the grid, the update constants, random_downsample, the map's shape) and one test per part
    of `NAME_PARTS` (`parameters/overrides/topics`: those attributes and the node on the
    overridden topics; `parameters/overrides/frames`), each named by `names` (part -> the
    test's name; "" the first's)."""
    result, lines = _judge_parameters(
        names[""], overrides, run, problem, ros=ros, course=course, values=None
    )
    gated = [r for r in result.rows if r.expected.attribute not in _PART_OF]
    shape = _shape(result)
    _conclude(
        result,
        [line for part, line in lines if not part],
        f"{INITIALIZE[ros]} returned True; the {len(gated)} attributes of the grid, the update "
        "constants and random_downsample hold the values the command line set, and the map "
        f"has shape {shape}.",
    )
    parts: list[Result] = [result]
    for part, attributes in NAME_PARTS.items():
        mine = [line for p, line in lines if p == part]
        if run is None or not run.initialize_called or not _returned(run, True):
            mine = mine or [line for p, line in lines if not p][:2]
        shown = ", ".join(
            f"self.{r.expected.attribute} = {r.expected.show()}"
            for r in result.rows
            if r.expected.attribute in attributes
        )
        handled = (
            "; the node handled the scans of its sensor topic and published on its vis topic"
            if part == "topics"
            else ""
        )
        named = OverriddenNamesResult(
            checkpoint="1", name=names[part], passed=False, detail="", part=part
        )
        _conclude(named, mine, f"{shown}, as the command line set them{handled}.")
        parts.append(named)
    return parts


def _shape(result: ParameterResult) -> tuple[int, int]:
    """The map's shape the table's x_num and y_num make."""
    value = {row.expected.attribute: row.expected.value for row in result.rows}
    return (value["_x_num"], value["_y_num"])


def _conclude(result: Result, lines: list[str], success: str) -> None:
    result.passed = not lines
    result.detail = success if result.passed else "\n".join(lines)


def _judge_parameters(
    name: str,
    overrides: dict[str, str],
    run: BerkeleyRunCapture | None,
    problem: str,
    *,
    ros: int,
    course: CourseLaunch | None,
    values: Mapping[str, Any] | None,
) -> tuple[ParameterResult, list[tuple[str, str]]]:
    """A run's attribute table (the result's rows) and what is wrong in it, each line with its
    part of `NAME_PARTS` ("" for Initialize, the grid, the update constants, random_downsample
    and the map)."""
    expected = expected_parameters(overrides, ros, course, values)
    result = ParameterResult(
        checkpoint="1", name=name, passed=False, detail="", overrides=overrides, ros=ros
    )
    if run is None:
        result.rows = [ParameterRow(exp, None, "not set") for exp in expected]
        return result, [("", f"The run gave nothing to check: {problem}")]
    lines: list[tuple[str, str]] = []
    if not _returned(run, True):
        lines.append(("", f"{initialize_story(run)}, expected True."))
        if run.failure and run.initialize_called and run.initialize_raised is None:
            lines.append(("", first_line(run.message)))
    for exp in expected:
        got = run.attributes.get(exp.attribute)
        why = attribute_problem(exp, got) if run.initialize_called else "not set"
        result.rows.append(ParameterRow(exp, got, why))
        if why and run.initialize_called:
            shown = got.show() if got is not None else "not set"
            line = f"self.{exp.attribute} = {shown}: expected {exp.show()} ({exp.source})"
            lines.append((_PART_OF.get(exp.attribute, ""), line + _unless_plain(why)))
    if run.initialize_called and run.initialize_raised is None and _returned(run, True):
        lines += _node_lines(run, {e.attribute: e.value for e in expected}, ros)
    return result, lines


def _unless_plain(why: str) -> str:
    return "" if why in ("another value", "not set") else f": {why}"


def _node_lines(
    run: BerkeleyRunCapture, params: Mapping[str, Any], ros: int
) -> list[tuple[str, str]]:
    """What is wrong in how the node used its parameters: its topics, its map's shape."""
    lines = []
    topic = params["_sensor_topic"]
    scans = PARAMETER_BAG_SCANS.get(topic, 0)
    if run.scans != scans:
        lines.append(
            (
                "topics",
                f"{CALLBACK[ros]} ran {run.scans} times; the bag has {scans} scans on "
                f"{topic}, the sensor topic: subscribe to self._sensor_topic.",
            )
        )
    vis = params["_vis_topic"]
    if run.marker_topic is not None and run.marker_topic != vis:
        lines.append(
            (
                "topics",
                f"The map was published on {run.marker_topic}, expected {vis}: publish on "
                "self._vis_topic.",
            )
        )
    shape = (params["_x_num"], params["_y_num"])
    if run.grid is None:
        lines.append(("", f"{'Initialize()' if ros == 1 else '__init__'} made no self._map."))
    elif run.grid.shape != shape:
        lines.append(
            (
                "",
                f"self._map has shape {run.grid.shape}, expected {shape}: "
                "np.zeros((x_num, y_num)).",
            )
        )
    return lines


def launch_name_match(
    parameter: str,
    attribute: ReportedValue | None,
    unset: Mapping[str, ReportedValue],
) -> str | None:
    """The node's declared name (of those the launch never set, `unset`: name -> the value it
    got) that stands for the launch's `parameter`: the one whose words are the parameter's;
    else the only one holding the value the parameter's attribute got; None when none does."""
    words = name_words(parameter)
    alike = [name for name in unset if name_words(name) == words]
    if alike:
        return alike[0]
    if attribute is None or attribute.kind not in ("int", "float", "str"):
        return None
    same = [name for name, value in unset.items() if value.value == attribute.value]
    return same[0] if len(same) == 1 else None


def check_declared(
    run: BerkeleyRunCapture | None,
    problem: str,
    overrides: Mapping[str, str] | None = None,
    *,
    course: CourseLaunch | None = None,
    values: Mapping[str, Any] | None = None,
) -> list[DeclaredResult]:
    """ROS 2: one test per parameter the course's launch file passes (under its own name), from
    the run with its `overrides` (or the `values` the submission's own launch handed): the node
    declared it (rclpy ignores a launch parameter that is not declared)."""
    course = course or CourseLaunch(2)
    given = dict(values) if values is not None else course.parameters(overrides)
    launch = {course.source(c): v for c, v in given.items()}
    expected = expected_parameters(overrides, 2, course, values)
    attribute_of = {e.parameter: e.attribute for e in expected}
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
        if not run.initialize_called:  # the node never started: it declared nothing
            result.detail = f"{initialize_story(run)}."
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


def read_aliases(run: BerkeleyRunCapture | None) -> dict[str, str]:
    """ROS 1: the private names the node read with a default of its own that stand for the
    launch's private parameters, by their words (`~x_num` for `~x/num`): node's -> launch's."""
    if run is None or not run.defaulted:
        return {}
    found = {}
    for parameter in launch_parameters(ros=1):
        others = {n: v for n, v in run.defaulted.items() if n != parameter}
        own = launch_name_match(parameter, None, others)
        if own is not None:
            found[own] = parameter
    return found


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
            f"{initialize_story(run)} when ~{parameter} was not set: check "
            f"rospy.has_param('~{parameter}') first and return False when it is missing."
        )
    elif _returned(run, True):
        result.detail = (
            f"Initialize() returned True although ~{parameter} was not set: LoadParameters "
            f"must return False when rospy.has_param('~{parameter}') is False (no default "
            "value of your own)."
        )
    else:
        result.detail = f"{initialize_story(run)} when ~{parameter} was not set, expected False."
    return result
