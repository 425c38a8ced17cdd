"""The student bundle: what students need, nothing of the reference solution (checked here
independently of the release's own leak check), and installable on its own. The one slow test
of this file installs a bundle into a fresh virtualenv and runs the self-check from it."""

from __future__ import annotations

import ast
import json
import shutil
import subprocess
from pathlib import Path

import pytest
from bundles import BUNDLE_TOP_LEVEL, bodies_found, body_dump, bundle_files, install

from grader.kth.grade import MISTAKES
from grader.release import LABS, reference_leaks
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
REFERENCE = ROOT / "reference_solution" / "kth" / "mapping.py"
# the helpers the course's mapping.py hands out (facts/kth-dd2410.md); students write the rest
GIVEN = {"__init__", "get_yaw", "raytrace", "add_to_map", "is_in_bounds"}
DISTINCTIVE = (
    "rays = raytrace_many(robot, np.column_stack([end_x, end_y]))",
    "near |= padded[r + dy : r + dy + height, r + dx : r + dx + width]",
    "used = (ranges > float(scan.range_min)) & (ranges < float(scan.range_max))",
    "end_x = ((r * cos_a + x - origin.position.x) / resolution).astype(np.int64)",
    "update.data = grid_map[x0 : x1 + 1, y0 : y1 + 1].flatten()",
    "class MappingE(Mapping):",
    "from mapping import",
)


@pytest.fixture(scope="module")
def bundle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("release") / "dd2410"
    assert main(["release", "kth", "--out", str(out)]) == 0
    return out


def test_bundle_holds_template_bags_maps_readme_and_the_kit(bundle: Path) -> None:
    files = bundle_files(bundle)
    assert {f.split("/")[0] for f in files} - {"notebooks"} == BUNDLE_TOP_LEVEL
    assert [f for f in files if f.startswith("student_template/")] == [
        "student_template/kth/mapping.py"
    ]
    assert [f for f in files if f.endswith(".bag")] == [
        f"bags/kth/stage_{n}.bag" for n in range(1, 5)
    ]
    # the correct maps, and the map each known mistake makes (maps only: check names them), and
    # the correct map's changes scan by scan (data: check's replay viewer)
    assert [f for f in files if f.startswith("correct_maps/")] == [
        f"correct_maps/kth/stage_{n}/{m}"
        for n in range(1, 5)
        for m in (
            "c_inflated_map.png",
            "c_map.png",
            "e_map.png",
            *(f"mistakes/{k}.png" for k in sorted(MISTAKES)),
            "replay.npz",
        )
    ]
    assert (bundle / "README.md").read_text() == (ROOT / "docs" / "students.md").read_text()
    assert (bundle / "student_template/kth/mapping.py").read_bytes() == (
        ROOT / "student_template/kth/mapping.py"
    ).read_bytes()


def test_bundle_leaves_out_reference_tests_hidden_and_grader_only_files(bundle: Path) -> None:
    files = bundle_files(bundle)
    assert not [f for f in files if f.split("/")[0] in ("reference_solution", "tests", "bench")]
    assert "berkeley" not in {
        part for f in files if f.split("/")[0] != "grader" for part in f.split("/")[:2]
    }
    assert [f for f in files if f.startswith("grader/")] == [
        f"grader/{name}" if "." in name else f"grader/{name}.py"
        for name in (
            "__init__",
            "berkeley/__init__",
            "berkeley/check",
            "berkeley/checkpoint1",
            "berkeley/checkpoint2",
            "berkeley/explain",
            "berkeley/grade",
            "berkeley/hints",  # the mistakes' hint texts and map comparisons: no reference code
            "berkeley/lab",
            "berkeley/launches",  # finds a package's launch file by name; never reads it
            "berkeley/reference",  # the reference's runs and their cache: no reference code
            "berkeley/runs",
            "berkeley/scenarios",
            "berkeley/viewer",  # check berkeley's replay viewers: validated captures only
            "capture_validation",
            "classwork/__init__",
            "classwork/class_page",  # grade-all's class.html: reads results.json only
            # grade-all's executors, faults and class folder (cluster engines: instructor extra)
            "classwork/executors",
            "classwork/faults",
            "classwork/gradebook",  # export's gradebooks: reads results.json only
            "classwork/options",
            "classwork/roster",
            "classwork/similarity",  # reads source text only
            "classwork/status",
            "classwork/submissions",
            "kth/__init__",
            "kth/check",
            "kth/compare",
            "kth/grade",
            "kth/runs",
            "kth/update_hints",
            "kth/viewer",  # the self-check's replay viewers
            "limits",
            "report",
            "results",
            "roles.json",  # which tests gate and which advise, and the code that reads it
            "roles",
            "runs",
            "sandbox",
            "viewer",
            "viewer_mcap",  # check's --export mcap
            "viewer_page.css",  # the viewer page's style and script, inlined into each page
            "viewer_page.js",
        )
    ]
    # a notebook that runs the reference solution cannot run in a student's kit
    kth_notebooks = {nb for pattern in LABS["kth"].notebooks for nb in NOTEBOOKS.glob(pattern)}
    runnable = [
        f"notebooks/{nb.name}"
        for nb in sorted(kth_notebooks)
        if not any(
            "reference_solution" in "".join(cell["source"])
            for cell in json.loads(nb.read_text())["cells"]
            if cell["cell_type"] == "code"
        )
    ]
    assert [f for f in files if f.startswith("notebooks/")] == runnable
    assert "notebooks/02_raytracing_updates_cspace.ipynb" not in files


def test_no_reference_function_body_is_in_the_bundle(bundle: Path) -> None:
    tree = ast.parse(REFERENCE.read_text())
    secret = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name not in GIVEN:
            dump = body_dump(node)
            if dump.count("(") > 4:  # `return grid_map` (MappingE.inflate_map) is anyone's
                secret[dump] = node.name
    assert sorted(set(secret.values())) == ["_in_bounds", "inflate_map", "scan_cells", "update_map"]
    assert bodies_found(bundle, secret) == []


def test_no_distinctive_reference_line_is_in_the_bundle(bundle: Path) -> None:
    reference = REFERENCE.read_text()
    assert all(line in reference for line in DISTINCTIVE[:-1])
    found = []
    for path in bundle.rglob("*"):
        if path.is_file() and path.suffix not in (".bag", ".png", ".npz"):  # .npz: numbers
            text = path.read_text()
            found += [(path.name, line) for line in DISTINCTIVE if line in text]
    assert found == []
    assert REFERENCE.read_bytes() not in {p.read_bytes() for p in bundle.rglob("*.py")}


def test_leak_check_finds_a_reference_function_with_renamed_variables(
    bundle: Path, tmp_path: Path
) -> None:
    tampered = tmp_path / "tampered"
    shutil.copytree(bundle / "student_template", tampered / "student_template")
    source = REFERENCE.read_text()
    inflate = next(
        n for n in ast.walk(ast.parse(source)) if getattr(n, "name", "") == "inflate_map"
    )
    copied = ast.get_source_segment(source, inflate).replace("inflated", "bigger")
    (tampered / "helpers.py").write_text("import copy\nimport numpy as np\n\n\n" + copied)
    spec = LABS["kth"]
    public = [ROOT / spec.template, ROOT / "occugrid"]
    leaks = reference_leaks(tampered, ROOT / spec.reference, spec.given, public)
    assert "helpers.py: inflate_map is mapping.py:Mapping.inflate_map" in leaks
    assert reference_leaks(bundle, ROOT / spec.reference, spec.given, public) == []


def test_release_refuses_an_existing_folder(bundle: Path, capsys) -> None:
    assert main(["release", "kth", "--out", str(bundle)]) == 2
    assert "exists already" in capsys.readouterr().err


@pytest.mark.slow
def test_slow_bundle_installs_in_a_fresh_venv_and_checks_the_template(
    bundle: Path, tmp_path: Path
) -> None:
    """The one slow test: pip install -e from the bundle alone (~15 s), then the self-check of
    the untouched template on the four public bags."""
    bin_dir, env = install(bundle, tmp_path)
    done = subprocess.run(
        [bin_dir / "occugrid", "check", "kth", "--out", str(tmp_path / "check")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert [line for line in lines if line.startswith("stage_")] == [
        f"stage_{n}: F" for n in range(1, 5)
    ]
    assert "Grade on these bags: F (the course's grade also counts its hidden bags)" in lines
    assert lines[0].startswith(f"DD2410 self-check of {bundle / 'student_template/kth/mapping.py'}")
    assert sorted(p.name for p in (tmp_path / "check").iterdir()) == [
        "report.html",
        "stage_1",
        "stage_2",
        "stage_3",
        "stage_4",
        "viewers",  # each bag's replay viewer
    ]
    where = subprocess.run(
        [bin_dir / "python", "-c", "import occugrid, grader; print(grader.__file__)"],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        cwd=tmp_path,
    )
    assert where.stdout.strip() == str(bundle / "grader" / "__init__.py")
