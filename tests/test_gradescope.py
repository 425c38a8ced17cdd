"""The Gradescope autograder zip: its layout, and run_autograder unpacked into a stand-in for
/autograder grading a correct and a broken submission, with a valid results.json whatever
happens. Grades on one 3-second hidden bag, so the per-cell Python solution takes seconds."""

from __future__ import annotations

import json
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path

import pytest
from autograder_root import run_autograder, unpack

from occugrid.assignments.kth import KthSetup
from occugrid.cli import main
from occugrid.grid import KTH_GEOMETRY

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "kth"
BAG = "stage_4_short"


@pytest.fixture(scope="module")
def autograder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    hidden = tmp_path_factory.mktemp("hidden")
    bag = hidden / f"{BAG}.bag"
    assert main(["sim", "kth", "--stage", "4", "--duration", "3", "--out", str(bag)]) == 0
    out = tmp_path_factory.mktemp("zip") / "autograder.zip"
    args = ["gradescope", "kth", "--out", str(out), "--hidden", str(hidden), "--only-hidden"]
    # wide: percell_c's run on the bag takes 30 s of wall clock with both cores busy
    assert main([*args, "--wall-seconds", "240"]) == 0
    return out


def _unpack(autograder: Path, root: Path, submission: Path | None) -> Path:
    """A stand-in for /autograder: the zip in source/, the submission in submission/."""
    files = {"mapping.py": submission.read_text()} if submission is not None else {}
    return unpack(autograder, root, files)


def test_zip_has_the_scripts_at_its_root_and_the_graders_files(autograder: Path) -> None:
    with zipfile.ZipFile(autograder) as archive:
        names = set(archive.namelist())
        modes = {i.filename: i.external_attr >> 16 for i in archive.infolist()}
        config = json.loads(archive.read("autograder.json"))
    for script in ("setup.sh", "run_autograder"):
        assert script in names
        assert modes[script] & 0o777 == 0o755
        assert stat.S_ISREG(modes[script])
    assert {
        "kit/pyproject.toml",
        "kit/README.md",
        "kit/occugrid/cli.py",
        "kit/grader/kth/mistakes.py",
        "kit/grader/gradescope/run.py",
        "reference_solution/kth/mapping.py",
        f"hidden/{BAG}.bag",
    } <= names
    assert not [n for n in names if n.startswith(("bags/", "tests/", "student_template/"))]
    assert not [n for n in names if "__pycache__" in n]
    cached = {n.split("/")[2] for n in names if n.startswith("reference-cache/")}
    assert cached == {"Mapping"}
    assert config["bags"] == [{"path": f"hidden/{BAG}.bag", "hidden": True}]
    assert config["limits"]["wall_seconds"] == 240
    assert config["time_budget_seconds"] == 240 + 120
    with zipfile.ZipFile(autograder) as archive:
        assert "@TIME_BUDGET@" not in archive.read("run_autograder").decode()
        assert 'BUDGET="${OCCUGRID_TIME_BUDGET:-360}"' in archive.read("run_autograder").decode()


def test_correct_submission_gets_c_with_the_reference_runs_from_the_zip(
    autograder: Path, tmp_path: Path
) -> None:
    root = _unpack(autograder, tmp_path, KNOWN / "percell_c.py")
    cache_before = sorted(p.name for p in (root / "source" / "reference-cache").iterdir())
    results = run_autograder(root)
    assert results["score"] == 4.0
    assert results["extra_data"]["grade"] == "C"
    assert results["extra_data"]["bags"] == {BAG: "C"}
    assert [t["status"] for t in results["tests"]] == ["passed"] * 4
    assert {t["visibility"] for t in results["tests"]} == {"after_published"}
    assert results["output"].startswith("DD2410 Mapping: grade C (tolerance 0 pixels)")
    # no new reference runs: the one cache entry made when the zip was built was used
    cache = root / "source" / "reference-cache"
    assert sorted(p.name for p in cache.iterdir()) == cache_before
    assert [p.name for p in cache.glob("*/*")] == ["Mapping"]
    assert stat.S_IMODE((root / "source").stat().st_mode) == 0o700


def test_e_submission_gets_e_and_hints_from_variants_run_in_the_container(
    autograder: Path, tmp_path: Path
) -> None:
    root = _unpack(autograder, tmp_path, KNOWN / "e_only.py")
    results = run_autograder(root)
    assert results["extra_data"]["grade"] == "E"
    assert results["score"] == 1.0
    assert "Your map has no free space." in results["tests"][1]["output"]
    # the map criterion failed, so the variant that explains map mistakes ran here
    cache = root / "source" / "reference-cache"
    assert sorted(p.name for p in cache.glob("*/*")) == ["Interleaved", "Mapping"]


def test_broken_submission_gets_zero_and_its_error(autograder: Path, tmp_path: Path) -> None:
    broken = tmp_path / "broken.py"
    broken.write_text("class Mapping:\n    def update_map(self, grid_map, pose, scan)\n")
    root = _unpack(autograder, tmp_path / "root", broken)
    results = run_autograder(root)
    assert results["score"] == 0.0
    assert results["extra_data"]["grade"] == "F"
    assert [t["status"] for t in results["tests"]] == ["failed"] * 4
    assert all("mapping.py:2: syntax error" in t["output"] for t in results["tests"])


def test_without_bubblewrap_the_reference_is_out_of_the_submissions_reach(
    autograder: Path, tmp_path: Path
) -> None:
    # Gradescope's containers may refuse bubblewrap; the sandbox then drops to its own uid, and
    # run_autograder's chmod keeps /autograder/source from it. The stand-in root is in a folder
    # every user may enter, as /autograder is (pytest's own tmp_path is not).
    shared = Path(tempfile.mkdtemp(prefix="occugrid-autograder-test-", dir="/tmp"))
    shared.chmod(0o755)
    root = shared / "root"
    reference = root / "source" / "reference_solution" / "kth" / "mapping.py"
    snooper = tmp_path / "snooper.py"
    snooper.write_text(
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
    assert "RuntimeError: refused: PermissionError" in results["tests"][0]["output"]


def test_submission_without_mapping_py_gets_zero_and_the_reason(
    autograder: Path, tmp_path: Path
) -> None:
    root = _unpack(autograder, tmp_path, None)
    (root / "submission" / "notes.txt").write_text("forgot the code")
    results = run_autograder(root)
    assert results["score"] == 0.0
    assert results["tests"] == []
    assert results["output"].startswith("Could not grade this submission: ")
    assert "no mapping.py in the submission" in results["output"]


def test_missing_kit_still_leaves_a_valid_results_json(autograder: Path, tmp_path: Path) -> None:
    root = _unpack(autograder, tmp_path, KNOWN / "percell_c.py")
    results = run_autograder(root, python=str(tmp_path / "no-such-python"))
    assert results["score"] == 0.0
    assert results["tests"] == []
    assert results["extra_data"] == {"grade": "F", "autograder_error": True}
    assert "the kit is not installed" in results["output"]
    assert "did setup.sh run" in results["output"]


def test_grader_that_dies_still_leaves_a_valid_results_json(
    autograder: Path, tmp_path: Path
) -> None:
    root = _unpack(autograder, tmp_path, KNOWN / "percell_c.py")
    fake = tmp_path / "dying-python"
    fake.write_text("#!/bin/sh\necho 'grader: out of memory, \"killed\"' >&2\nkill -9 $$\n")
    fake.chmod(0o755)
    results = run_autograder(root, python=str(fake))
    assert results["score"] == 0.0
    assert results["output"].startswith(
        "The autograder could not grade this submission (the grader stopped with exit status 137)"
    )
    assert "grader: out of memory, killed" in results["output"]


@pytest.mark.slow
def test_a_zip_built_with_a_map_of_ones_own_grades_the_reference_full_on_a_bag_recorded_so(
    tmp_path: Path,
) -> None:
    hidden = tmp_path / "hidden"
    hidden.mkdir()
    topics = ["--scan-topic", "/base_scan", "--odom-topic", "/wheel_odom"]
    own = ["--resolution", "0.05", "--width", "120", "--height", "100", "--origin", "-3", "-2.5",
           *topics]  # fmt: skip
    bag = hidden / "own_drive.bag"
    assert main(["sim", "kth", "--stage", "2", "--duration", "3", "--out", str(bag), *topics]) == 0
    out = tmp_path / "autograder.zip"
    argv = ["gradescope", "kth", "--out", str(out), "--hidden", str(hidden), "--only-hidden",
            "--wall-seconds", "240", *own]  # fmt: skip
    assert main(argv) == 0
    with zipfile.ZipFile(out) as archive:
        config = json.loads(archive.read("autograder.json"))
    setup = KthSetup.from_json(config["setup"])
    assert dict(setup.geometry) == dict(KTH_GEOMETRY) | {
        "resolution": 0.05, "width": 120, "height": 100,
        "map_origin_x": -3.0, "map_origin_y": -2.5,
    }  # fmt: skip
    assert (setup.scan_topic, setup.odom_topic, setup.laser_frame) == (
        "/base_scan", "/wheel_odom", None
    )  # fmt: skip
    reference = ROOT / "reference_solution" / "kth" / "mapping.py"
    root = _unpack(out, tmp_path / "container", reference)
    cache = root / "source" / "reference-cache"
    cache_before = sorted(p.name for p in cache.iterdir())
    results = run_autograder(root)
    assert results["extra_data"]["grade"] == "C"
    assert results["extra_data"]["bags"] == {"own_drive": "C"}
    assert results["score"] == 4.0
    assert [t["status"] for t in results["tests"]] == ["passed"] * 4
    # the reference's run cached with the zip's setup was the one compared with
    assert sorted(p.name for p in cache.iterdir()) == cache_before
