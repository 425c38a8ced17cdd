"""Which launch file each run of a Berkeley grading uses, under which names, with which values.

- The course's launch file (`CourseLaunch`: the kit's lab launch, or one an instructor gives with
  `--launch FILE`) names the parameters checkpoint 1 checks and the arguments the grader's
  overrides set. The kit's code speaks the Fall 2025 names (`x/num`, arg `x_num`: the
  *canonical* names); another term's file is read through the pairing of names by their words
  (`name_words`: the 2026-03 starter's `x_num_param` is `x/num`, its arg `x_num_arg` is `x_num`).
- A submission that carries the lab's launch file (`own_launch`: ROS 2 `demo.launch.xml`
  anywhere in the package, as `ros2 launch mapping demo.launch.xml` finds it, else its
  `demo.launch.py`; ROS 1 `launch/demo.launch`) is run with it and its own console_scripts
  entry point; one without is run with the course's.
- The reference runs on the kit's launch file with the values the submission's node was handed
  (`reference_overrides`), which the grader learns from checkpoint 1's runs (`Handed`): a
  launch file that changes a default changes the reference's map alike.

The course's file is the kit's or the instructor's and is evaluated here. A submission's launch
file is code (`$(eval)`, a `.launch.py`): this module only finds it by name, never reads it; it is
evaluated inside the sandbox, beside the node, and the runs report what it handed the node.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grader.berkeley.lab import lab_launch, lab_package, launch_parameters, name_words
from grader.berkeley.runs import RunSpec
from grader.berkeley.scenarios import PARAMETER_OVERRIDES
from grader.capture_validation import BerkeleyRunCapture, ReportedValue
from occugrid.errors import LaunchError
from occugrid.ros.launch_ros2 import load_launch_ros2

OWN_LAUNCH = {1: "launch/demo.launch", 2: "demo.launch.xml"}
# ROS 2: a package without the course's XML may carry a Python launch file of the same name
OWN_LAUNCH_PY = "demo.launch.py"
_ARG_USE = re.compile(r"\$\((?:var|arg)\s+([A-Za-z0-9_]+)\)")


def pair_names(wanted: Iterable[str], given: Iterable[str]) -> dict[str, str]:
    """Each wanted name -> the given name that is the same name or has the same words (a name
    paired once); names without a partner are left out."""
    given = list(given)
    pairs: dict[str, str] = {}
    for name in wanted:
        if name in given:
            pairs[name] = name
    for name in wanted:
        if name in pairs:
            continue
        alike = [g for g in given if name_words(g) == name_words(name) and g not in pairs.values()]
        if alike:
            pairs[name] = alike[0]
    return pairs


def kit_arguments(ros: int) -> dict[str, str]:
    """The kit's lab launch: each parameter (canonical name) -> the launch argument its value
    comes from (`x/num` -> `x_num`), read from the `<param name value="$(var ...)">` lines."""
    return dict(_kit_arguments(ros))


@functools.cache
def _kit_arguments(ros: int) -> dict[str, str]:
    from xml.etree import ElementTree as ET  # noqa: PLC0415  # the kit's own file, plain XML

    found = {}
    for el in ET.parse(lab_launch(ros)).getroot().iter("param"):
        use = _ARG_USE.fullmatch((el.get("value") or "").strip())
        if el.get("name") and use:
            found[str(el.get("name"))] = use.group(1)
    return found


@dataclass
class CourseLaunch:
    """The course's launch file of ROS `ros` (None: the kit's) read through the canonical names:
    `parameter_names` canonical -> the file's parameter, `argument_names` canonical arg -> the
    file's arg. LaunchError naming the file when it passes no parameter for one of the lab's."""

    ros: int = 2
    path: Path | None = None
    parameter_names: dict[str, str] = field(init=False)
    argument_names: dict[str, str] = field(init=False)
    # each set of overrides evaluated once: a grading asks for the same few many times
    _evaluated: dict[str, dict[str, Any]] = field(init=False, default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        canonical = launch_parameters(ros=self.ros)
        if self.path is None:
            self.parameter_names = {name: name for name in canonical}
            self.argument_names = {arg: arg for arg in kit_arguments(self.ros).values()}
            return
        if self.ros != 2:
            msg = f"{self.path}: --launch grades the ROS 2 form of the lab (berkeley_ros2)"
            raise LaunchError(msg)
        config = load_launch_ros2(self.path, {}, {"mapping": lab_package(2)})
        mapper = next((n for n in config.nodes if n.package == "mapping"), None)
        if mapper is None:
            msg = f"{self.path}: no node of package 'mapping' (the lab's mapper node)"
            raise LaunchError(msg)
        self.parameter_names = pair_names(canonical, mapper.parameters)
        lacking = [name for name in canonical if name not in self.parameter_names]
        if lacking:
            msg = (
                f"{self.path}: the mapper node gets no parameter for the lab's "
                f"{', '.join(lacking)} (nor one of the same words); it passes "
                f"{', '.join(mapper.parameters) or 'none'}"
            )
            raise LaunchError(msg)
        self.argument_names = pair_names(kit_arguments(2).values(), config.arguments)

    @property
    def file(self) -> Path:
        return self.path if self.path is not None else lab_launch(self.ros)

    def overrides(self, canonical: Mapping[str, str]) -> dict[str, str]:
        """`name:=value` overrides written with canonical arg names, in the file's names."""
        return {self.argument_names.get(k, k): v for k, v in canonical.items()}

    def parameters(self, canonical: Mapping[str, str] | None = None) -> dict[str, Any]:
        """The mapper's parameters (canonical names) under canonical overrides."""
        key = json.dumps(dict(canonical or {}), sort_keys=True)
        if key not in self._evaluated:
            self._evaluated[key] = self._evaluate(canonical or {})
        return dict(self._evaluated[key])

    def _evaluate(self, canonical: Mapping[str, str]) -> dict[str, Any]:
        if self.path is None:
            return launch_parameters(canonical, self.ros)
        given = self.overrides(canonical)
        config = load_launch_ros2(self.path, given, {"mapping": lab_package(2)})
        mapper = next(n for n in config.nodes if n.package == "mapping")
        return {c: mapper.parameters[name] for c, name in self.parameter_names.items()}

    def source(self, canonical: str) -> str:
        """The file's name of a canonical parameter."""
        return self.parameter_names.get(canonical, canonical)


def own_launch(solution: Path, ros: int) -> Path | None:
    """The lab's launch file in the submission, found by name as `ros2 launch mapping
    demo.launch.xml` (ROS 1: `roslaunch mapping demo.launch`) finds it, or, without one, ROS 2's
    `demo.launch.py`; None for a one-file submission or a package without one. Never opened:
    a Python launch file is code, run only in the sandbox beside the node."""
    if not solution.is_dir():
        return None
    if ros == 1:
        launch = solution / OWN_LAUNCH[1]
        return launch if launch.is_file() else None
    for name in (OWN_LAUNCH[2], OWN_LAUNCH_PY):
        found = sorted(
            p
            for p in solution.rglob(name)
            if not any(part.startswith(".") or part == "__MACOSX" for part in p.parts)
        )
        if found:
            return found[0]
    return None


def _same(value: Any, got: ReportedValue) -> bool:
    if isinstance(value, bool) or got.kind == "bool":
        return got.value is value
    if isinstance(value, int | float) and got.is_number:
        return abs(float(value) - float(got.value)) <= 1e-12 * max(1.0, abs(float(value)))
    return isinstance(value, str) and got.kind == "str" and got.value == value


def _as_course(value: Any, got: ReportedValue) -> Any:
    """The handed value in the course value's type (an int stays an int); the course's value
    when the handed one is of another kind."""
    if isinstance(value, bool | str):
        return got.value if got.kind == type(value).__name__ else value
    if got.is_number:
        return int(got.value) if isinstance(value, int) and got.kind == "int" else float(got.value)
    return value


@dataclass
class Handed:
    """What a submission's launch hands its node, from checkpoint 1's two runs (canonical name ->
    the value, as the run reported it): under the launch's defaults, and under overrides of
    every argument (`PARAMETER_OVERRIDES`)."""

    course: CourseLaunch
    defaults: dict[str, ReportedValue]
    overridden: dict[str, ReportedValue]
    overrides: dict[str, str]  # the canonical overrides of the `overridden` run

    @classmethod
    def from_runs(
        cls,
        course: CourseLaunch,
        defaults: Mapping[str, ReportedValue],
        overridden: Mapping[str, ReportedValue],
        overrides: Mapping[str, str],
    ) -> Handed:
        names = course.parameter_names
        return cls(
            course,
            {c: defaults[f] for c, f in names.items() if f in defaults},
            {c: overridden[f] for c, f in names.items() if f in overridden},
            dict(overrides),
        )

    def changed_defaults(self) -> dict[str, tuple[Any, ReportedValue]]:
        """Canonical name -> (the course's default, the handed one) where they differ."""
        course = self.course.parameters()
        return {
            c: (course[c], got)
            for c, got in self.defaults.items()
            if c in course and not _same(course[c], got)
        }

    def under(self, canonical: Mapping[str, str]) -> dict[str, Any]:
        """The values the submission's node gets under `canonical` overrides: the course's
        where the override sets the parameter and the launch passes overrides through (it did in
        the `overridden` run), the launch's own default elsewhere."""
        course_default = self.course.parameters()
        course_all = self.course.parameters(self.overrides)
        course_now = self.course.parameters(canonical)
        values = dict(course_now)
        for c, now in course_now.items():
            default, over = self.defaults.get(c), self.overridden.get(c)
            if default is None:
                continue
            set_here = now != course_default[c]
            passes = over is not None and _same(course_all[c], over)
            if not (set_here and passes):
                values[c] = _as_course(course_default[c], default)
        return values

    def reference_overrides(self, canonical: Mapping[str, str]) -> dict[str, str]:
        """The overrides that give the kit's launch (the reference's) the values this
        submission's node gets under `canonical`: `canonical` itself when they agree."""
        course_now = self.course.parameters(canonical)
        values = self.under(canonical)
        arguments = kit_arguments(self.course.ros)
        extra = {
            arguments[c]: _launch_text(v)
            for c, v in values.items()
            if c in arguments and v != course_now[c]
        }
        return {**canonical, **extra}

    def reference_spec(self, spec: RunSpec) -> RunSpec:
        """The reference's run `spec` with the values this submission's node gets in it."""
        return dataclasses.replace(spec, overrides=self.reference_overrides(spec.overrides))


def _launch_text(value: Any) -> str:
    """A value as a `name:=value` override that a launch file types back to it."""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def handed_values(runs: Mapping[str, BerkeleyRunCapture], course: CourseLaunch) -> Handed | None:
    """What a submission's own launch hands its node, from checkpoint 1's two runs; None when
    either run reported nothing (ROS 1 runs do not report it; a run that never started)."""
    defaults, overridden = runs.get("parameters_defaults"), runs.get("parameters_overrides")
    if defaults is None or overridden is None or not defaults.handed or not overridden.handed:
        return None
    return Handed.from_runs(course, defaults.handed, overridden.handed, PARAMETER_OVERRIDES)


def launch_notes(
    solution: Path,
    own: Path | None,
    handed: Handed | None,
    aliases: Mapping[str, str],
    ros: int = 2,
) -> list[str]:
    """What the report says once about the launch file a submission was graded with, and the
    names its node uses for the launch's (`aliases`)."""
    notes = []
    if own is not None:
        where = own.relative_to(solution) if own.is_relative_to(solution) else own.name
        started = "the console_scripts entry point" if ros == 2 else "the script"
        notes.append(
            f"Graded with your package's own launch file ({where}) and {started} its node "
            "names, as the course's checkoff runs it."
        )
    if handed is not None:
        changed = handed.changed_defaults()
        if changed:
            listed = ", ".join(
                f"{handed.course.source(c)} {course!r} -> {got.show()}"
                for c, (course, got) in changed.items()
            )
            notes.append(
                f"Your launch file changes the course's defaults ({listed}): graded with the "
                "values it hands your node, and the reference ran with them too."
            )
    if aliases:
        t = "~" if ros == 1 else ""
        listed = ", ".join(f"'{t}{mine}' for '{t}{name}'" for mine, name in aliases.items())
        verb, tests = ("declares", "declared/*") if ros == 2 else ("reads", "parameters/*")
        notes.append(
            f"Your node {verb} {listed}: checkpoint 1's {tests} tests count that; checkpoint "
            "2's runs handed the launch's values under your names as well, so the map tests "
            "measure your mapping."
        )
    return notes
