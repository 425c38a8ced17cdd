"""ROS 2 launch's model, as launch and launch_ros have it: describe first, evaluate once.

Substitutions (`LaunchConfiguration`, `TextSubstitution`, `PythonExpression`, ...) and actions
(`DeclareLaunchArgument`, `GroupAction`, `IncludeLaunchDescription`, launch_ros's `Node`, ...)
only describe when they are made; `evaluate(description, context)` then walks them once, depth
first in order, as `ros2 launch` executes them, and collects the nodes it would start as
`Ros2LaunchNode`s (their parameters typed and merged as launch_ros and rclpy do). Both frontends
build these objects: occugrid.ros.launch_ros2 from XML, and a Python launch file through the
stand-ins `site_ros2/launch` and `site_ros2/launch_ros`, which re-export them under the real
module names so that a launch file's traceback reads as on the robot.

It starts no process, but `PythonExpression` (`$(eval)`) and `OpaqueFunction` run the launch
file's Python: a student's launch file is evaluated only in the run's (sandboxed) process,
never in the grader's. Errors are `LaunchError`s whose message starts with the file and line of
the action (the XML tag, or the launch file's line that made it).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from occugrid.errors import LaunchError

_HERE = Path(__file__).resolve().parent
WILDCARD = "/**"
"""The node key of a parameters file that applies to every node."""
_SCALARS = (bool, int, float, str)


class SubstitutionFailure(Exception):  # noqa: N818 (launch's own name)
    """launch.substitutions.substitution_failure.SubstitutionFailure: a substitution that cannot
    be performed (an undefined launch configuration, an unset environment variable)."""


def caller_where() -> str:
    """'file:line' of the innermost frame outside occugrid's launch modules (the launch file's
    line that made an action)."""
    frame = sys._getframe(1)
    while frame is not None:
        filename = frame.f_code.co_filename
        if not Path(filename).resolve().is_relative_to(_HERE):
            return f"{filename}:{frame.f_lineno}"
        frame = frame.f_back  # type: ignore[assignment]
    return "<launch>"


# -- parameters: the YAML typing rule and parameter files --------------------------------------


def typed_value(text: str) -> Any:
    """A launch parameter's text typed as launch_ros types it (and rcl types `-p name:=value`):
    PyYAML's `safe_load` ("25" int, "-10.0" float, "true" bool, "'1'" the str "1", "" the empty
    str), a list of one scalar type as a list; ValueError for anything else (a mapping, a list
    of mixed types, a date, invalid YAML)."""
    if text == "":
        return ""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        msg = f"{text!r} is not valid YAML ({_yaml_problem(exc)})"
        raise ValueError(msg) from None
    if type(value) in _SCALARS:
        return value
    if isinstance(value, list):
        if value and type(value[0]) in _SCALARS and all(type(v) is type(value[0]) for v in value):
            return value
        msg = f"{text!r} is a list, but not a non-empty one of items of one type"
        raise ValueError(msg)
    msg = (
        f"{text!r} is a {type(value).__name__}, not a parameter value (bool, int, float, str or "
        "a list of one of them): quote it to make it a string"
    )
    raise ValueError(msg)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    mark = getattr(exc, "problem_mark", None)
    return f"{problem} at line {mark.line + 1}" if mark is not None else str(problem)


def flatten_parameters(values: Mapping[Any, Any], prefix: str = "") -> dict[str, Any]:
    """Nested parameter mappings as one level, the names joined with '.' as ROS 2 joins them."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_parameters(value, name + "."))
        else:
            out[name] = value
    return out


def read_parameter_file(path: Path) -> dict[str, dict[str, Any]]:
    """A ROS 2 parameters file as {node key: {parameter: value}}: node keys `/**`, `mapper`,
    `/ns/mapper` (or namespaces nested as keys) made absolute as rcl makes them, each holding
    `ros__parameters:` whose nested mappings are joined with '.'. LaunchError when it is not
    readable, not YAML, or not parameters, naming the file."""
    try:
        text = path.read_text()
    except OSError as exc:
        msg = f"{path}: cannot read the parameters file ({exc.strerror or exc})"
        raise LaunchError(msg) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        msg = f"{path}: not valid YAML ({_yaml_problem(exc)})"
        raise LaunchError(msg) from None
    expected = "expected node_name: (or /**:), then ros__parameters:, then the parameters"
    if not isinstance(data, dict):
        msg = f"{path}: not a ROS 2 parameters file ({expected})"
        raise LaunchError(msg)
    nodes: dict[str, dict[str, Any]] = {}

    def walk(mapping: Mapping[Any, Any], parts: list[str]) -> None:
        for key, value in mapping.items():
            if key == "ros__parameters":
                if not parts:
                    msg = f"{path}: ros__parameters must be under a node name ({expected})"
                    raise LaunchError(msg)
                if not isinstance(value, dict):
                    msg = f"{path}: ros__parameters of {'/'.join(parts)} is not a mapping"
                    raise LaunchError(msg)
                node = "/" + "/".join(p.strip("/") for p in parts if p.strip("/"))
                params = nodes.setdefault(node, {})
                for name, item in flatten_parameters(value).items():
                    params[name] = _check_file_value(path, name, item)
            elif isinstance(value, dict):
                walk(value, [*parts, str(key)])
            else:
                where = "/".join([*parts, str(key)])
                msg = (
                    f"{path}: '{where}' holds a value outside ros__parameters, so this is not a "
                    f"ROS 2 parameters file ({expected})"
                )
                raise LaunchError(msg)

    walk(data, [])
    return nodes


def _check_file_value(path: Path, name: str, value: Any) -> Any:
    """A parameters file's value as rcl takes it: a scalar, or a list of one scalar type."""
    if type(value) in _SCALARS:
        return value
    types = {type(v) for v in value} if isinstance(value, list) else {dict}
    if len(types) <= 1 and types <= set(_SCALARS):
        return value
    msg = f"{path}: parameter '{name}' has a value ROS 2 cannot hold ({value!r})"
    raise LaunchError(msg)


def node_parameters(
    sources: Sequence[Path | dict[str, Any]], fqn: str | None, where: str
) -> dict[str, Any]:
    """What a node named `fqn` (None: launched without a name) gets from its parameter sources
    in order, as rcl merges every `--params-file` and rclpy then applies the `/**` entries
    and after them its own name's (so a node's own key beats `/**` whichever file came first).
    A dict source is `{"/**" or fqn: {name: value}}` like the file launch_ros writes."""
    merged: dict[str, dict[str, Any]] = {}
    for source in sources:
        if isinstance(source, Path):
            if not source.is_file():
                msg = f"{where}: parameters file {source} does not exist"
                raise LaunchError(msg)
            entries = read_parameter_file(source)
        else:
            entries = source
        for key, params in entries.items():
            merged.setdefault(key, {}).update(params)
    out = dict(merged.get(WILDCARD, {}))
    if fqn is not None and fqn != WILDCARD:
        out.update(merged.get(fqn, {}))
    return out


# -- what evaluating yields ---------------------------------------------------------------------


@dataclass
class Ros2LaunchNode:
    """A node `ros2 launch` would start, with what launch_ros would pass it."""

    package: str
    executable: str
    name: str | None  # the launch's node name ("mapper"), None when not given
    namespace: str  # "/" when none
    parameters: dict[str, Any]  # full name -> typed value, every source merged (later wins)
    remappings: list[tuple[str, str]]
    arguments: list[str]
    ros_arguments: list[str]
    output: str | None
    where: str  # "demo.launch.xml:12", or the Python launch file's line
    sources: list[Path | dict[str, Any]] = field(default_factory=list)  # in launch_ros's order
    namespace_given: bool = False  # launch_ros passes -r __ns:= only then

    @property
    def fqn(self) -> str | None:
        """The fully qualified node name ("/mapper", "/ns/mapper"), None without a name."""
        if self.name is None:
            return None
        return f"{self.namespace.rstrip('/')}/{self.name}"

    def ros_argv(self, params_dir: Path | None = None) -> list[str]:
        """What launch_ros passes after the executable: `arguments`, `--ros-args` and
        `ros_arguments` when given, then `--ros-args -r __node:=NAME [-r __ns:=NS]`, a
        `--params-file` per parameters file, and `-r from:=to` per remapping. A parameter dict
        goes as `-p name:=value` pairs (values written as YAML so each keeps its type), or with
        `params_dir` as a file written there as launch_ros writes it."""
        argv = list(self.arguments)
        if self.ros_arguments:
            argv += ["--ros-args", *self.ros_arguments]
        argv.append("--ros-args")
        if self.name is not None:
            argv += ["-r", f"__node:={self.name}"]
        if self.namespace_given:
            argv += ["-r", f"__ns:={self.namespace}"]
        for index, source in enumerate(self.sources):
            if isinstance(source, Path):
                argv += ["--params-file", str(source)]
            elif params_dir is not None:
                path = params_dir / f"launch_params_{index}.yaml"
                files = {key: {"ros__parameters": values} for key, values in source.items()}
                path.write_text(yaml.safe_dump(files, default_flow_style=False))
                argv += ["--params-file", str(path)]
            else:
                for params in source.values():
                    for key, value in params.items():
                        argv += ["-p", f"{key}:={yaml_text(value)}"]
        for src, dst in self.remappings:
            argv += ["-r", f"{src}:={dst}"]
        return argv


def yaml_text(value: Any) -> str:
    """`value` as one line of YAML that `typed_value` reads back as the same value and type."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1 << 30).strip()
    return text.removesuffix("...").strip()


# -- substitutions ------------------------------------------------------------------------------

SomeSubstitutions = Any  # str | Substitution | an iterable of them (launch's SomeSubstitutionsType)


class Substitution:
    """launch.Substitution: text made when the launch is evaluated."""

    def perform(self, context: LaunchContext) -> str:
        raise NotImplementedError


def normalize_to_list_of_substitutions(value: SomeSubstitutions) -> list[Substitution]:
    """launch.utilities.normalize_to_list_of_substitutions."""
    if isinstance(value, str | Substitution):
        value = [value]
    if not isinstance(value, Iterable):
        msg = f"expected str or Substitution, got {type(value).__name__}: {value!r}"
        raise TypeError(msg)
    out: list[Substitution] = []
    for item in value:
        if isinstance(item, str):
            out.append(TextSubstitution(text=item))
        elif isinstance(item, Substitution):
            out.append(item)
        else:
            msg = f"expected str or Substitution, got {type(item).__name__}: {item!r}"
            raise TypeError(msg)
    return out


def perform_substitutions(context: LaunchContext, value: SomeSubstitutions) -> str:
    """launch.utilities.perform_substitutions: the substitutions' text, concatenated."""
    return "".join(s.perform(context) for s in normalize_to_list_of_substitutions(value))


class TextSubstitution(Substitution):
    def __init__(self, *, text: str) -> None:
        self.text = text

    def perform(self, context: LaunchContext) -> str:
        return self.text


class LaunchConfiguration(Substitution):
    """A launch argument's or `let`'s value (`$(var name)`)."""

    def __init__(self, variable_name: SomeSubstitutions, *, default: Any = None) -> None:
        self.variable_name = variable_name
        self.default = default

    def perform(self, context: LaunchContext) -> str:
        return _lookup(
            context, context.launch_configurations, self.variable_name, self.default,
            "launch configuration '{}' does not exist (declare it with an arg or a let)",
        )  # fmt: skip


class EnvironmentVariable(Substitution):
    """`$(env NAME [default])`."""

    def __init__(self, name: SomeSubstitutions, *, default_value: Any = None) -> None:
        self.name = name
        self.default_value = default_value

    def perform(self, context: LaunchContext) -> str:
        return _lookup(
            context, context.environment, self.name, self.default_value,
            "environment variable '{}' does not exist",
        )  # fmt: skip


def _lookup(
    context: LaunchContext,
    table: Mapping[str, str],
    name: SomeSubstitutions,
    default: SomeSubstitutions | None,
    missing: str,
) -> str:
    """`table[name]`, else the default, else SubstitutionFailure (`missing` names the name)."""
    key = perform_substitutions(context, name)
    if key in table:
        return table[key]
    if default is not None:
        return perform_substitutions(context, default)
    raise SubstitutionFailure(missing.format(key))


class PythonExpression(Substitution):
    """`$(eval 'expr')`: the text of the evaluated expression, math's names in scope (it runs
    the launch file's Python, as launch does)."""

    def __init__(self, expression: SomeSubstitutions) -> None:
        self.expression = expression

    def perform(self, context: LaunchContext) -> str:
        text = perform_substitutions(context, self.expression)
        try:
            return str(eval(text, {}, vars(math)))  # launch's own semantics
        except Exception as exc:
            msg = f"PythonExpression {text!r} raised {type(exc).__name__}: {exc}"
            raise SubstitutionFailure(msg) from None


class PathJoinSubstitution(Substitution):
    def __init__(self, substitutions: Iterable[SomeSubstitutions]) -> None:
        self.substitutions = list(substitutions)

    def perform(self, context: LaunchContext) -> str:
        return os.path.join(*(perform_substitutions(context, s) for s in self.substitutions))


class ThisLaunchFileDir(Substitution):
    """`$(dirname)`: the folder of the launch file being evaluated."""

    def perform(self, context: LaunchContext) -> str:
        return str(context.current_file.parent)


class ThisLaunchFile(Substitution):
    """`$(filename)`: the launch file being evaluated."""

    def perform(self, context: LaunchContext) -> str:
        return str(context.current_file)


class AnonName(Substitution):
    """`$(anon name)`: a name unique in this launch, the same for the same `name`."""

    def __init__(self, name: SomeSubstitutions) -> None:
        self.name = name

    def perform(self, context: LaunchContext) -> str:
        base = perform_substitutions(context, self.name)
        return context.anon.setdefault(base, f"{base}_{len(context.anon) + 1}")


class FindPackageShare(Substitution):
    """`$(find-pkg-share pkg)` (launch_ros.substitutions): the package's share folder, which is
    the package's own folder here (what colcon installs into share/ is in it)."""

    def __init__(self, package: SomeSubstitutions) -> None:
        self.package = package

    def perform(self, context: LaunchContext) -> str:
        return str(context.package_folder(perform_substitutions(context, self.package)))


class FindPackagePrefix(FindPackageShare):
    """`$(find-pkg-prefix pkg)`: without an install tree, the package's own folder too."""


# -- conditions ---------------------------------------------------------------------------------


class IfCondition:
    """launch.conditions.IfCondition: true for 'true'/'1', false for 'false'/'0' (any case)."""

    _want = True

    def __init__(self, predicate_expression: SomeSubstitutions) -> None:
        self.predicate_expression = predicate_expression

    def evaluate(self, context: LaunchContext) -> bool:
        text = perform_substitutions(context, self.predicate_expression).strip().lower()
        if text not in ("true", "1", "false", "0"):
            msg = f"condition {text!r} is not a boolean ('true', 'false', '1' or '0')"
            raise SubstitutionFailure(msg)
        return (text in ("true", "1")) == self._want


class UnlessCondition(IfCondition):
    _want = False


# -- actions ------------------------------------------------------------------------------------


class Action:
    """launch.Action: describes one step; `execute` does it and returns the actions it yields."""

    def __init__(self, *, condition: IfCondition | None = None, where: str | None = None) -> None:
        self.condition = condition
        self.where = where or caller_where()

    def execute(self, context: LaunchContext) -> list[Any] | None:
        return None


class LaunchDescription:
    """launch.LaunchDescription: the actions of a launch file, in order."""

    def __init__(self, initial_entities: Iterable[Any] | None = None) -> None:
        self.entities = list(initial_entities or [])

    def add_action(self, action: Any) -> None:
        self.entities.append(action)

    def add_entity(self, entity: Any) -> None:
        self.entities.append(entity)


class DeclareLaunchArgument(Action):
    """An argument of the launch file: `name:=value` sets it, else its default; one without a
    default that is not given is an error naming it."""

    def __init__(
        self,
        name: str,
        *,
        default_value: SomeSubstitutions | None = None,
        description: str | None = None,
        choices: Sequence[str] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(**kwargs)
        self.name = name
        self.default_value = default_value
        self.description = description
        self.choices = list(choices) if choices is not None else None

    def execute(self, context: LaunchContext) -> None:
        configs = context.launch_configurations
        if self.name not in configs:
            if self.default_value is None:
                msg = (
                    f"launch argument '{self.name}' is required (it has no default) and was not "
                    f"given: pass {self.name}:=VALUE"
                )
                raise LaunchError(f"{self.where}: {msg}")
            configs[self.name] = perform_substitutions(context, self.default_value)
        if self.choices is not None and configs[self.name] not in self.choices:
            msg = (
                f"launch argument '{self.name}' is {configs[self.name]!r}, not one of its "
                f"choices: {', '.join(self.choices)}"
            )
            raise LaunchError(f"{self.where}: {msg}")
        context.declared.setdefault(self.name, configs[self.name])


class SetLaunchConfiguration(Action):
    """`<let name value>`."""

    def __init__(self, name: SomeSubstitutions, value: SomeSubstitutions, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.name = name
        self.value = value

    def execute(self, context: LaunchContext) -> None:
        name = perform_substitutions(context, self.name)
        context.launch_configurations[name] = perform_substitutions(context, self.value)


class SetEnvironmentVariable(Action):
    def __init__(self, name: SomeSubstitutions, value: SomeSubstitutions, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.name = name
        self.value = value

    def execute(self, context: LaunchContext) -> None:
        name = perform_substitutions(context, self.name)
        context.environment[name] = perform_substitutions(context, self.value)


class UnsetEnvironmentVariable(Action):
    def __init__(self, name: SomeSubstitutions, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.name = name

    def execute(self, context: LaunchContext) -> None:
        context.environment.pop(perform_substitutions(context, self.name), None)


class GroupAction(Action):
    """A group: scoped (the default), launch configurations and the ROS namespace set inside do
    not leak out; without forwarding it starts with only `launch_configurations`."""

    def __init__(
        self,
        actions: Iterable[Any],
        *,
        scoped: bool = True,
        forwarding: bool = True,
        launch_configurations: Mapping[SomeSubstitutions, SomeSubstitutions] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(**kwargs)
        self.actions = list(actions)
        self.scoped = scoped
        self.forwarding = forwarding
        self.launch_configurations = dict(launch_configurations or {})

    def execute(self, context: LaunchContext) -> None:
        saved = dict(context.launch_configurations)
        given = {
            perform_substitutions(context, k): perform_substitutions(context, v)
            for k, v in self.launch_configurations.items()
        }
        if not self.forwarding:
            context.launch_configurations.clear()
        context.launch_configurations.update(given)
        try:
            evaluate_entities(self.actions, context)
        finally:
            if self.scoped:
                context.launch_configurations.clear()
                context.launch_configurations.update(saved)


class OpaqueFunction(Action):
    """launch.actions.OpaqueFunction: `function(context, *args, **kwargs)` returns actions."""

    def __init__(
        self,
        *,
        function: Callable[..., Any],
        args: Iterable[Any] | None = None,
        kwargs: Mapping[str, Any] | None = None,
        **rest: Any,
    ) -> None:
        super().__init__(**rest)
        self.function = function
        self.args = list(args or [])
        self.kwargs = dict(kwargs or {})

    def execute(self, context: LaunchContext) -> list[Any] | None:
        result = self.function(context, *self.args, **self.kwargs)
        return list(result) if result else None


class TimerAction(Action):
    """launch.actions.TimerAction: `actions` after `period` seconds; evaluated at once here, as
    what a launch describes does not depend on when it starts."""

    def __init__(
        self, *, period: float | SomeSubstitutions, actions: Iterable[Any], **kwargs: Any
    ) -> None:
        super().__init__(**kwargs)
        self.period = period
        self.actions = list(actions)

    def execute(self, context: LaunchContext) -> list[Any] | None:
        return self.actions


class ExecuteProcess(Action):
    """launch.actions.ExecuteProcess: a program occugrid never starts (a LaunchError when the
    launch reaches it: occugrid replays the bag and runs the node itself)."""

    def __init__(self, *, cmd: Iterable[SomeSubstitutions], **kwargs: Any) -> None:
        super().__init__(**{k: v for k, v in kwargs.items() if k in ("condition", "where")})
        self.cmd = list(cmd)

    def execute(self, context: LaunchContext) -> None:
        command = " ".join(perform_substitutions(context, c) for c in self.cmd)
        msg = (
            f"ExecuteProcess runs {command!r}, which occugrid never does (it replays the bag and "
            "runs the node itself): leave it out of the launch file the kit runs"
        )
        raise LaunchError(f"{self.where}: {msg}")


class LogInfo(Action):
    """launch.actions.LogInfo: noted in the context's log (launch prints it)."""

    def __init__(self, *, msg: SomeSubstitutions, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.msg = msg

    def execute(self, context: LaunchContext) -> None:
        context.log.append(perform_substitutions(context, self.msg))


class LaunchDescriptionSource:
    """launch.LaunchDescriptionSource: where an included launch description comes from."""

    def __init__(self, launch_file_path: SomeSubstitutions) -> None:
        self.launch_file_path = launch_file_path

    def location(self, context: LaunchContext) -> Path:
        """The file, a relative path taken from the including file's folder."""
        path = Path(perform_substitutions(context, self.launch_file_path))
        return path if path.is_absolute() else context.current_file.parent / path

    def get_launch_description(self, context: LaunchContext) -> LaunchDescription:
        return context.load_file(self.location(context))


class PythonLaunchDescriptionSource(LaunchDescriptionSource):
    pass


class FrontendLaunchDescriptionSource(LaunchDescriptionSource):
    pass


class XMLLaunchDescriptionSource(FrontendLaunchDescriptionSource):
    pass


class AnyLaunchDescriptionSource(LaunchDescriptionSource):
    pass


class IncludeLaunchDescription(Action):
    """Another launch file, with `launch_arguments` set first; it sees every launch
    configuration of the includer (as if pass_all_args) and, as in Humble, is not scoped."""

    def __init__(
        self,
        launch_description_source: LaunchDescriptionSource | LaunchDescription,
        *,
        launch_arguments: Iterable[tuple[SomeSubstitutions, SomeSubstitutions]]
        | Mapping[SomeSubstitutions, SomeSubstitutions]
        | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(**kwargs)
        self.launch_description_source = launch_description_source
        items = launch_arguments or []
        self.launch_arguments = list(items.items() if isinstance(items, Mapping) else items)

    def execute(self, context: LaunchContext) -> None:
        given = [
            (perform_substitutions(context, k), perform_substitutions(context, v))
            for k, v in self.launch_arguments
        ]
        source = self.launch_description_source
        if isinstance(source, LaunchDescription):
            description, path = source, context.current_file
        else:
            path = source.location(context)
            if any(path.resolve() == f.resolve() for f in context.files):
                msg = f"{path} includes itself (through {context.current_file})"
                raise LaunchError(f"{self.where}: {msg}")
            description = context.load_file(path)
        context.launch_configurations.update(given)
        context.files.append(path)
        try:
            evaluate_entities(description.entities, context)
        finally:
            context.files.pop()


class ParameterValue:
    """launch_ros.parameter_descriptions.ParameterValue: a value typed by YAML rules, or forced
    to `value_type` (str keeps "1" a string)."""

    def __init__(self, value: Any, *, value_type: Any = None) -> None:
        self.value = value
        self.value_type = value_type

    def evaluate(self, context: LaunchContext) -> Any:
        value = self.value
        if isinstance(value, str | Substitution) or (
            isinstance(value, list | tuple) and value and isinstance(value[0], Substitution)
        ):
            text = perform_substitutions(context, value)
            if self.value_type is str:
                return text
            value = typed_value(text)
        if self.value_type is None:
            return value
        try:
            return self.value_type(value)
        except (TypeError, ValueError):
            msg = f"parameter value {value!r} is not a {getattr(self.value_type, '__name__', '?')}"
            raise SubstitutionFailure(msg) from None


class ParameterFile:
    """launch_ros.parameter_descriptions.ParameterFile: a parameters file by path."""

    def __init__(self, param_file: SomeSubstitutions | Path, *, allow_substs: bool = False) -> None:
        self.param_file = param_file
        self.allow_substs = allow_substs

    def evaluate(self, context: LaunchContext) -> Path:
        if isinstance(self.param_file, Path):
            return self.param_file
        return Path(perform_substitutions(context, self.param_file))


class PushRosNamespace(Action):
    """launch_ros.actions.PushRosNamespace: later nodes of the scope go under `namespace`
    (relative to the current one; an absolute one replaces it)."""

    def __init__(self, namespace: SomeSubstitutions, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.namespace = namespace

    def execute(self, context: LaunchContext) -> None:
        pushed = perform_substitutions(context, self.namespace)
        current = context.launch_configurations.get("ros_namespace")
        context.launch_configurations["ros_namespace"] = _prefix_namespace(current, pushed)


def _prefix_namespace(base: str | None, namespace: str | None) -> str | None:
    """launch_ros.utilities.prefix_namespace, absolute: a relative namespace goes under base."""
    if not namespace:
        joined = base
    elif namespace.startswith("/") or not base:
        joined = namespace
    else:
        joined = f"{base.rstrip('/')}/{namespace}"
    if joined is None:
        return None
    return "/" + joined.strip("/")


class Node(Action):
    """launch_ros.actions.Node: one node to start, as `ros2 launch` would start it."""

    def __init__(
        self,
        *,
        executable: SomeSubstitutions,
        package: SomeSubstitutions | None = None,
        name: SomeSubstitutions | None = None,
        namespace: SomeSubstitutions | None = None,
        exec_name: SomeSubstitutions | None = None,
        parameters: Sequence[Any] | None = None,
        remappings: Iterable[tuple[SomeSubstitutions, SomeSubstitutions]] | None = None,
        ros_arguments: Iterable[SomeSubstitutions] | None = None,
        arguments: Iterable[SomeSubstitutions] | None = None,
        output: SomeSubstitutions | None = None,
        condition: IfCondition | None = None,
        where: str | None = None,
        **kwargs: Any,  # ExecuteProcess's (respawn, emulate_tty, ...): nothing to start here
    ) -> None:
        super().__init__(condition=condition, where=where)
        if parameters is not None and not isinstance(parameters, list | tuple):
            msg = f"Node parameters must be a list of dicts and file paths, not {parameters!r}"
            raise TypeError(msg)
        self.executable = executable
        self.package = package
        self.name = name
        self.namespace = namespace
        self.exec_name = exec_name
        self.parameters = list(parameters or [])
        self.remappings = list(remappings or [])
        self.ros_arguments = list(ros_arguments or [])
        self.arguments = list(arguments or [])
        self.output = output

    def execute(self, context: LaunchContext) -> None:
        def text(value: SomeSubstitutions | None) -> str | None:
            return None if value is None else perform_substitutions(context, value)

        name = text(self.name)
        if name is not None and (not name or "/" in name.strip("/") or not _is_name(name)):
            msg = f"node name {name!r} is not a valid ROS 2 node name (letters, digits, '_')"
            raise LaunchError(f"{self.where}: {msg}")
        own = text(self.namespace)
        namespace = _prefix_namespace(context.launch_configurations.get("ros_namespace"), own)
        node = Ros2LaunchNode(
            package=text(self.package) or "",
            executable=text(self.executable) or "",
            name=name.strip("/") if name is not None else None,
            namespace=namespace or "/",
            parameters={},
            remappings=[(text(s) or "", text(d) or "") for s, d in self.remappings],
            arguments=[perform_substitutions(context, a) for a in self.arguments],
            ros_arguments=[perform_substitutions(context, a) for a in self.ros_arguments],
            output=text(self.output),
            where=self.where,
            namespace_given=namespace is not None,
        )
        key = node.fqn if node.name is not None and node.namespace_given else WILDCARD
        for entry in self.parameters:
            node.sources.append(self._source(entry, key, context))
        node.parameters = node_parameters(node.sources, node.fqn, self.where)
        context.nodes.append(node)

    def _source(self, entry: Any, key: str | None, context: LaunchContext) -> Path | dict:
        if isinstance(entry, ParameterFile):
            return _absolute(entry.evaluate(context))
        if isinstance(entry, Mapping):
            values = {}
            for name, value in flatten_parameters(entry).items():
                values[perform_substitutions(context, name)] = _evaluate_value(name, value, context)
            return {key: values}
        if isinstance(entry, str | Path | Substitution | list | tuple):
            path = entry if isinstance(entry, Path) else Path(perform_substitutions(context, entry))
            return _absolute(path)
        msg = f"a Node parameters entry must be a dict or a file path, not {entry!r}"
        raise LaunchError(f"{self.where}: {msg}")


def _is_name(name: str) -> bool:
    stripped = name.strip("/")
    return (
        bool(stripped)
        and not stripped[0].isdigit()
        and all(c.isalnum() or c == "_" for c in stripped)
    )


def _absolute(path: Path) -> Path:
    """A parameters file's path as the node gets it (relative: from the working directory)."""
    return path if path.is_absolute() else Path.cwd() / path


def _evaluate_value(name: Any, value: Any, context: LaunchContext) -> Any:
    """A parameter dict's value as launch_ros evaluates it: substitutions and strings typed by
    YAML rules, plain numbers and bools as they are, lists item by item (of one type)."""
    if isinstance(value, ParameterValue):
        return value.evaluate(context)
    if isinstance(value, list | tuple) and any(isinstance(v, Substitution) for v in value):
        value = list(normalize_to_list_of_substitutions(value))  # one value, concatenated
    if isinstance(value, str | Substitution) or (
        isinstance(value, list) and value and isinstance(value[0], Substitution)
    ):
        try:
            return typed_value(perform_substitutions(context, value))
        except ValueError as exc:
            msg = f"parameter '{name}': {exc}"
            raise SubstitutionFailure(msg) from None
    if type(value) in _SCALARS:
        return value
    if isinstance(value, list | tuple) and value:
        items = [_evaluate_value(name, v, context) for v in value]
        if all(type(i) is type(items[0]) for i in items) and type(items[0]) in _SCALARS:
            return items
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            return [type(items[0])(v) for v in items]
    msg = f"parameter '{name}': {value!r} is not a parameter value (bool, int, float, str, a list)"
    raise SubstitutionFailure(msg)


# -- evaluation ---------------------------------------------------------------------------------


@dataclass
class LaunchContext:
    """launch.LaunchContext: launch configurations (the args, `let`s and `ros_namespace`), the
    environment, the files being evaluated, the nodes found; `load_file` reads an include."""

    launch_configurations: dict[str, str]
    files: list[Path]
    load_file: Callable[[Path], LaunchDescription]
    packages: Mapping[str, Path] = field(default_factory=dict)
    environment: dict[str, str] = field(default_factory=lambda: dict(os.environ))
    nodes: list[Ros2LaunchNode] = field(default_factory=list)
    declared: dict[str, str] = field(default_factory=dict)
    anon: dict[str, str] = field(default_factory=dict)
    log: list[str] = field(default_factory=list)

    @property
    def current_file(self) -> Path:
        return self.files[-1]

    def perform_substitution(self, substitution: Substitution) -> str:
        return substitution.perform(self)

    def package_folder(self, package: str) -> Path:
        """A package's folder, from `packages`, else the folder above the launch file whose
        package.xml names it."""
        if package in self.packages:
            return Path(self.packages[package])
        for parent in self.current_file.resolve().parents:
            manifest = parent / "package.xml"
            if manifest.is_file() and f"<name>{package}</name>" in manifest.read_text(
                errors="replace"
            ):
                return parent
        known = ", ".join(sorted(self.packages)) or "none"
        msg = f"package '{package}' not found (known packages: {known})"
        raise SubstitutionFailure(msg)


_CURRENT: list[LaunchContext] = []


def current_context() -> LaunchContext:
    """The context being evaluated (for ament_index_python, called while a launch file is)."""
    if not _CURRENT:
        msg = "no launch file is being evaluated"
        raise RuntimeError(msg)
    return _CURRENT[-1]


@contextlib.contextmanager
def evaluating(context: LaunchContext) -> Iterator[LaunchContext]:
    """`context` is the current one (what ament_index_python answers from) inside."""
    _CURRENT.append(context)
    try:
        yield context
    finally:
        _CURRENT.pop()


def evaluate(description: LaunchDescription, context: LaunchContext) -> None:
    """Execute `description`'s actions in order, as `ros2 launch` would, into `context`."""
    evaluate_entities(description.entities, context)


def evaluate_entities(entities: Iterable[Any], context: LaunchContext) -> None:
    for entity in entities:
        if isinstance(entity, LaunchDescription):
            evaluate_entities(entity.entities, context)
            continue
        if not isinstance(entity, Action):
            msg = f"{type(entity).__name__} {entity!r} is not a launch action"
            raise LaunchError(f"{context.current_file}: {msg}")
        try:
            if entity.condition is not None and not entity.condition.evaluate(context):
                continue
            more = entity.execute(context)
        except LaunchError:
            raise
        except SubstitutionFailure as exc:
            raise LaunchError(f"{entity.where}: {exc}") from None
        except Exception as exc:  # the launch file's own code (OpaqueFunction, a bad argument)
            text = f"{type(exc).__name__}: {exc}".splitlines()[0]
            raise LaunchError(f"{entity.where}: {type(entity).__name__} raised {text}") from None
        if more:
            evaluate_entities(more, context)
