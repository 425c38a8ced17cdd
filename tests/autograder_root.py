"""A stand-in for Gradescope's /autograder in a temporary folder: the zip unpacked into source/,
a submission's files in submission/, and run_autograder run as Gradescope runs it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path


def unpack(autograder: Path, root: Path, files: dict[str, str]) -> Path:
    """The zip in root/source/, each of `files` (name -> text) in root/submission/."""
    with zipfile.ZipFile(autograder) as archive:
        archive.extractall(root / "source")
    (root / "submission").mkdir()
    for name, text in files.items():
        (root / "submission" / name).write_text(text)
    return root


def run_autograder(root: Path, python: str = sys.executable, sandbox: str = "auto") -> dict:
    """What run_autograder wrote to root/results/results.json (it must exit 0)."""
    env = {
        **os.environ,
        "OCCUGRID_SANDBOX": sandbox,
        "AUTOGRADER_ROOT": str(root),
        "OCCUGRID_PYTHON": python,
        # the zip's own copy of the kit, as setup.sh would install it
        "PYTHONPATH": str(root / "source" / "kit"),
    }
    done = subprocess.run(
        ["bash", str(root / "source" / "run_autograder")],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads((root / "results" / "results.json").read_text())
