"""A student's machine without bubblewrap, setpriv, prlimit or Python's `resource` module (macOS
has no bubblewrap, setpriv or prlimit; Windows' Python has no `resource`): `occugrid check` still
grades in the sandbox and its note says what was not in force; `occugrid run` and the student
notebooks' modules need none of them.

Each tool is hidden by giving the command a PATH that holds only the others, `resource` by
making its import fail in the command's own process (a subprocess of the test).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from occugrid import paths

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = paths.reference_solution("kth")
TOOLS = ("bwrap", "setpriv", "prlimit")
# runs the kit's command line with `import resource` failing when HIDE_RESOURCE is set
CLI = (
    "import os, sys\n"
    "if os.environ.get('HIDE_RESOURCE'):\n"
    "    sys.modules['resource'] = None\n"
    "from occugrid.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)
NO_LIMITS = (
    "not in force: the CPU, address-space, process, file-size and open-file limits (neither "
    "prlimit nor Python's resource module is available here)"
)


def _occugrid(tmp_path: Path, hidden: set[str], *args: str) -> subprocess.CompletedProcess:
    """The kit's command line with the `hidden` tools (and `resource`) out of its reach."""
    tools = tmp_path / "bin"
    tools.mkdir(exist_ok=True)
    for tool in set(TOOLS) - hidden:
        found = shutil.which(tool)
        if found is None:
            pytest.skip(f"{tool} is not installed here, so hiding the others shows nothing")
        (tools / tool).unlink(missing_ok=True)
        (tools / tool).symlink_to(found)
    env = {**os.environ, "PATH": str(tools), "OCCUGRID_SANDBOX": "auto"}
    env.pop("HIDE_RESOURCE", None)
    if "resource" in hidden:
        env["HIDE_RESOURCE"] = "1"
    return subprocess.run(
        [sys.executable, "-c", CLI, *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=1800,
        check=False,
    )


def _root_levels() -> None:
    if os.geteuid() != 0:
        pytest.skip("the levels below are those of a grader run as root")


@pytest.mark.slow  # each checks a whole stage
@pytest.mark.parametrize(
    ("hidden", "said"),
    [
        ({"bwrap"}, "Isolation: limits-uid (bubblewrap is not installed)"),
        (
            {"setpriv"},
            "Isolation: limits only (setpriv is missing, so the uid could not be dropped inside "
            "bubblewrap; no unprivileged uid: setpriv is missing)",
        ),
        ({"prlimit"}, "Isolation: bubblewrap (own mount, PID, network"),
        ({"resource"}, "Isolation: bubblewrap (own mount, PID, network"),
        (
            {"bwrap", "setpriv", "prlimit", "resource"},
            "Isolation: limits only (bubblewrap is not installed; no unprivileged uid: setpriv "
            "is missing)",
        ),
    ],
)
def test_check_grades_without_each_tool_and_says_what_was_not_in_force(
    tmp_path: Path, hidden: set[str], said: str
) -> None:
    _root_levels()
    bag = paths.bags_dir("kth") / "stage_1.bag"
    args = ["check", "kth", "--solution", str(REFERENCE), "--bags", str(bag), "--out", "check"]
    done = _occugrid(tmp_path, hidden, *args)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert "stage_1: C" in lines
    note = next(line for line in lines if line.startswith("Sandbox: "))
    assert note.startswith(f"Sandbox: {said}"), note
    assert (NO_LIMITS in note) == (hidden >= {"prlimit", "resource"})
    if NO_LIMITS not in note:
        assert "limits: CPU 300 s, wall clock 420 s (start-up 20 s, first callback 20 s)" in note


def test_run_and_the_notebooks_modules_need_none_of_the_tools(
    tmp_path: Path, tiny_bag: Path
) -> None:
    hidden = {*TOOLS, "resource"}
    args = ["run", "kth", str(tiny_bag), "--solution", str(REFERENCE), "--out", "run"]
    done = _occugrid(tmp_path, hidden, *args)
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "run" / "stats.json").read_text())["scans"] == 2
    imports = set()
    for notebook in ("kth_student.ipynb", "berkeley_student.ipynb"):
        cells = json.loads((ROOT / "notebooks" / notebook).read_text())["cells"]
        for cell in cells:
            if cell["cell_type"] == "code":
                source = "".join(cell["source"]).splitlines()
                imports.update(line for line in source if line.startswith(("import ", "from ")))
    code = "\n".join(["import sys", "sys.modules['resource'] = None", *sorted(imports)])
    env = {**os.environ, "PATH": str(tmp_path / "bin"), "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False
    )
    assert done.returncode == 0, done.stderr
    assert len(imports) >= 10
