"""ROS 2 launch files as `ros2 launch` reads them: the XML dialect and Python launch files.

`load_launch_ros2(path, overrides, packages)` evaluates a launch file with command-line
`name:=value` overrides and returns a `Ros2LaunchConfig`: the final launch arguments and the
nodes it would start (`Ros2LaunchNode`: package, executable, name, namespace, the parameters
each node would get, typed and merged as launch_ros and rclpy do, remappings, arguments, and
`ros_argv()`, what launch_ros passes the executable). It starts no process.

XML (`*.launch.xml`, `*.xml`): `<arg name default description>` with `<choice value>`s (no
`value=`: that is `<let>`), `<let>`, `<node pkg exec name namespace output args ros_args
exec_name>` with `<param name value [value-sep] [type]>` (typed by YAML rules unless type= says;
nested `<param>`s joined with '.'), `<param from="file.yaml"/>` and `<remap from to>`, `<include
file>` with `<let>`/`<arg>` children, `<group scoped forwarding>`, `<push_ros_namespace
namespace>`, `<set_env>`, `<unset_env>`, `<timer period>` (its actions at once), `if`/`unless`
on every action, and the substitutions `$(var)`, `$(env NAME [default])`, `$(find-pkg-share)`,
`$(find-pkg-prefix)`, `$(eval '...')`, `$(dirname)`, `$(filename)`, `$(anon)`. An attribute or
tag launch does not know is an error, as in launch; one that runs a program (`<executable>`,
`$(command)`, `$(exec-in-pkg)`, `$(find-exec)`, Python's `ExecuteProcess`) is rejected. Python
(`*.launch.py`, `*.py`): the file's `generate_launch_description()` is called with the
stand-ins `site_ros2/launch`, `site_ros2/launch_ros` and `site_ros2/ament_index_python`
importable, and what it returns is evaluated like the XML.

A launch file is code (`$(eval)`, and all of a Python one): when it is a student's, call this
only inside the run's sandboxed process, never in the grader's.

As `ros2 launch`: overrides for names no `<arg>` declares are accepted (they are launch
configurations `$(var)` can read; `Ros2LaunchConfig.unknown_arguments` lists them), the last of
duplicates wins, an include sees every launch configuration and is not scoped. Differences: an
include's relative `file` is taken from the including file's folder (launch: the working
directory), `$(find-pkg-share)` and `$(find-pkg-prefix)` give the package's own folder, and a
parameters file that does not exist is an error (launch warns and starts the node without it).
"""

from __future__ import annotations

import contextlib
import importlib.util
import re
import shlex
import sys
import traceback
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from occugrid.errors import LaunchError
from occugrid.ros import SITE_DIR_ROS2
from occugrid.ros import launch_description as ld
from occugrid.ros.launch import read_launch_xml
from occugrid.ros.launch_description import Ros2LaunchNode, typed_value

__all__ = ["Ros2LaunchConfig", "Ros2LaunchNode", "load_launch_ros2", "typed_value"]


_IF_UNLESS = {"if", "unless"}
_NODE_ATTRS = {
    "pkg", "exec", "name", "namespace", "output", "args", "ros_args", "exec_name",
    "launch-prefix", "respawn", "respawn_delay", "emulate_tty", "cwd", "sigterm_timeout",
    "sigkill_timeout", "shell", "additional_env",
}  # fmt: skip
_ROS1_HINTS = {
    ("node", "type"): "ROS 2 names the executable exec=",
    ("node", "ns"): "ROS 2 names it namespace=",
    ("arg", "value"): "a ROS 2 <arg> has only default=; set a value with <let name value>",
    ("arg", "doc"): "ROS 2 names it description=",
    ("group", "ns"): "ROS 2 pushes a namespace with <push_ros_namespace namespace=...>",
}
_RUNS_A_PROGRAM = {"command", "exec-in-pkg", "find-exec"}
_PARAM_TYPES = {"str": str, "int": int, "float": float, "bool": bool}
_ROS1_SUBSTITUTIONS = {
    "arg": "ROS 2 reads a launch argument with $(var NAME)",
    "find": "ROS 2 finds a package with $(find-pkg-share NAME)",
    "optenv": "ROS 2 writes $(env NAME DEFAULT)",
}


@dataclass
class Ros2LaunchConfig:
    """What a ROS 2 launch file resolves to."""

    path: Path
    arguments: dict[str, str]  # every declared launch argument with its final value
    nodes: list[Ros2LaunchNode]
    unknown_arguments: list[str] = field(default_factory=list)  # overrides no <arg> declares

    def node(self, executable: str | None = None) -> Ros2LaunchNode:
        """The node running `executable` (or the only node); LaunchError naming the nodes."""
        found = [n for n in self.nodes if executable in (None, n.executable)]
        if len(found) == 1:
            return found[0]
        listing = ", ".join(f"{n.name} ({n.package} {n.executable})" for n in self.nodes)
        what = f"runs {executable}" if executable else "is the only one"
        msg = f"{self.path}: no single node {what} (nodes: {listing or 'none'})"
        raise LaunchError(msg)


def load_launch_ros2(
    path: Path,
    overrides: Mapping[str, str] | None = None,
    packages: Mapping[str, Path] | None = None,
    *,
    within: Path | None = None,
) -> Ros2LaunchConfig:
    """Evaluate the ROS 2 launch file at `path` (XML or Python) with `overrides` (`{name:
    value}`, as `ros2 launch ... name:=value`); `$(find-pkg-share pkg)` looks `pkg` up in
    `packages`, then among the folders above the launch file (their package.xml). `within`: a
    folder every included file must be in (a graded package's own launch file), else
    LaunchError naming the include."""
    path = Path(path)
    given = {str(k): str(v) for k, v in (overrides or {}).items()}

    def load_file(included: Path) -> ld.LaunchDescription:
        if within is not None and not included.resolve().is_relative_to(within.resolve()):
            msg = (
                f"{context.current_file}: includes {included}, which is outside the package "
                f"({within}): the grader runs the package's own files only"
            )
            raise LaunchError(msg)
        return _load_file(included)

    context = ld.LaunchContext(
        launch_configurations=dict(given),
        files=[path],
        load_file=load_file,
        packages={k: Path(v) for k, v in (packages or {}).items()},
    )
    with _ros2_imports(), ld.evaluating(context):
        ld.evaluate(_load_file(path), context)
    arguments = {name: value for name, value in context.declared.items()}
    unknown = [name for name in given if name not in context.declared]
    return Ros2LaunchConfig(path, arguments, context.nodes, unknown)


def _load_file(path: Path) -> ld.LaunchDescription:
    name = path.name
    if not path.is_file():
        msg = f"{path}: no such launch file"
        raise LaunchError(msg)
    if name.endswith(".py"):
        return _load_python(path)
    if name.endswith(".xml"):
        return _XmlFrontend(path).description()
    if name.endswith(".launch"):
        msg = f"{path}: a ROS 1 roslaunch file; ROS 2 launch reads *.launch.xml and *.launch.py"
        raise LaunchError(msg)
    msg = f"{path}: not a launch file occugrid reads (*.launch.xml, *.xml, *.launch.py, *.py)"
    raise LaunchError(msg)


# -- Python launch files ------------------------------------------------------------------------


@contextlib.contextmanager
def _ros2_imports() -> Iterator[None]:
    """The ROS 2 stand-ins importable while a launch file is evaluated (a run that already has
    them on sys.path keeps them; otherwise they leave no module behind)."""
    site = Path(SITE_DIR_ROS2)
    if any(entry and Path(entry).resolve() == site for entry in sys.path):
        yield
        return
    before = set(sys.modules)
    sys.path.insert(0, SITE_DIR_ROS2)
    try:
        yield
    finally:
        sys.path.remove(SITE_DIR_ROS2)
        for name in set(sys.modules) - before:
            filename = getattr(sys.modules[name], "__file__", None) or ""
            if filename.startswith(SITE_DIR_ROS2):
                del sys.modules[name]


def _load_python(path: Path) -> ld.LaunchDescription:
    """Import a Python launch file and call its generate_launch_description()."""
    module_name = "_launch_" + re.sub(r"\W", "_", path.name)
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:
        msg = f"{path}: cannot be imported as a Python launch file"
        raise LaunchError(msg)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        msg = f"{path}:{exc.lineno}: syntax error: {exc.msg}"
        raise LaunchError(msg) from None
    except Exception as exc:
        raise LaunchError(f"{_where(exc, path)}: importing the launch file raised "
                          f"{_one_line(exc)}") from None  # fmt: skip
    generate = getattr(module, "generate_launch_description", None)
    if not callable(generate):
        msg = f"{path}: no generate_launch_description() function (what ros2 launch calls)"
        raise LaunchError(msg)
    try:
        description = generate()
    except LaunchError:
        raise
    except Exception as exc:
        raise LaunchError(f"{_where(exc, path)}: generate_launch_description() raised "
                          f"{_one_line(exc)}") from None  # fmt: skip
    if not isinstance(description, ld.LaunchDescription):
        msg = (
            f"{path}: generate_launch_description() returned {type(description).__name__}, "
            "not a launch.LaunchDescription"
        )
        raise LaunchError(msg)
    return description


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}".splitlines()[0]


def _where(exc: BaseException, path: Path) -> str:
    """'file:line' of the deepest frame of the traceback in the launch file."""
    lines = [
        f.lineno
        for f in traceback.extract_tb(exc.__traceback__)
        if Path(f.filename).resolve() == path.resolve()
    ]
    return f"{path}:{lines[-1]}" if lines else str(path)


# -- XML ----------------------------------------------------------------------------------------


class _XmlFrontend:
    """One XML launch file made into launch actions (nothing is evaluated here)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.root, self.lines = read_launch_xml(path)

    def description(self) -> ld.LaunchDescription:
        self._check(self.root, {"version"})
        return ld.LaunchDescription(self._actions(self.root))

    def where(self, el: ET.Element) -> str:
        return f"{self.path}:{self.lines.get(el, 0)}"

    def error(self, el: ET.Element, text: str) -> LaunchError:
        return LaunchError(f"{self.where(el)}: {text}")

    def _check(self, el: ET.Element, allowed: set[str]) -> None:
        unexpected = [a for a in el.attrib if a not in allowed]
        if unexpected:
            hint = _ROS1_HINTS.get((el.tag, unexpected[0]))
            text = f"unexpected attribute(s) of <{el.tag}>: {', '.join(unexpected)}"
            raise self.error(el, f"{text} ({hint})" if hint else text)

    def _required(self, el: ET.Element, name: str) -> str:
        if name not in el.attrib:
            raise self.error(el, f"<{el.tag}> is missing the attribute {name}=")
        return el.attrib[name]

    def subs(self, el: ET.Element, text: str) -> ld.Substitution:
        return _SubstitutionParser(text, self, el).parse()

    def optional(self, el: ET.Element, name: str) -> ld.Substitution | None:
        return self.subs(el, el.attrib[name]) if name in el.attrib else None

    def _flag(self, el: ET.Element, name: str, default: bool) -> bool:
        text = el.attrib.get(name)
        if text is None:
            return default
        if text.lower() not in ("true", "false"):
            raise self.error(el, f"{name}= must be true or false, not {text!r}")
        return text.lower() == "true"

    def _common(self, el: ET.Element) -> dict[str, Any]:
        if "if" in el.attrib and "unless" in el.attrib:
            raise self.error(el, "if= and unless= cannot both be given")
        condition: ld.IfCondition | None = None
        if "if" in el.attrib:
            condition = ld.IfCondition(self.subs(el, el.attrib["if"]))
        elif "unless" in el.attrib:
            condition = ld.UnlessCondition(self.subs(el, el.attrib["unless"]))
        return {"condition": condition, "where": self.where(el)}

    def _actions(self, parent: ET.Element) -> list[ld.Action]:
        actions = []
        for el in parent:
            handler = getattr(self, "_tag_" + el.tag.replace("-", "_"), None)
            if handler is None:
                raise self.error(el, _unknown_tag(el.tag))
            actions.append(handler(el))
        return actions

    def _tag_arg(self, el: ET.Element) -> ld.Action:
        self._check(el, {"name", "default", "description"} | _IF_UNLESS)
        choices = []
        for child in el:
            if child.tag != "choice":
                raise self.error(child, f"<{child.tag}> is not allowed inside <arg> (<choice>)")
            self._check(child, {"value"})
            choices.append(self._required(child, "value"))
        return ld.DeclareLaunchArgument(
            self._required(el, "name"),
            default_value=self.optional(el, "default"),
            description=el.attrib.get("description"),
            choices=choices or None,
            **self._common(el),
        )

    def _tag_let(self, el: ET.Element) -> ld.Action:
        self._check(el, {"name", "value"} | _IF_UNLESS)
        name, value = self._required(el, "name"), self._required(el, "value")
        return ld.SetLaunchConfiguration(name, self.subs(el, value), **self._common(el))

    def _tag_set_env(self, el: ET.Element) -> ld.Action:
        self._check(el, {"name", "value"} | _IF_UNLESS)
        name, value = self._required(el, "name"), self._required(el, "value")
        return ld.SetEnvironmentVariable(
            self.subs(el, name), self.subs(el, value), **self._common(el)
        )

    def _tag_unset_env(self, el: ET.Element) -> ld.Action:
        self._check(el, {"name"} | _IF_UNLESS)
        return ld.UnsetEnvironmentVariable(
            self.subs(el, self._required(el, "name")), **self._common(el)
        )

    def _tag_group(self, el: ET.Element) -> ld.Action:
        self._check(el, {"scoped", "forwarding"} | _IF_UNLESS)
        return ld.GroupAction(
            self._actions(el),
            scoped=self._flag(el, "scoped", True),
            forwarding=self._flag(el, "forwarding", True),
            **self._common(el),
        )

    def _tag_push_ros_namespace(self, el: ET.Element) -> ld.Action:
        self._check(el, {"namespace"} | _IF_UNLESS)
        namespace = self.subs(el, self._required(el, "namespace"))
        return ld.PushRosNamespace(namespace, **self._common(el))

    def _tag_timer(self, el: ET.Element) -> ld.Action:
        self._check(el, {"period"} | _IF_UNLESS)
        period = self.subs(el, self._required(el, "period"))
        return ld.TimerAction(period=period, actions=self._actions(el), **self._common(el))

    def _tag_include(self, el: ET.Element) -> ld.Action:
        self._check(el, {"file"} | _IF_UNLESS)
        arguments = []
        for child in el:
            if child.tag not in ("let", "arg"):
                raise self.error(child, f"<{child.tag}> is not allowed inside <include> (<let>)")
            self._check(child, {"name", "value"})
            name, value = self._required(child, "name"), self._required(child, "value")
            arguments.append((name, self.subs(child, value)))
        source = ld.AnyLaunchDescriptionSource(self.subs(el, self._required(el, "file")))
        return ld.IncludeLaunchDescription(source, launch_arguments=arguments, **self._common(el))

    def _tag_node(self, el: ET.Element) -> ld.Action:
        self._check(el, _NODE_ATTRS | _IF_UNLESS)
        parameters: list[Any] = []
        remappings = []
        for child in el:
            if child.tag == "param":
                parameters.append(self._param(child))
            elif child.tag == "remap":
                self._check(child, {"from", "to"})
                remappings.append(
                    (
                        self.subs(child, self._required(child, "from")),
                        self.subs(child, self._required(child, "to")),
                    )
                )
            else:
                raise self.error(child, f"<{child.tag}> is not allowed inside <node>")
        return ld.Node(
            package=self.subs(el, self._required(el, "pkg")),
            executable=self.subs(el, self._required(el, "exec")),
            name=self.optional(el, "name"),
            namespace=self.optional(el, "namespace"),
            exec_name=self.optional(el, "exec_name"),
            parameters=parameters,
            remappings=remappings,
            arguments=self._cmdline(el, "args"),
            ros_arguments=self._cmdline(el, "ros_args"),
            output=self.optional(el, "output"),
            **self._common(el),
        )

    def _cmdline(self, el: ET.Element, name: str) -> list[ld.Substitution]:
        """An args= attribute as launch splits it: the literal text by shell words, each
        substitution kept whole and joined to the text it touches."""
        if name not in el.attrib:
            return []
        words: list[list[ld.Substitution]] = []
        word: list[ld.Substitution] = []

        def end_word() -> None:
            nonlocal word
            if word:
                words.append(word)
            word = []

        for part in self.subs(el, el.attrib[name]).parts:
            if not isinstance(part, ld.TextSubstitution):
                word.append(part)
                continue
            try:
                tokens = shlex.split(part.text)
            except ValueError as exc:
                raise self.error(el, f"{name}= cannot be split into arguments ({exc})") from None
            if part.text[:1].isspace() or not tokens:
                end_word()
            for index, token in enumerate(tokens):
                if index:
                    end_word()
                word.append(ld.TextSubstitution(text=token))
            if part.text[-1:].isspace():
                end_word()
        end_word()
        return [_Template(w) for w in words]

    def _param(self, el: ET.Element) -> Any:
        """One <param>: a parameters file (from=) or a dict of (nested) name/value pairs."""
        self._check(el, {"name", "value", "value-sep", "type", "from"})
        if "from" in el.attrib:
            if "name" in el.attrib or "value" in el.attrib or len(el):
                raise self.error(el, "<param from=...> takes no name=, value= or children")
            return ld.ParameterFile(self.subs(el, el.attrib["from"]))
        return self._param_values(el, "")

    def _param_values(self, el: ET.Element, prefix: str) -> dict[str, Any]:
        name = prefix + self._required(el, "name")
        if "from" in el.attrib:
            raise self.error(el, "a nested <param> cannot load a file (from=)")
        if len(el):
            if "value" in el.attrib:
                raise self.error(el, f"<param name='{name}'> has both value= and nested <param>s")
            values: dict[str, Any] = {}
            for child in el:
                if child.tag != "param":
                    raise self.error(child, f"<{child.tag}> is not allowed inside <param>")
                self._check(child, {"name", "value", "value-sep", "type"})
                values.update(self._param_values(child, name + "."))
            return values
        if "value" not in el.attrib:
            raise self.error(el, f"<param name='{name}'> needs value= (or nested <param>s)")
        text = el.attrib["value"]
        sep = el.attrib.get("value-sep")
        if "type" in el.attrib:
            kind = _PARAM_TYPES.get(el.attrib["type"])
            if kind is None:
                known = ", ".join(_PARAM_TYPES)
                raise self.error(el, f"<param> type={el.attrib['type']!r} is not one of {known}")
            return {name: ld.ParameterValue(self.subs(el, text), value_type=kind)}
        if sep is not None:
            return {name: [[self.subs(el, item)] for item in text.split(sep)]}
        value = self.subs(el, text)
        if all(isinstance(p, ld.TextSubstitution) for p in value.parts):
            # plain text is typed when read, and stays a string when YAML makes no parameter
            # value of it (launch's coerce_to_type); only substituted text must type
            try:
                typed = typed_value(text)
            except ValueError:
                typed = text
            return {name: ld.ParameterValue(typed, value_type=type(typed))}
        return {name: value}


def _unknown_tag(tag: str) -> str:
    if tag == "executable":
        return (
            "<executable> runs a program, which occugrid never does (it replays the bag and "
            "runs the node itself): leave it out of the launch file the kit runs"
        )
    if tag in ("rosparam", "param", "remap", "machine", "test", "env"):
        where = "inside <node>" if tag in ("param", "remap") else "in ROS 2 launch XML"
        return f"<{tag}> is not allowed here ({where}); is this a ROS 1 launch file?"
    return f"unknown tag <{tag}>"


class _Template(ld.Substitution):
    """An attribute's text: its literal parts and substitutions, concatenated."""

    def __init__(self, parts: list[ld.Substitution]) -> None:
        self.parts = parts

    def perform(self, context: ld.LaunchContext) -> str:
        return "".join(p.perform(context) for p in self.parts)


class _SubstitutionParser:
    """The launch frontend's substitution grammar: `$(name arg ...)`, arguments separated by
    spaces, quoted with ' or ", and holding substitutions themselves."""

    def __init__(self, text: str, frontend: _XmlFrontend, el: ET.Element) -> None:
        self.text, self.pos, self.frontend, self.el = text, 0, frontend, el

    def error(self, what: str) -> LaunchError:
        return self.frontend.error(self.el, f"{what} in {self.text!r}")

    def parse(self) -> _Template:
        parts = self._until(set())
        return _Template(parts)

    def _until(self, stops: set[str]) -> list[ld.Substitution]:
        parts: list[ld.Substitution] = []
        literal = ""
        while self.pos < len(self.text):
            char = self.text[self.pos]
            if char in stops:
                break
            if self.text.startswith("$(", self.pos):
                if literal:
                    parts.append(ld.TextSubstitution(text=literal))
                    literal = ""
                parts.append(self._substitution())
                continue
            literal += char
            self.pos += 1
        if literal:
            parts.append(ld.TextSubstitution(text=literal))
        return parts

    def _substitution(self) -> ld.Substitution:
        self.pos += 2
        match = re.compile(r"[A-Za-z][\w-]*").match(self.text, self.pos)
        if match is None:
            raise self.error("a substitution $( without a name")
        name = match.group()
        self.pos = match.end()
        args: list[_Template] = []
        while True:
            while self.pos < len(self.text) and self.text[self.pos] == " ":
                self.pos += 1
            if self.pos >= len(self.text):
                raise self.error(f"unterminated $({name}")
            if self.text[self.pos] == ")":
                self.pos += 1
                break
            args.append(self._argument())
        return self._make(name, args)

    def _argument(self) -> _Template:
        quote = self.text[self.pos]
        if quote in "'\"":
            self.pos += 1
            parts = self._until({quote})
            if self.pos >= len(self.text):
                raise self.error(f"unterminated quote {quote}")
            self.pos += 1
            return _Template(parts)
        return _Template(self._until({" ", ")"}))

    def _make(self, name: str, args: list[_Template]) -> ld.Substitution:
        counts = {
            "var": (1, 2), "env": (1, 2), "find-pkg-share": (1, 1), "find-pkg-prefix": (1, 1),
            "eval": (1, 1), "dirname": (0, 0), "filename": (0, 0), "anon": (1, 1),
        }  # fmt: skip
        if name in _RUNS_A_PROGRAM:
            raise self.error(f"$({name}) runs a program or needs a ROS install, which occugrid "
                             "never does")  # fmt: skip
        if name not in counts:
            hint = _ROS1_SUBSTITUTIONS.get(name)
            text = f"unknown substitution $({name})"
            raise self.error(f"{text} ({hint})" if hint else text)
        low, high = counts[name]
        if not low <= len(args) <= high:
            want = str(low) if low == high else f"{low} or {high}"
            raise self.error(f"$({name}) takes {want} argument(s), got {len(args)}")
        first = args[0] if args else None
        default = args[1] if len(args) > 1 else None
        if name == "var":
            return ld.LaunchConfiguration(first, default=default)
        if name == "env":
            return ld.EnvironmentVariable(first, default_value=default)
        if name == "find-pkg-share":
            return ld.FindPackageShare(first)
        if name == "find-pkg-prefix":
            return ld.FindPackagePrefix(first)
        if name == "eval":
            return ld.PythonExpression(first)
        if name == "anon":
            return ld.AnonName(first)
        return ld.ThisLaunchFileDir() if name == "dirname" else ld.ThisLaunchFile()
