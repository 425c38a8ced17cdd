"""The Berkeley lab's ROS 2 package as students make it, resolved the way colcon and ros2 see it.

Students run `ros2 pkg create --build-type ament_python mapping` and put the lab's three files in
it. A submission is that package folder (package.xml, setup.py, `mapping/`, `launch/`), the
folder holding it (`lab6/` with `src/mapping/` or `mapping/`, or a workspace's `src/`), the
starter's flat folder (`occupancy_grid_2d.py`, `mapping_node.py`, `demo.launch.xml` side by
side), or just the `occupancy_grid_2d.py` file. `resolve_ros2_package` finds which, reads the
console_scripts entry points of setup.py (with `ast`, never running it) and setup.cfg, and
fills what the submission lacks from the lab's originals (`lab_package()`): the run imports the
Python package `mapping` from `package_dirs` in order (`import_mapping`), so the submission's
modules come first and the lab's `mapping_node.py` serves a submission that has none.
`ros_version_of` tells a ROS 1 submission from a ROS 2 one.

It reads files only: nothing of the submission is imported or run here, except by
`import_mapping`, which the run calls in its own (sandboxed) process.
"""

from __future__ import annotations

import ast
import configparser
import importlib.util
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from xml.etree import ElementTree as ET

from occugrid import paths
from occugrid.errors import SubmissionError

PACKAGE = "mapping"
MODULE = "occupancy_grid_2d"
LAUNCH_FILE = "demo.launch.xml"
# the lab's launch file as a package may carry it: the course's XML (what the checkoff runs),
# else a Python launch file of the same name (`ros2 launch mapping demo.launch.py`)
LAUNCH_FILES = (LAUNCH_FILE, "demo.launch.py")
# what colcon, an editor or git leave beside a package, never part of it
_SKIP_DIRS = {"build", "install", "log", "__pycache__", ".git", ".venv", "venv", ".vscode"}


@dataclass
class Ros2Package:
    """The files a ROS 2 run uses, and which came from the lab's originals."""

    name: str  # "mapping"
    root: Path  # the submission's package folder (or flat folder), or the lab's
    python_paths: list[Path]  # sys.path entries: the folders holding `mapping/`, the lab's last
    entry_points: dict[str, str]  # console_scripts: executable -> "module:function"
    borrowed: list[str] = field(default_factory=list)  # files taken from the lab's originals
    package_dirs: list[Path] = field(default_factory=list)  # the folders of package `mapping`
    modules: dict[str, Path] = field(default_factory=dict)  # `mapping.X` given as another file
    lab: Path | None = None  # the lab's package, where what the submission lacks comes from

    def find_launch(self, name: str) -> Path:
        """The launch file `name` found by file name anywhere in the package, as `ros2 launch`
        finds it in the share folder; the lab's when the submission has none; SubmissionError
        when there are two."""
        for folder in dict.fromkeys(p for p in (self.root, self.lab) if p is not None):
            found = _find_files(folder, name)
            if len(found) > 1:
                listing = ", ".join(str(f.relative_to(folder)) for f in found)
                msg = (
                    f"{folder}: {len(found)} launch files named {name} ({listing}); ros2 launch "
                    "refuses to choose: keep one"
                )
                raise SubmissionError(msg)
            if found:
                return found[0]
        msg = f"{self.root}: no launch file named {name} in the package (nor in the lab's)"
        raise SubmissionError(msg)

    def own_launch_name(self) -> str:
        """The name of the lab's launch file this package carries (`LAUNCH_FILES`, the XML
        first); the XML's, to be found in the lab's, when it carries neither."""
        if self.root != self.lab:
            for name in LAUNCH_FILES:
                if _find_files(self.root, name):
                    return name
        return LAUNCH_FILE

    def entry_point(self, executable: str) -> tuple[str, str]:
        """The (module, function) of console script `executable` (a launch `exec=`);
        SubmissionError when setup.py has none or it names a module the package lacks."""
        if executable not in self.entry_points:
            known = ", ".join(sorted(self.entry_points)) or "none"
            msg = (
                f"{self.root / 'setup.py'}: no console_scripts entry point '{executable}' (the "
                f"launch file's exec=); it has: {known}"
            )
            stem = executable.removesuffix(".py")
            if stem != executable and stem in self.entry_points:
                msg += f' (ROS 2 runs the console script: exec="{stem}")'
            raise SubmissionError(msg)
        target = self.entry_points[executable]
        module, _, function = target.partition(":")
        module, function = module.strip(), function.strip()
        if not function:
            msg = f"{self.root / 'setup.py'}: entry point '{executable} = {target}' lacks :function"
            raise SubmissionError(msg)
        if self.module_file(module) is None:
            msg = (
                f"{self.root / 'setup.py'}: entry point '{executable} = {target}' names module "
                f"{module}, which the package does not have"
            )
            raise SubmissionError(msg)
        return module, function

    def module_file(self, module: str) -> Path | None:
        """The file `import module` would load (`mapping.X` from the package's folders)."""
        parts = module.split(".")
        if parts[0] != self.name:
            return None
        if len(parts) == 1:
            inits = [d / "__init__.py" for d in self.package_dirs]
            return next((f for f in inits if f.is_file()), None)
        if len(parts) == 2 and parts[1] in self.modules:
            return self.modules[parts[1]]
        rel = Path(*parts[1:])
        for folder in self.package_dirs:
            for candidate in (folder / rel.with_suffix(".py"), folder / rel / "__init__.py"):
                if candidate.is_file():
                    return candidate
        return None


def lab_package() -> Path:
    """The lab's original ROS 2 package (student_template/berkeley_ros2/mapping)."""
    return paths.template_solution("berkeley_ros2")


def resolve_ros2_package(solution: Path | None) -> Ros2Package:
    """The package of a ROS 2 submission (None: the lab's own), in any layout students make."""
    lab = lab_package()
    lab_points = entry_points_of(lab)
    if solution is None:
        return Ros2Package(PACKAGE, lab, [lab], lab_points, [], [lab / PACKAGE], {}, lab)
    solution = Path(solution)
    if solution.is_file():
        if solution.suffix != ".py":
            msg = f"{solution}: not a Python file (give the {PACKAGE} package or {MODULE}.py)"
            raise SubmissionError(msg)
        borrowed = [f"{PACKAGE}/mapping_node.py", f"launch/{LAUNCH_FILE}", "setup.py"]
        return Ros2Package(
            PACKAGE, lab, [lab], lab_points, borrowed, [lab / PACKAGE], {MODULE: solution}, lab
        )
    if not solution.is_dir():
        msg = f"{solution}: no such file or folder"
        raise SubmissionError(msg)
    root = _package_root(solution)
    if root is None:
        return _flat_package(solution, lab, lab_points)
    name = _package_name(root)
    if name != PACKAGE:
        msg = (
            f"{root}: the package is named '{name}', not '{PACKAGE}' (the launch file runs "
            f'pkg="{PACKAGE}" and mapping_node.py imports {PACKAGE}.{MODULE}): rename it'
        )
        raise SubmissionError(msg)
    own = root / PACKAGE
    if not (own / f"{MODULE}.py").is_file():
        elsewhere = _find_files(root, f"{MODULE}.py")
        where = f"; it is at {elsewhere[0]}, where colcon does not install it" if elsewhere else ""
        msg = (
            f"{root}: the package has no {PACKAGE}/{MODULE}.py (ros2 pkg create makes the "
            f"{PACKAGE}/ folder: put {MODULE}.py in it){where}"
        )
        raise SubmissionError(msg)
    borrowed = []
    points = entry_points_of(root)
    if not (root / "setup.py").is_file() and not points:
        borrowed.append("setup.py")
        points = lab_points
    for rel in (f"{PACKAGE}/__init__.py", f"{PACKAGE}/mapping_node.py"):
        if not (root / rel).is_file():
            borrowed.append(rel)
    if not any(_find_files(root, name) for name in LAUNCH_FILES):
        borrowed.append(f"launch/{LAUNCH_FILE}")
    return Ros2Package(PACKAGE, root, [root, lab], points, borrowed, [own, lab / PACKAGE], {}, lab)


def _flat_package(folder: Path, lab: Path, lab_points: dict[str, str]) -> Ros2Package:
    """The starter's flat folder: the lab's files side by side, no package.xml or setup.py."""
    if not (folder / f"{MODULE}.py").is_file():
        msg = (
            f"{folder}: neither a ROS 2 package (no package.xml or setup.py in it or below) nor "
            f"a folder with {MODULE}.py: give the {PACKAGE} package folder or {MODULE}.py"
        )
        raise SubmissionError(msg)
    borrowed = ["setup.py"]
    for name in ("__init__.py", "mapping_node.py"):
        if not (folder / name).is_file():
            borrowed.append(f"{PACKAGE}/{name}")
    if not any(_find_files(folder, name) for name in LAUNCH_FILES):
        borrowed.append(f"launch/{LAUNCH_FILE}")
    return Ros2Package(
        PACKAGE, folder, [lab], lab_points, borrowed, [folder, lab / PACKAGE], {}, lab
    )


def import_mapping(package: Ros2Package) -> ModuleType:
    """Import the Python package `mapping` of `package` (in the run's process, the ROS 2
    stand-ins on sys.path): its `__path__` is `package_dirs`, so `mapping.X` is the
    submission's X when it has one, else the lab's; `modules` are preloaded as `mapping.X`."""
    init = package.module_file(package.name)
    spec = importlib.util.spec_from_file_location(
        package.name,
        init if init is not None else package.package_dirs[0] / "__init__.py",
        submodule_search_locations=[str(d) for d in package.package_dirs],
    )
    if spec is None or spec.loader is None:
        msg = f"{package.root}: the {package.name} package cannot be imported"
        raise SubmissionError(msg)
    module = importlib.util.module_from_spec(spec)
    sys.modules[package.name] = module
    if init is not None:
        spec.loader.exec_module(module)
    for name, path in package.modules.items():
        sub_spec = importlib.util.spec_from_file_location(f"{package.name}.{name}", path)
        if sub_spec is None or sub_spec.loader is None:
            msg = f"{path}: cannot be imported as {package.name}.{name}"
            raise SubmissionError(msg)
        sub = importlib.util.module_from_spec(sub_spec)
        sys.modules[f"{package.name}.{name}"] = sub
        setattr(module, name, sub)
        sub_spec.loader.exec_module(sub)
    return module


# -- reading the package's files ----------------------------------------------------------------


def _walk(folder: Path) -> list[Path]:
    """Every file under `folder`, skipping what colcon, git and editors leave there."""
    found = []
    for top, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if d not in _SKIP_DIRS and not d.startswith("."))
        found += [Path(top) / f for f in sorted(files)]
    return found


def _find_files(folder: Path, name: str) -> list[Path]:
    return [f for f in _walk(folder) if f.name == name]


def _package_root(folder: Path) -> Path | None:
    """The package folder in `folder` (itself, or below: `src/mapping/`, `mapping/`), the one
    named `mapping` when there are several; None when there is none."""
    roots = sorted(
        {f.parent for f in _walk(folder) if f.name in ("package.xml", "setup.py")},
        key=lambda p: (len(p.parts), str(p)),
    )
    if not roots:
        return None
    if len(roots) == 1:
        return roots[0]
    named = [r for r in roots if _package_name(r) == PACKAGE]
    if len(named) == 1:
        return named[0]
    listing = ", ".join(f"{r.relative_to(folder)} ({_package_name(r)})" for r in roots)
    if not named:
        msg = f"{folder}: {len(roots)} packages and none named '{PACKAGE}': {listing}"
    else:
        msg = f"{folder}: {len(named)} packages named '{PACKAGE}': {listing}; keep one"
    raise SubmissionError(msg)


def _package_name(root: Path) -> str:
    """The package's name: package.xml's <name>, else setup.py's name=, else the folder's."""
    manifest = root / "package.xml"
    if manifest.is_file():
        try:
            name = ET.parse(manifest).getroot().findtext("name")
        except ET.ParseError as exc:
            msg = f"{manifest}:{exc.position[0]}: malformed XML ({exc})"
            raise SubmissionError(msg) from None
        if name:
            return name.strip()
    setup = root / "setup.py"
    if setup.is_file():
        name = _setup_keywords(setup).get("name")
        if isinstance(name, str):
            return name
    return root.name


def entry_points_of(root: Path) -> dict[str, str]:
    """console_scripts of the package at `root`: setup.py's `entry_points` read with `ast` (never
    run); without one, setup.cfg's [options.entry_points] (setuptools lets setup()'s keyword
    replace the file's option)."""
    setup = root / "setup.py"
    entry = _setup_keywords(setup).get("entry_points") if setup.is_file() else None
    if isinstance(entry, dict):
        scripts = entry.get("console_scripts", [])
        lines = scripts.splitlines() if isinstance(scripts, str) else scripts
        return _console_scripts([s for s in lines if isinstance(s, str)], setup)
    cfg = root / "setup.cfg"
    if not cfg.is_file():
        return {}
    parser = configparser.ConfigParser(interpolation=None)
    try:
        parser.read(cfg)
    except configparser.Error as exc:
        msg = f"{cfg}: not a valid setup.cfg ({str(exc).splitlines()[0]})"
        raise SubmissionError(msg) from None
    text = parser.get("options.entry_points", "console_scripts", fallback="")
    return _console_scripts(text.splitlines(), cfg)


def _console_scripts(lines: list[str], where: Path) -> dict[str, str]:
    points = {}
    for line in lines:
        if not line.strip():
            continue
        name, sep, target = line.partition("=")
        if not sep or not name.strip() or not target.strip():
            msg = f"{where}: console_scripts entry {line.strip()!r} is not 'name = module:function'"
            raise SubmissionError(msg)
        points[name.strip()] = target.strip()
    return points


def _setup_keywords(setup: Path) -> dict[str, object]:
    """The literal keyword arguments of setup.py's setup(...) call, its module-level names
    (package_name = 'mapping') and string concatenation and f-strings resolved."""
    try:
        tree = ast.parse(setup.read_text(), filename=str(setup))
    except SyntaxError as exc:
        msg = f"{setup}:{exc.lineno}: syntax error: {exc.msg}"
        raise SubmissionError(msg) from None
    names: dict[str, object] = {}
    for stmt in tree.body:
        if isinstance(stmt, ast.Assign) and len(stmt.targets) == 1:
            target = stmt.targets[0]
            if isinstance(target, ast.Name):
                value = _literal(stmt.value, names)
                if value is not _UNKNOWN:
                    names[target.id] = value
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and _call_name(node.func) == "setup":
            out = {}
            for keyword in node.keywords:
                if keyword.arg is not None:
                    value = _literal(keyword.value, names)
                    if value is not _UNKNOWN:
                        out[keyword.arg] = value
            return out
    return {}


_UNKNOWN = object()


def _call_name(func: ast.expr) -> str | None:
    if isinstance(func, ast.Name):
        return func.id
    return func.attr if isinstance(func, ast.Attribute) else None


def _literal(node: ast.expr, names: dict[str, object]) -> object:
    """The value of a literal expression (strings, lists, dicts, names bound to literals,
    `+` of strings, f-strings of those); _UNKNOWN for anything else."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        return names.get(node.id, _UNKNOWN)
    if isinstance(node, ast.List | ast.Tuple):
        items = [_literal(e, names) for e in node.elts]
        return _UNKNOWN if _UNKNOWN in items else items
    if isinstance(node, ast.Dict):
        keys = [_literal(k, names) if k is not None else _UNKNOWN for k in node.keys]
        values = [_literal(v, names) for v in node.values]
        if _UNKNOWN in keys or _UNKNOWN in values:
            return {k: v for k, v in zip(keys, values, strict=True) if _UNKNOWN not in (k, v)}
        return dict(zip(keys, values, strict=True))
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        left, right = _literal(node.left, names), _literal(node.right, names)
        if isinstance(left, str) and isinstance(right, str):
            return left + right
        if isinstance(left, list) and isinstance(right, list):
            return left + right
        return _UNKNOWN
    if isinstance(node, ast.JoinedStr):
        parts = []
        for value in node.values:
            part = _literal(value.value if isinstance(value, ast.FormattedValue) else value, names)
            if not isinstance(part, str | int | float):
                return _UNKNOWN
            parts.append(str(part))
        return "".join(parts)
    return _UNKNOWN


# -- which ROS ----------------------------------------------------------------------------------

_ROS2_IMPORT = re.compile(r"^\s*(?:import|from)\s+rclpy\b", re.MULTILINE)
_ROS1_IMPORT = re.compile(r"^\s*(?:import|from)\s+rospy\b", re.MULTILINE)


def ros_version_of(solution: Path | None) -> int:
    """1 or 2: the ROS a submission is written for. Its Python imports decide (rclpy or rospy),
    then package.xml's build type (ament_python, or catkin), then its launch files' dialect
    (*.launch.xml / *.launch.py, or *.launch); 1 when nothing says. None is the kit's own
    template: the ROS 1 one, or the ROS 2 one in a kit that holds only that (the ROS 2 form's
    student bundle)."""
    if solution is None:
        templates = paths.kit_root() / "student_template"
        only_ros2 = not (templates / "berkeley").exists() and (templates / "berkeley_ros2").exists()
        return 2 if only_ros2 else 1
    solution = Path(solution)
    files = [solution] if solution.is_file() else _walk(solution) if solution.is_dir() else []
    sources = [f for f in files if f.suffix == ".py" and not f.name.endswith(".launch.py")]
    texts = [f.read_text(errors="replace") for f in sources if f.name != "setup.py"]
    ros2 = any(_ROS2_IMPORT.search(t) for t in texts)
    ros1 = any(_ROS1_IMPORT.search(t) for t in texts)
    if ros2 != ros1:
        return 2 if ros2 else 1
    for manifest in (f for f in files if f.name == "package.xml"):
        text = manifest.read_text(errors="replace")
        if "ament_python" in text or "ament_cmake" in text:
            return 2
        if "catkin" in text:
            return 1
    if any(f.name.endswith((".launch.xml", ".launch.py")) for f in files):
        return 2
    return 1
