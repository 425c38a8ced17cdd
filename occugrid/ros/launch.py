"""roslaunch XML as the labs use it: args, params, nodes, groups, remaps, includes, substitutions.

`load_launch(path, overrides, packages)` reads a launch file the way roslaunch does and returns a
`LaunchConfig`: the parameters it would put on the parameter server (full name -> typed value)
and the nodes it would start (name, package, type, namespace, remaps, args, output). It never
starts a process or runs a command: `<param command=...>`, `$(eval ...)` and `binfile` are
rejected with a `LaunchError` that says so.

Supported as roslaunch has them: `<arg name default|value>` (command-line `name:=value`
overrides only args without `value`), `<param name value|textfile type>` with roslaunch's
'auto' typing ("10" -> int, "0.1" -> float, "true" -> bool, else str), `<rosparam>` loading
YAML (inline or `file=`), `<node>` with nested `<param>`, `<rosparam>`, `<remap>`, `<env>`,
`<group ns>`, scoped `<remap>`, `<include file ns pass_all_args>` with `<arg>`s, `if`/`unless`,
and the substitutions `$(arg)`, `$(find)`, `$(env)`, `$(optenv)`, `$(dirname)`, `$(anon)`.
Differences: an include's relative `file` is taken relative to the including file (roslaunch:
the working directory), and a command-line override of an arg the file does not declare is an
error (roslaunch ignores it silently; here it is almost always a typo).
"""

from __future__ import annotations

import os
import re
import shlex
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET
from xml.parsers import expat

from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from occugrid.errors import LaunchError
from occugrid.ros.node import SEP, auto_type, canonicalize, ns_join

_SUBSTITUTION = re.compile(r"\$\(([^()]*)\)")
_NODE_ATTRS = {
    "pkg",
    "type",
    "name",
    "args",
    "ns",
    "output",
    "respawn",
    "respawn_delay",
    "required",
    "launch-prefix",
    "machine",
    "cwd",
    "clear_params",
}


@dataclass
class LaunchNode:
    """A node roslaunch would start."""

    name: str
    pkg: str
    type: str
    namespace: str
    args: list[str]
    output: str
    remaps: list[tuple[str, str]]
    env: dict[str, str]
    required: bool
    file: str
    line: int

    @property
    def base_name(self) -> str:
        return self.name.rsplit(SEP, 1)[1]

    def argv(self) -> list[str]:
        """The node's command line after the program, as roslaunch builds it: its `args`, its
        remaps as `from:=to`, then `__name:=` (and `__ns:=` when it is in a namespace)."""
        out = [*self.args, *(f"{src}:={dst}" for src, dst in self.remaps)]
        out.append(f"__name:={self.base_name}")
        if self.namespace != SEP:
            out.append(f"__ns:={self.namespace}")
        return out


@dataclass
class LaunchConfig:
    """What a launch file resolves to."""

    params: dict[str, Any]
    nodes: list[LaunchNode]
    args: dict[str, str | None]
    files: list[str]
    warnings: list[str] = field(default_factory=list)

    def node(self, name: str) -> LaunchNode:
        """The node called `name` (full name, or base name when that is unique)."""
        for candidate in self.nodes:
            if name in (candidate.name, candidate.base_name):
                return candidate
        known = ", ".join(n.name for n in self.nodes) or "none"
        msg = f"the launch file starts no node named {name!r} (nodes: {known})"
        raise LaunchError(msg)


def parse_overrides(argv: Iterable[str]) -> dict[str, str]:
    """`name:=value` command-line arguments as a dict (LaunchError for anything else)."""
    overrides = {}
    for item in argv:
        name, sep, value = item.partition(":=")
        if not sep or not name:
            msg = f"launch argument {item!r} is not of the form name:=value"
            raise LaunchError(msg)
        overrides[name] = value
    return overrides


def load_launch(
    path: str | Path,
    overrides: Mapping[str, str] | None = None,
    packages: Mapping[str, str | Path] | None = None,
) -> LaunchConfig:
    """Resolve the launch file at `path` with command-line `overrides` (`{name: value}`);
    `$(find pkg)` looks `pkg` up in `packages` (`{name: directory}`), then among the
    directories above the launch file."""
    loader = _Loader({k: Path(v) for k, v in (packages or {}).items()})
    top = Path(path)
    given = dict(overrides or {})
    ctx = _Context(ns=SEP, args=dict(given), file=top, passed=set(given))
    loader.load(top, ctx)
    unknown = sorted(set(given) - ctx.declared)
    if unknown:
        declared = ", ".join(sorted(ctx.declared)) or "none"
        msg = (
            f"{top}: no arg named {', '.join(repr(u) for u in unknown)} in this launch file "
            f"(it declares: {declared})"
        )
        raise LaunchError(msg)
    return LaunchConfig(
        params=loader.params,
        nodes=loader.nodes,
        args={name: ctx.args.get(name) for name in ctx.names},
        files=[str(f) for f in loader.files],
        warnings=loader.warnings,
    )


@dataclass
class _Context:
    """The scope a tag is read in: namespace, visible args, scoped remaps and env."""

    ns: str
    args: dict[str, str | None]
    file: Path
    passed: set[str] = field(default_factory=set)
    remaps: list[tuple[str, str]] = field(default_factory=list)
    env: dict[str, str] = field(default_factory=dict)
    names: list[str] = field(default_factory=list)
    declared: set[str] = field(default_factory=set)
    node: str | None = None

    def child(self, ns: str | None = None) -> _Context:
        """A group's scope: args declared inside stay inside (`declared` is per file)."""
        return _Context(
            ns=_join_ns(self.ns, ns) if ns else self.ns,
            args=dict(self.args),
            file=self.file,
            passed=self.passed,
            remaps=list(self.remaps),
            env=dict(self.env),
            names=list(self.names),
            declared=self.declared,
            node=self.node,
        )


def _join_ns(ns: str, sub: str) -> str:
    joined = canonicalize(sub if sub.startswith(SEP) else ns + sub)
    return joined if joined == SEP else joined + SEP


class _Loader:
    def __init__(self, packages: Mapping[str, Path]) -> None:
        self.packages = packages
        self.params: dict[str, Any] = {}
        self.nodes: list[LaunchNode] = []
        self.files: list[Path] = []
        self.warnings: list[str] = []
        self.lines: dict[ET.Element, int] = {}
        self._anon: dict[str, str] = {}
        self._stack: list[Path] = []

    def load(self, path: Path, ctx: _Context) -> None:
        if any(path.resolve() == f.resolve() for f in self._stack):
            msg = f"{path}: the launch file includes itself"
            raise LaunchError(msg)
        self._stack.append(path)
        self.recurse(self.parse(path), ctx)
        self._stack.pop()

    # -- XML with line numbers ---------------------------------------------------------------

    def parse(self, path: Path) -> ET.Element:
        root, lines = read_launch_xml(path)
        self.files.append(path)
        self.lines.update(lines)
        return root

    def _where(self, el: ET.Element, ctx: _Context) -> str:
        return f"{ctx.file}:{self.lines.get(el, 0)}"

    def _error(self, el: ET.Element, ctx: _Context, text: str) -> LaunchError:
        return LaunchError(f"{self._where(el, ctx)}: {text}")

    # -- substitutions -----------------------------------------------------------------------

    def subst(self, text: str, el: ET.Element, ctx: _Context) -> str:
        def replace(match: re.Match[str]) -> str:
            return self._substitute(match.group(1).split(), el, ctx)

        out = _SUBSTITUTION.sub(replace, text)
        if "$(" in out:
            raise self._error(el, ctx, f"unterminated or nested substitution in {text!r}")
        return out

    def _substitute(self, words: list[str], el: ET.Element, ctx: _Context) -> str:
        if not words:
            raise self._error(el, ctx, "empty substitution $()")
        command, rest = words[0], words[1:]
        if command == "arg":
            if len(rest) != 1:
                raise self._error(el, ctx, "$(arg var) must name exactly one arg")
            name = rest[0]
            if name not in ctx.args:
                raise self._error(el, ctx, f"arg '{name}' is not defined")
            value = ctx.args[name]
            if value is None:
                how = f"pass {name}:=VALUE" if ctx.file == self.files[0] else "pass it with <arg>"
                raise self._error(el, ctx, f"required arg '{name}' has no value: {how}")
            return value
        if command == "find":
            if len(rest) != 1:
                raise self._error(el, ctx, "$(find pkg) must name exactly one package")
            return str(self._find(rest[0], el, ctx))
        if command in ("env", "optenv"):
            if not rest:
                raise self._error(el, ctx, f"$({command} VAR) must name a variable")
            if rest[0] in os.environ:
                return os.environ[rest[0]]
            if command == "optenv":
                return " ".join(rest[1:])
            raise self._error(el, ctx, f"environment variable '{rest[0]}' is not set")
        if command == "dirname":
            return str(ctx.file.resolve().parent)
        if command == "anon":
            if len(rest) != 1:
                raise self._error(el, ctx, "$(anon name) must give exactly one name")
            return self._anon.setdefault(rest[0], f"{rest[0]}_anon{len(self._anon) + 1}")
        if command == "eval":
            raise self._error(
                el, ctx, "$(eval ...) is not supported by occugrid: use $(arg ...) and values"
            )
        raise self._error(el, ctx, f"unknown substitution $({' '.join(words)})")

    def _find(self, pkg: str, el: ET.Element, ctx: _Context) -> Path:
        if pkg in self.packages:
            return self.packages[pkg]
        for parent in ctx.file.resolve().parents:
            manifest = parent / "package.xml"
            if parent.name == pkg or (
                manifest.is_file() and f"<name>{pkg}</name>" in manifest.read_text(errors="replace")
            ):
                return parent
        known = ", ".join(sorted(self.packages)) or "none given"
        raise self._error(el, ctx, f"$(find {pkg}): package '{pkg}' not found (known: {known})")

    # -- attributes --------------------------------------------------------------------------

    def attr(self, el: ET.Element, ctx: _Context, name: str, required: bool = False) -> str | None:
        if name not in el.attrib:
            if required:
                raise self._error(el, ctx, f"<{el.tag}> tag is missing required attribute '{name}'")
            return None
        return self.subst(el.attrib[name], el, ctx)

    def _check_attrs(self, el: ET.Element, ctx: _Context, allowed: set[str]) -> None:
        for name in el.attrib:
            if name not in allowed and name not in ("if", "unless"):
                self.warnings.append(
                    f"{self._where(el, ctx)}: unknown <{el.tag}> attribute '{name}'"
                )

    def _enabled(self, el: ET.Element, ctx: _Context) -> bool:
        if "if" in el.attrib and "unless" in el.attrib:
            raise self._error(el, ctx, "cannot set both 'if' and 'unless' on the same tag")
        for key, want in (("if", True), ("unless", False)):
            if key in el.attrib:
                value = self.subst(el.attrib[key], el, ctx).strip().lower()
                if value not in ("true", "1", "false", "0"):
                    raise self._error(el, ctx, f"invalid boolean value for '{key}': {value!r}")
                return (value in ("true", "1")) == want
        return True

    # -- tags --------------------------------------------------------------------------------

    def recurse(self, parent: ET.Element, ctx: _Context) -> None:
        for el in parent:
            if not self._enabled(el, ctx):
                continue
            handler = getattr(self, f"_tag_{el.tag}", None)
            if handler is None:
                self.warnings.append(f"{self._where(el, ctx)}: unrecognized tag <{el.tag}>")
                continue
            handler(el, ctx)

    def _tag_arg(self, el: ET.Element, ctx: _Context) -> None:
        self._check_attrs(el, ctx, {"name", "default", "value", "doc"})
        name = self.attr(el, ctx, "name", required=True)
        assert name is not None
        if "default" in el.attrib and "value" in el.attrib:
            raise self._error(el, ctx, "<arg> tag must have one and only one of value/default")
        if name in ctx.names:
            raise self._error(el, ctx, f"arg '{name}' has already been declared")
        ctx.names.append(name)
        ctx.declared.add(name)
        value = self.attr(el, ctx, "value")
        default = self.attr(el, ctx, "default")
        if value is not None:
            if name in ctx.passed:
                raise self._error(
                    el, ctx, f"cannot override arg '{name}', which has already been set"
                )
            ctx.args[name] = value
        elif default is not None:
            if name not in ctx.passed:
                ctx.args[name] = default
        else:
            ctx.args.setdefault(name, None)

    def _tag_group(self, el: ET.Element, ctx: _Context) -> None:
        self._check_attrs(el, ctx, {"ns", "clear_params"})
        self.recurse(el, ctx.child(self.attr(el, ctx, "ns")))

    def _tag_remap(
        self, el: ET.Element, ctx: _Context, into: list[tuple[str, str]] | None = None
    ) -> None:
        self._check_attrs(el, ctx, {"from", "to"})
        src = self.attr(el, ctx, "from", required=True)
        dst = self.attr(el, ctx, "to", required=True)
        assert src is not None and dst is not None
        if not src or not dst:
            raise self._error(el, ctx, "<remap> 'from' and 'to' must not be empty")
        (ctx.remaps if into is None else into).append((src, dst))

    def _tag_env(self, el: ET.Element, ctx: _Context, into: dict[str, str] | None = None) -> None:
        self._check_attrs(el, ctx, {"name", "value"})
        name = self.attr(el, ctx, "name", required=True)
        value = self.attr(el, ctx, "value", required=True)
        assert name is not None and value is not None
        (ctx.env if into is None else into)[name] = value

    def _tag_machine(self, el: ET.Element, ctx: _Context) -> None:
        self.warnings.append(f"{self._where(el, ctx)}: <machine> ignored: everything runs here")

    def _tag_test(self, el: ET.Element, ctx: _Context) -> None:
        self.warnings.append(f"{self._where(el, ctx)}: <test> ignored: occugrid runs no rostests")

    def _param_name(self, el: ET.Element, ctx: _Context, name: str) -> str:
        if name.startswith("~"):
            if ctx.node is None:
                raise self._error(el, ctx, f"private parameter '{name}' outside a <node>")
            return canonicalize(ctx.node + SEP + name[1:])
        if ctx.node is not None and not name.startswith(SEP):
            return canonicalize(ctx.node + SEP + name)
        return canonicalize(ns_join(ctx.ns, name))

    def _tag_param(self, el: ET.Element, ctx: _Context) -> None:
        self._check_attrs(el, ctx, {"name", "value", "type", "textfile", "binfile", "command"})
        name = self.attr(el, ctx, "name", required=True)
        assert name is not None
        if not name or (name.endswith(SEP) and name != SEP):
            raise self._error(el, ctx, f"invalid <param> name {name!r}")
        if "command" in el.attrib:
            raise self._error(
                el,
                ctx,
                f"param '{name}': command= runs a program, which occugrid never does: use value=",
            )
        if "binfile" in el.attrib:
            raise self._error(el, ctx, f"param '{name}': binfile= is not supported: use value=")
        ptype = (self.attr(el, ctx, "type") or "auto").lower()
        textfile = self.attr(el, ctx, "textfile")
        if textfile is not None:
            try:
                text = (ctx.file.parent / textfile).read_text()
            except OSError as exc:
                raise self._error(
                    el, ctx, f"param '{name}': cannot read textfile {textfile!r} ({exc.strerror})"
                ) from None
            value: Any = text
        else:
            raw = self.attr(el, ctx, "value")
            if raw is None:
                raise self._error(el, ctx, f"<param> '{name}' needs a value= (or textfile=)")
            value = self._convert(raw.strip(), ptype, name, el, ctx)
        self.params[self._param_name(el, ctx, name)] = value

    def _convert(self, raw: str, ptype: str, name: str, el: ET.Element, ctx: _Context) -> Any:
        try:
            if ptype == "auto":
                return auto_type(raw)
            if ptype in ("str", "string"):
                return raw
            if ptype == "int":
                return int(raw)
            if ptype == "double":
                return float(raw)
            if ptype in ("bool", "boolean"):
                low = raw.lower()
                if low in ("true", "1", "false", "0"):
                    return low in ("true", "1")
                raise ValueError(raw)
            if ptype == "yaml":
                return _load_yaml(raw)
        except ValueError:
            raise self._error(el, ctx, f"param '{name}': {raw!r} is not a valid {ptype}") from None
        raise self._error(
            el, ctx, f"param '{name}': unknown type '{ptype}' (str, int, double, bool, yaml, auto)"
        )

    def _tag_rosparam(self, el: ET.Element, ctx: _Context) -> None:
        self._check_attrs(el, ctx, {"command", "file", "param", "ns", "subst_value"})
        command = self.attr(el, ctx, "command") or "load"
        if command != "load":
            raise self._error(
                el, ctx, f"<rosparam command='{command}'> is not supported: only load"
            )
        file = self.attr(el, ctx, "file")
        if file is not None:
            try:
                text = (ctx.file.parent / file).read_text()
            except OSError as exc:
                raise self._error(
                    el, ctx, f"cannot read rosparam file {file!r} ({exc.strerror})"
                ) from None
        else:
            text = el.text or ""
        if (self.attr(el, ctx, "subst_value") or "false").lower() in ("true", "1"):
            text = self.subst(text, el, ctx)
        try:
            data = _load_yaml(text)
        except ValueError as exc:
            raise self._error(el, ctx, f"<rosparam>: invalid YAML ({exc})") from None
        sub = ctx.child(self.attr(el, ctx, "ns"))
        param = self.attr(el, ctx, "param")
        if param is None and not isinstance(data, dict):
            if data is None:
                return
            raise self._error(el, ctx, "'param' attribute must be set for non-dictionary values")
        base = self._param_name(el, sub, param) if param else self._param_name(el, sub, "")
        self._add_tree(base, data)

    def _add_tree(self, name: str, value: Any) -> None:
        if isinstance(value, dict):
            for key, sub in value.items():
                self._add_tree(canonicalize(f"{name}{SEP}{key}"), sub)
        else:
            self.params[canonicalize(name) or SEP] = value

    def _tag_node(self, el: ET.Element, ctx: _Context) -> None:
        self._check_attrs(el, ctx, _NODE_ATTRS)
        pkg = self.attr(el, ctx, "pkg", required=True)
        ntype = self.attr(el, ctx, "type", required=True)
        name = self.attr(el, ctx, "name", required=True)
        assert pkg is not None and ntype is not None and name is not None
        if not name or SEP in name:
            raise self._error(el, ctx, f"node name {name!r} must be a base name (no namespace)")
        sub = ctx.child(self.attr(el, ctx, "ns"))
        full = canonicalize(sub.ns + name)
        if any(n.name == full for n in self.nodes):
            raise self._error(el, ctx, f"roslaunch file contains multiple nodes named [{full}]")
        sub.node = full
        remaps = list(ctx.remaps)
        env = dict(ctx.env)
        for child in el:
            if not self._enabled(child, sub):
                continue
            if child.tag == "param":
                self._tag_param(child, sub)
            elif child.tag == "rosparam":
                self._tag_rosparam(child, sub)
            elif child.tag == "remap":
                self._tag_remap(child, sub, into=remaps)
            elif child.tag == "env":
                self._tag_env(child, sub, into=env)
            else:
                raise self._error(child, sub, f"<{child.tag}> is not allowed inside <node>")
        output = self.attr(el, ctx, "output") or "log"
        if output not in ("log", "screen"):
            raise self._error(el, ctx, f"output must be 'log' or 'screen', not {output!r}")
        required = (self.attr(el, ctx, "required") or "false").lower() in ("true", "1")
        self.nodes.append(
            LaunchNode(
                name=full,
                pkg=pkg,
                type=ntype,
                namespace=sub.ns,
                args=shlex.split(self.attr(el, ctx, "args") or ""),
                output=output,
                remaps=remaps,
                env=env,
                required=required,
                file=str(ctx.file),
                line=self.lines.get(el, 0),
            )
        )

    def _tag_include(self, el: ET.Element, ctx: _Context) -> None:
        self._check_attrs(el, ctx, {"file", "ns", "clear_params", "pass_all_args"})
        file = self.attr(el, ctx, "file", required=True)
        assert file is not None
        path = Path(file)
        if not path.is_absolute():
            path = ctx.file.parent / path
        pass_all = (self.attr(el, ctx, "pass_all_args") or "false").lower() in ("true", "1")
        passed: dict[str, str | None] = (
            {k: v for k, v in ctx.args.items() if v is not None} if pass_all else {}
        )
        for child in el:
            if not self._enabled(child, ctx):
                continue
            if child.tag == "arg":
                name = self.attr(child, ctx, "name", required=True)
                value = self.attr(child, ctx, "value")
                if value is None:
                    value = self.attr(child, ctx, "default")
                if name is None or value is None:
                    raise self._error(
                        child, ctx, f"<arg name='{name}'> inside <include> needs a value"
                    )
                passed[name] = value
            elif child.tag != "env":
                raise self._error(child, ctx, f"<{child.tag}> is not allowed inside <include>")
        inner = _Context(
            ns=_join_ns(ctx.ns, self.attr(el, ctx, "ns") or ""),
            args=dict(passed),
            file=path,
            passed=set(passed),
            remaps=list(ctx.remaps),
            env=dict(ctx.env),
        )
        self.load(path, inner)
        unused = sorted(set(passed) - inner.declared)
        if unused and not pass_all:
            raise self._error(el, ctx, f"unused args [{', '.join(unused)}] for include of [{path}]")


def read_launch_xml(path: Path) -> tuple[ET.Element, dict[ET.Element, int]]:
    """A launch file's XML (root `<launch>`) and the line of each element; LaunchError naming the
    file and line when it cannot be read or parsed."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        msg = f"{path}: cannot read the launch file ({exc.strerror or exc})"
        raise LaunchError(msg) from None
    lines: dict[ET.Element, int] = {}
    builder = ET.TreeBuilder()
    parser = expat.ParserCreate()

    def start(tag: str, attrs: dict[str, str]) -> None:
        lines[builder.start(tag, attrs)] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        reason = expat.ErrorString(exc.code)
        msg = f"{path}:{exc.lineno}: malformed XML: {reason} (column {exc.offset + 1})"
        raise LaunchError(msg) from None
    root = builder.close()
    if root.tag != "launch":
        msg = f"{path}:{lines[root]}: the root tag must be <launch>, not <{root.tag}>"
        raise LaunchError(msg)
    return root, lines


def _load_yaml(text: str) -> Any:
    """YAML as rosparam reads it (YAML 1.1 safe load), with ruamel.yaml (rosbags depends on it)."""
    yaml = YAML(typ="safe", pure=True)
    yaml.version = (1, 1)
    try:
        return yaml.load(text)
    except YAMLError as exc:
        raise ValueError(str(exc).replace("\n", " ")) from None
