"""The Berkeley lab 6 autograder zip: its layout (the lab's package in the kit, the reference only
under reference_solution/, the reference's runs cached), and run_autograder unpacked into a
stand-in for /autograder grading the handout's walk and a broken submission as `occugrid grade
berkeley` does, without running the reference. Grades on lab_room.bag and a 5-second hidden bag."""

from __future__ import annotations

import json
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path

import pytest
from autograder_root import run_autograder, unpack

import occugrid
from grader.berkeley.hints import MISTAKES
from grader.roles import load_roles
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "berkeley"
REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"
MODULE = "occupancy_grid_2d.py"
HIDDEN = "hidden_1"
WALL = 300  # wide: a checkpoint's process must end the same with both cores busy

OVERRIDES = (
    "random_downsample:=0.5 x_num:=50 y_num:=40 x_min:=-5.0 x_max:=7.5 y_min:=-6.0 y_max:=4.0 "
    "occupied_update:=0.8 occupied_threshold:=0.95 free_update:=0.4 free_threshold:=0.05"
)
TESTS = [
    ("Checkpoint 1: parameters with the launch file's defaults", "visible"),
    (f"Checkpoint 1: parameters under overrides ({OVERRIDES})", "visible"),
    (
        "Checkpoint 1: topics under overrides (sensor_topic:=/scan_alt vis_topic:=/vis/alt)",
        "visible",
    ),
    (
        "Checkpoint 1: frames under overrides (sensor_frame:=base_footprint fixed_frame:=map)",
        "visible",
    ),
    ("Checkpoint 1: Initialize() returns False without ~x/num", "visible"),
    ("Checkpoint 1: Initialize() returns False without ~y/max", "visible"),
    ("Checkpoint 1: Initialize() returns False without ~update/free_threshold", "visible"),
    ("Checkpoint 1: Initialize() returns False without ~topics/sensor", "visible"),
    ("Checkpoint 1: Initialize() returns False without ~frames/fixed", "visible"),
    ("Checkpoint 2: one ray along +x", "visible"),
    ("Checkpoint 2: one ray at 45 degrees", "visible"),
    ("Checkpoint 2: a rotated robot away from the origin", "visible"),
    ("Checkpoint 2: hits and misses until saturation", "visible"),
    ("Checkpoint 2: two rays through the same voxels", "visible"),
    ("Checkpoint 2: NaN ranges are ignored", "visible"),
    ("Checkpoint 2: ranges beyond range_max are ignored", "visible"),
    ("Checkpoint 2: ranges below range_min are ignored", "visible"),
    ("Checkpoint 2: random_downsample honoured", "visible"),
    ("Checkpoint 2: lab_room: map within tolerance", "visible"),
    (f"Checkpoint 2: {HIDDEN}: map within tolerance", "after_published"),
]
BROKEN = "class OccupancyGrid2d(object):\n    def Initialize(self)\n        return True\n"


@pytest.fixture(scope="module")
def hidden(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("hidden")
    bag = folder / f"{HIDDEN}.bag"
    assert main(["sim", "berkeley", "--seed", "8812", "--duration", "5", "--out", str(bag)]) == 0
    return folder


@pytest.fixture(scope="module")
def autograder(tmp_path_factory: pytest.TempPathFactory, hidden: Path) -> Path:
    out = tmp_path_factory.mktemp("zip") / "autograder.zip"
    bag = ROOT / "bags" / "berkeley" / "lab_room.bag"
    args = ["gradescope", "berkeley", "--out", str(out), "--bags", str(bag)]
    assert main([*args, "--hidden", str(hidden), "--wall-seconds", str(WALL)]) == 0
    return out


def _unpack(autograder: Path, root: Path, module: str | None) -> Path:
    """A stand-in for /autograder: the zip in source/, the student's occupancy_grid_2d.py (as
    Gradescope puts an uploaded file) in submission/."""
    return unpack(autograder, root, {MODULE: module} if module is not None else {})


def _cache(root: Path) -> list[str]:
    return sorted(p.name for p in (root / "source" / "reference-cache").iterdir())


def test_zip_holds_the_kit_with_the_labs_package_and_the_reference_only_under_source(
    autograder: Path,
) -> None:
    with zipfile.ZipFile(autograder) as archive:
        names = set(archive.namelist())
        modes = {i.filename: i.external_attr >> 16 for i in archive.infolist()}
        config = json.loads(archive.read("autograder.json"))
        script = archive.read("run_autograder").decode()
        reference_bytes = (REFERENCE / "src" / MODULE).read_bytes()
        holding_reference = sorted(n for n in names if archive.read(n) == reference_bytes)
    for name in ("setup.sh", "run_autograder"):
        assert modes[name] & 0o777 == 0o755
        assert stat.S_ISREG(modes[name])
    assert {
        "kit/pyproject.toml",
        "kit/grader/berkeley/grade.py",
        "kit/grader/gradescope/run.py",
        "kit/student_template/berkeley/mapping/launch/demo.launch",
        "kit/student_template/berkeley/mapping/src/mapping_node.py",
        "reference_solution/berkeley/mapping/launch/demo.launch",
        "bags/lab_room.bag",
        f"hidden/{HIDDEN}.bag",
    } <= names
    assert holding_reference == ["reference_solution/berkeley/mapping/src/occupancy_grid_2d.py"]
    assert not [n for n in names if n.startswith("kit/") and "reference_solution" in n]
    assert not [n for n in names if n.startswith(("tests/", "kit/tests/", "student_template/"))]
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    assert not [n for n in names if n.startswith(("reference_solution/kth", "kit/bags/"))]
    # the targeted scans' runs (8) and the bags' (2): every reference run a grading compares
    # with, and those of the seven known mistakes for the hints (their code stays out)
    assert len(MISTAKES) == 7
    assert len({n.split("/")[1] for n in names if n.startswith("reference-cache/")}) == 8 * 10
    assert config == {
        "lab": "berkeley",
        "kit_version": occugrid.__version__,
        "reference": "reference_solution/berkeley/mapping",
        "cache": "reference-cache",
        "bags": [
            {"path": "bags/lab_room.bag", "hidden": False},
            {"path": f"hidden/{HIDDEN}.bag", "hidden": True},
        ],
        "tolerance": 0.12,
        "sign_tolerance": 0.10,
        "roles": load_roles().rules,
        "limits": {"cpu_seconds": 300, "wall_seconds": WALL, "memory_bytes": 2 * 1024**3},
        # one sandboxed run per checkpoint at its wall-clock limit, and the overhead
        "time_budget_seconds": 2 * WALL + 120,
    }
    assert f'BUDGET="${{OCCUGRID_TIME_BUDGET:-{2 * WALL + 120}}}"' in script
    assert '"extra_data": {"checkpoints": {"1": false, "2": false}, "autograder_error"' in script


def test_handouts_walk_passes_both_checkpoints_with_the_reference_runs_from_the_zip(
    autograder: Path, tmp_path: Path
) -> None:
    root = _unpack(autograder, tmp_path, (KNOWN / "perray_walk.py").read_text())
    cache_before = _cache(root)
    results = run_autograder(root)
    # the five missing-parameter tests and the topics and frames under overrides are advice:
    # reported, worth no points
    assert results["score"] == 13.0
    assert [(t["name"], t["visibility"]) for t in results["tests"]] == TESTS
    assert [t["status"] for t in results["tests"]] == ["passed"] * 20
    advice = [
        "returns False without" in name
        or name.startswith(("Checkpoint 1: topics", "Checkpoint 1: frames"))
        for name, _ in TESTS
    ]
    assert sum(advice) == 7
    assert [t["score"] for t in results["tests"]] == [0.0 if a else 1.0 for a in advice]
    assert [t["extra_data"]["role"] for t in results["tests"]] == [
        "advice" if a else "gating" for a in advice
    ]
    assert results["extra_data"]["lab"] == "berkeley"
    assert results["extra_data"]["checkpoints"] == {"1": True, "2": True}
    assert results["extra_data"]["bags"] == {"lab_room": "pass", HIDDEN: "pass"}
    assert results["output"].startswith(
        "Berkeley lab 6 (occupancy grid): checkpoint 1 passed, checkpoint 2 passed\n"
        "  1 test(s) on hidden bags: shown when grades are published\nSandbox: "
    )
    # the container never ran the reference: every run it compared with came from the zip
    assert _cache(root) == cache_before
    assert stat.S_IMODE((root / "source").stat().st_mode) == 0o700


def test_broken_submission_fails_every_test_as_occugrid_grade_berkeley_fails_it(
    autograder: Path, hidden: Path, tmp_path: Path
) -> None:
    root = _unpack(autograder, tmp_path / "root", BROKEN)
    results = run_autograder(root)
    assert results["score"] == 0.0
    assert [(t["name"], t["visibility"]) for t in results["tests"]] == TESTS
    assert [t["status"] for t in results["tests"]] == ["failed"] * 20
    assert results["extra_data"]["checkpoints"] == {"1": False, "2": False}
    assert results["extra_data"]["bags"] == {"lab_room": "fail", HIDDEN: "fail"}
    # the page's output names the public bag's failure, not the hidden one's
    assert "  failed: Checkpoint 2: lab_room: map within tolerance" in results["output"]
    assert HIDDEN not in results["output"]
    assert "  1 test(s) on hidden bags: shown when grades are published" in results["output"]
    assert all(
        "/solution/mapping/occupancy_grid_2d.py:2: syntax error: expected ':'" in t["output"]
        for t in results["tests"]
    )
    bag = ROOT / "bags" / "berkeley" / "lab_room.bag"
    args = ["grade", "berkeley", str(root / "submission"), "--out", str(tmp_path / "graded")]
    assert main([*args, "--bags", str(bag), "--hidden", str(hidden)]) == 0
    graded = json.loads((tmp_path / "graded" / "results.json").read_text())
    assert results["tests"] == graded["tests"]
    # grade's folder also lists its replay viewers (none: the node never ran a scan); Gradescope's
    # pages run no scripts, its tests say how to make them with `occugrid check`
    assert graded["extra_data"].pop("viewers") == []
    assert results["extra_data"] == graded["extra_data"]


def test_without_bubblewrap_the_berkeley_reference_is_out_of_the_submissions_reach(
    autograder: Path,
) -> None:
    # as in test_gradescope.py: the stand-in root in a folder every user may enter
    shared = Path(tempfile.mkdtemp(prefix="occugrid-autograder-test-", dir="/tmp"))
    shared.chmod(0o755)
    root = shared / "root"
    reference = root / "source" / "reference_solution" / "berkeley" / "mapping" / "src" / MODULE
    snooper = (
        "try:\n"
        f"    open({str(reference)!r}).read()\n"
        "    found = 'READ THE REFERENCE'\n"
        "except OSError as exc:\n"
        "    found = 'refused: ' + type(exc).__name__\n"
        "raise RuntimeError(found)\n"
    )
    try:
        _unpack(autograder, root, snooper)
        assert reference.stat().st_mode & 0o004  # readable by anyone until run_autograder runs
        results = run_autograder(root, sandbox="limits")
    finally:
        shutil.rmtree(shared)
    assert results["extra_data"]["isolation"] == "limits-uid"
    assert results["score"] == 0.0
    assert "RuntimeError: refused: PermissionError" in results["tests"][0]["output"]


def test_submission_without_python_gets_zero_and_no_checkpoint(
    autograder: Path, tmp_path: Path
) -> None:
    root = _unpack(autograder, tmp_path, None)
    (root / "submission" / "notes.txt").write_text("forgot the code")
    results = run_autograder(root)
    assert results["score"] == 0.0
    assert results["tests"] == []
    assert results["output"].startswith("Could not grade this submission: ")
    assert "no occupancy_grid_2d.py in the submission" in results["output"]
    extra = results["extra_data"]
    assert (extra["lab"], extra["checkpoints"]) == ("berkeley", {"1": False, "2": False})


def test_missing_kit_leaves_results_without_either_checkpoint(
    autograder: Path, tmp_path: Path
) -> None:
    root = _unpack(autograder, tmp_path, BROKEN)
    results = run_autograder(root, python=str(tmp_path / "no-such-python"))
    assert results["score"] == 0.0
    assert results["tests"] == []
    assert results["extra_data"] == {
        "checkpoints": {"1": False, "2": False},
        "autograder_error": True,
    }
    assert "the kit is not installed" in results["output"]
