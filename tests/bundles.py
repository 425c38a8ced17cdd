"""What the release tests of both labs read of a student bundle: its files, the function bodies
in its code (notebook cells too), and a fresh virtualenv with the bundle installed."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

# what every lab's bundle holds at its top (beside notebooks/): the guide, the kit, the lab's data
BUNDLE_TOP_LEVEL = {
    "README.md",
    "pyproject.toml",
    "images",
    "occugrid",
    "grader",
    "student_template",
    "bags",
    "correct_maps",
}


def bundle_files(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def body_dump(node: ast.FunctionDef | ast.AsyncFunctionDef) -> str:
    """A function's body without its docstring, as ast dumps it."""
    body = node.body
    if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    return ast.dump(ast.Module(body=body, type_ignores=[]))


def function_bodies(code: str) -> dict[str, str]:
    """body dump -> function name, of every function in `code` (none when it does not parse)."""
    try:
        tree = ast.parse(code)
    except SyntaxError:
        return {}
    return {
        body_dump(node): node.name
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.body
    }


def code_of(path: Path) -> list[str]:
    """The Python code of a file: a .py file whole, a notebook's code cells; else nothing."""
    if path.suffix == ".py":
        return [path.read_text()]
    if path.suffix == ".ipynb":
        cells = json.loads(path.read_text())["cells"]
        return ["".join(c["source"]) for c in cells if c["cell_type"] == "code"]
    return []


def bodies_found(bundle: Path, secret: dict[str, str]) -> list[tuple[str, str]]:
    """(file name, function) of every function in the bundle's code whose body is in `secret`
    (body dump -> the reference function's name)."""
    return [
        (path.name, secret[body])
        for path in bundle.rglob("*")
        for code in code_of(path)
        for body in function_bodies(code)
        if body in secret
    ]


def install(bundle: Path, folder: Path) -> tuple[Path, dict[str, str]]:
    """A fresh virtualenv in `folder` with `pip install -e bundle` (~15 s): its bin/ and an
    environment that sees nothing of the checkout."""
    venv = folder / "venv"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "OCCUGRID_ROOT")}
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, env=env)
    subprocess.run(
        [venv / "bin" / "pip", "install", "--quiet", "-e", str(bundle)],
        check=True,
        capture_output=True,
        env=env,
    )
    return venv / "bin", env
