"""The student bundle of a lab, and the proof that nothing of the reference solution is in it.

A bundle holds the template, the public bags and their correct maps, the notebooks that run
without the reference, the students' guide as README.md (docs/students.md for kth,
docs/students_berkeley.md for berkeley, docs/students_berkeley_ros2.md for the Berkeley lab's
ROS 2 form, whose bundle also takes the ROS 1 form's maps of the targeted scans and the known
mistakes) and the part of the kit a student uses (`occugrid` and the grader modules `occugrid
check` imports), installable with pip from the bundle alone. It must never hold the reference
solution, hidden bags or maps, tests, or a grader file only the grading side uses
(grader/kth/mistakes.py imports the reference): a bundle in which the leak check finds a
reference function or a distinctive line of it is not written. A Berkeley bundle is searched for
the references of both ROS forms (the ROS 2 one includes the core it shares with the ROS 1 one,
mapping/ray_updates.py)."""

from __future__ import annotations

import ast
import copy
import json
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from occugrid.errors import OccugridError

SKIPPED = {"__pycache__", ".DS_Store", ".ipynb_checkpoints", ".pytest_cache"}
DOC_IMAGES = "docs/images"
# commands that only make instructor artefacts: their grader code is not a student's
INSTRUCTOR_ONLY = (
    "occugrid/commands/release.py",
    "occugrid/commands/gradescope.py",
    "occugrid/commands/prairielearn.py",
)
MIN_FUNCTION_NODES = 12  # smaller functions (`return grid_map`) are everybody's
MIN_LINE_CHARS = 30  # shorter lines (`return grid_map, update`) are everybody's
TEXT_SUFFIXES = {".py", ".md", ".txt", ".toml", ".launch", ".xml", ".yaml", ".cfg", ".sh", ""}


class ReleaseError(OccugridError):
    """A bundle cannot be made as asked, or would leak the reference solution."""


@dataclass(frozen=True)
class Lab:
    """Where a lab's files live in the kit, and what of the reference the template gives."""

    template: str
    bags: str
    correct_maps: str
    reference: str
    # qualified names of the reference's functions the template hands out as they are
    given: frozenset[str]
    readme: str  # becomes the bundle's README.md
    notebooks: tuple[str, ...]  # globs, under notebooks/, of the lab's notebooks
    # more folders of the kit the lab's self-check reads (another form's maps it reuses)
    shared: tuple[str, ...] = ()
    # the same lab in its other ROS forms: their references are searched for too
    forms: tuple[str, ...] = ()


LABS = {
    "kth": Lab(
        template="student_template/kth",
        bags="bags/kth",
        correct_maps="correct_maps/kth",
        reference="reference_solution/kth",
        given=frozenset(
            f"Mapping.{name}"
            for name in ("__init__", "get_yaw", "raytrace", "add_to_map", "is_in_bounds")
        ),
        readme="docs/students.md",
        notebooks=("02_*.ipynb", "03_*.ipynb", "kth_*.ipynb"),
    ),
    "berkeley": Lab(
        template="student_template/berkeley",
        bags="bags/berkeley",
        correct_maps="correct_maps/berkeley",
        reference="reference_solution/berkeley",
        given=frozenset(
            f"OccupancyGrid2d.{name}"
            for name in (
                "__init__",
                "RegisterCallbacks",
                "PointToVoxel",
                "VoxelCenter",
                "ProbabilityToLogOdds",
                "LogOddsToProbability",
                "Colormap",
            )
        ),
        readme="docs/students_berkeley.md",
        notebooks=("01_*.ipynb", "berkeley_*.ipynb"),
        forms=("berkeley_ros2",),
    ),
    "berkeley_ros2": Lab(
        template="student_template/berkeley_ros2",
        bags="bags/berkeley_ros2",
        correct_maps="correct_maps/berkeley_ros2",
        # the ROS 2 reference's ray_updates.py links to the ROS 1 one's core: both read
        reference="reference_solution/berkeley_ros2",
        given=frozenset(
            f"OccupancyGrid2d.{name}"
            for name in (
                "__init__",
                "register_callbacks",
                "point_to_voxel",
                "voxel_center",
                "probability_to_logodds",
                "logodds_to_probability",
                "colormap",
            )
        ),
        readme="docs/students_berkeley_ros2.md",
        notebooks=("01_*.ipynb", "berkeley_*.ipynb"),
        # the targeted scans' maps and the known mistakes' maps are the ROS 1 form's
        shared=("correct_maps/berkeley/scenarios", "correct_maps/berkeley/mistakes"),
        forms=("berkeley",),
    ),
}


@dataclass
class Bundle:
    """What `build_bundle` wrote and left out."""

    path: Path
    files: list[str] = field(default_factory=list)  # relative to path
    left_out: dict[str, str] = field(default_factory=dict)  # kit path -> why
    checked_functions: int = 0
    checked_lines: int = 0


def _files(folder: Path) -> Iterator[Path]:
    """The files under `folder` (none when it is missing), caches and checkpoints left out."""
    for path in sorted(folder.rglob("*")):
        if path.is_file() and not SKIPPED & set(path.parts) and path.suffix != ".pyc":
            yield path


def _imported_modules(source: Path) -> set[str]:
    """Every module an import statement of `source` names (anywhere, lazily or not)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source.read_text(encoding="utf-8"), str(source))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def _module_file(kit: Path, module: str) -> Path | None:
    base = kit.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def grader_files_for_students(kit: Path) -> list[Path]:
    """The grader modules the student's `occugrid` imports, directly or through each other."""
    todo = [p for p in _files(kit / "occugrid") if p.suffix == ".py"]
    todo = [p for p in todo if p.relative_to(kit).as_posix() not in INSTRUCTOR_ONLY]
    seen: set[Path] = set()
    needed = {kit / "grader" / "__init__.py"}
    while todo:
        source = todo.pop()
        if source in seen:
            continue
        seen.add(source)
        for module in _imported_modules(source):
            if module.split(".")[0] != "grader":
                continue
            path = _module_file(kit, module)
            if path is not None and path not in needed:
                needed.add(path)
                todo.append(path)
            for parent in path.parents if path is not None else ():  # its packages' __init__
                init = parent / "__init__.py"
                if parent == kit / "grader" or init in needed:
                    break
                if init.is_file():
                    needed.add(init)
                    todo.append(init)
    return sorted(needed)


def notebook_needs_reference(path: Path) -> bool:
    """Whether a notebook's code runs the reference solution (it then cannot run for students)."""
    cells = json.loads(path.read_text(encoding="utf-8")).get("cells", [])
    code = "\n".join("".join(c.get("source", "")) for c in cells if c.get("cell_type") == "code")
    return "reference_solution" in code


def lab_secrets(kit: Path, lab: str) -> list[tuple[Path, frozenset[str], list[Path]]]:
    """The `reference_leaks` arguments (reference, given, public) a bundle of `lab` is checked
    with: its reference and those of its other ROS forms, each with the functions its template
    hands out; public are the templates of all of these forms and the kit's runtime."""
    names = (lab, *LABS[lab].forms)
    public = [kit / LABS[name].template for name in names] + [kit / "occugrid"]
    return [(kit / LABS[name].reference, LABS[name].given, public) for name in names]


def build_bundle(kit: Path, lab: str, out: Path) -> Bundle:
    """Write the student bundle of `lab` from the kit checkout `kit` into the new folder `out`,
    check it for the reference solution, and return what it holds."""
    spec = LABS[lab]
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        msg = f"{out}: exists already; remove it or choose another --out"
        raise ReleaseError(msg)
    references = [LABS[name].reference for name in spec.forms]
    needs = (spec.template, spec.bags, spec.correct_maps, spec.reference, spec.readme)
    for needed in (*needs, *spec.shared, *references):
        if not (kit / needed).exists():
            msg = f"{kit / needed}: missing; make a bundle from a checkout of the kit"
            raise ReleaseError(msg)
    partial = out.with_name(f".{out.name}.partial")
    shutil.rmtree(partial, ignore_errors=True)
    bundle = Bundle(partial)
    copies = [(kit / "pyproject.toml", "pyproject.toml"), (kit / spec.readme, "README.md")]
    # the students' guide in docs/ links its pictures as images/..., beside README.md too
    copies += [(p, f"images/{p.name}") for p in _files(kit / DOC_IMAGES)]
    for folder in ("occugrid", spec.template, spec.bags, spec.correct_maps, *spec.shared):
        copies += [(p, p.relative_to(kit).as_posix()) for p in _files(kit / folder)]
    needed = grader_files_for_students(kit)
    # the data a shipped grader module reads beside itself: the tests' roles
    needed += [kit / "grader" / "roles.json"] if kit / "grader" / "roles.py" in needed else []
    # and the replay viewer's page script and style
    viewer_files = ["viewer_page.js", "viewer_page.css"]
    needed += [kit / "grader" / n for n in viewer_files if kit / "grader" / "viewer.py" in needed]
    copies += [(p, p.relative_to(kit).as_posix()) for p in needed]
    for path in _files(kit / "grader"):
        if path not in needed:
            bundle.left_out[path.relative_to(kit).as_posix()] = "the grading side only"
    notebooks = {p for pattern in spec.notebooks for p in (kit / "notebooks").glob(pattern)}
    for notebook in sorted(notebooks):
        name = notebook.relative_to(kit).as_posix()
        if notebook_needs_reference(notebook):
            bundle.left_out[name] = "it runs the reference solution"
        else:
            copies.append((notebook, name))
    try:
        for source, name in copies:
            target = partial / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
            bundle.files.append(name)
        secrets = lab_secrets(kit, lab)
        leaks = [leak for secret in secrets for leak in reference_leaks(partial, *secret)]
        bundle.checked_functions, bundle.checked_lines = _fingerprint_counts(secrets)
        if leaks:
            msg = "the bundle would hold the reference solution:\n  " + "\n  ".join(leaks)
            raise ReleaseError(msg)
        if out.exists():
            out.rmdir()
        partial.rename(out)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    bundle.path = out
    return bundle


# ----------------------------------------------------------------------------- the leak check


class _Canonical(ast.NodeTransformer):
    """Renames every variable to v0, v1, ... in order of appearance (attributes are kept), so
    that a copy with renamed variables has the same fingerprint."""

    def __init__(self) -> None:
        self.names: dict[str, str] = {}

    def _name(self, name: str) -> str:
        return self.names.setdefault(name, f"v{len(self.names)}")

    def visit_Name(self, node: ast.Name) -> ast.Name:
        return ast.Name(id=self._name(node.id), ctx=node.ctx)

    def visit_arg(self, node: ast.arg) -> ast.arg:
        return ast.arg(arg=self._name(node.arg))


def _body(node: ast.FunctionDef | ast.AsyncFunctionDef) -> list[ast.stmt]:
    body = node.body
    first = body[0] if body else None
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
        body = body[1:]  # a docstring says nothing of what the function does
    return body


def _fingerprints(node: ast.FunctionDef | ast.AsyncFunctionDef) -> tuple[str, str]:
    """(exact, with canonical variable names) dumps of a function's arguments and body."""
    tree = ast.Module(body=[*_body(node)], type_ignores=[])
    args = copy.deepcopy(node.args)
    exact = ast.dump(args) + ast.dump(tree)
    canonical = _Canonical()
    renamed = ast.dump(canonical.visit(args)) + ast.dump(canonical.visit(copy.deepcopy(tree)))
    return exact, renamed


def _functions(tree: ast.AST) -> Iterator[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    """(qualified name, node) of every function and method in `tree`."""

    def walk(
        node: ast.AST, prefix: str
    ) -> Iterator[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                yield f"{prefix}{child.name}", child
                yield from walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                yield from walk(child, f"{prefix}{child.name}.")
            else:
                yield from walk(child, prefix)

    yield from walk(tree, "")


def _reference_sources(reference: Path) -> list[Path]:
    return (
        [reference] if reference.is_file() else [p for p in _files(reference) if p.suffix == ".py"]
    )


@dataclass(frozen=True)
class _Secret:
    functions: dict[str, str]  # fingerprint -> reference function
    lines: dict[str, str]  # stripped line -> reference function


def _secrets(reference: Path, given: frozenset[str], public: list[Path]) -> _Secret:
    """The fingerprints and distinctive lines of the reference functions students must write;
    a line that the public code (the template, the kit's runtime) holds as well is everybody's,
    such as `ranges = np.asarray(scan.ranges, dtype=np.float64)`."""
    functions: dict[str, str] = {}
    lines: dict[str, str] = {}
    everybody = {
        line.strip()
        for folder in public
        for source in _reference_sources(folder)
        for line in source.read_text(encoding="utf-8").splitlines()
    }
    for source in _reference_sources(reference):
        text = source.read_text(encoding="utf-8")
        source_lines = text.splitlines()
        for name, node in _functions(ast.parse(text, str(source))):
            if name in given:
                continue
            body = _body(node)
            size = sum(1 for s in body for _ in ast.walk(s))
            if size < MIN_FUNCTION_NODES:
                continue
            label = f"{source.name}:{name}"
            for fingerprint in _fingerprints(node):
                functions[fingerprint] = label
            for line in source_lines[body[0].lineno - 1 : node.end_lineno]:
                stripped = line.strip()
                if len(stripped) >= MIN_LINE_CHARS and stripped not in everybody:
                    lines[stripped] = label
    return _Secret(functions, lines)


def _fingerprint_counts(
    secrets: list[tuple[Path, frozenset[str], list[Path]]],
) -> tuple[int, int]:
    """How many reference functions and distinctive lines the check searched for (a file two
    forms share, such as the Berkeley references' ray_updates.py, counted once)."""
    functions: set[str] = set()
    lines: set[str] = set()
    for secret in (_secrets(*arguments) for arguments in secrets):
        functions.update(secret.functions.values())
        lines.update(secret.lines)
    return len(functions), len(lines)


def _code_of(path: Path) -> list[str]:
    """The Python sources in a file: the file itself, or a notebook's code cells."""
    if path.suffix == ".py":
        return [path.read_text(encoding="utf-8")]
    if path.suffix == ".ipynb":
        cells = json.loads(path.read_text(encoding="utf-8")).get("cells", [])
        return ["".join(c.get("source", "")) for c in cells if c.get("cell_type") == "code"]
    return []


def _text_of(path: Path) -> str | None:
    if path.suffix == ".ipynb":
        cells = json.loads(path.read_text(encoding="utf-8")).get("cells", [])
        return "\n".join("".join(c.get("source", "")) for c in cells)
    if path.suffix not in TEXT_SUFFIXES:
        return None
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return None


def reference_leaks(
    bundle: Path, reference: Path, given: frozenset[str], public: list[Path]
) -> list[str]:
    """Where the bundle holds a function of the reference that students must write (same code,
    or the same code with renamed variables) or one of its distinctive lines: a line of such a
    function that the `public` files and folders (template, runtime) do not hold too."""
    secret = _secrets(reference, given, public)
    found = []
    # a file the template hands out as it is (the ROS 2 starter's mapping_node.py) is everybody's
    handed_out = {p.read_bytes() for folder in public for p in _reference_sources(folder)}
    reference_bytes = {p.read_bytes() for p in _reference_sources(reference)} - handed_out
    for path in _files(bundle):
        name = path.relative_to(bundle).as_posix()
        if path.read_bytes() in reference_bytes:
            found.append(f"{name}: is a file of the reference solution")
            continue
        for code in _code_of(path):
            try:
                tree = ast.parse(code)
            except SyntaxError:
                continue  # a notebook cell with shell magic; its lines are still searched
            for function, node in _functions(tree):
                for fingerprint in _fingerprints(node):
                    if fingerprint in secret.functions:
                        found.append(f"{name}: {function} is {secret.functions[fingerprint]}")
                        break
        text = _text_of(path)
        if text is None:
            continue
        stripped = {line.strip() for line in text.splitlines()}
        for line in sorted(stripped & secret.lines.keys()):
            found.append(f"{name}: holds the line {line!r} of {secret.lines[line]}")
    return found
