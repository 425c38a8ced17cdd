"""The Berkeley lab 6 student bundle: the lab's package as the template, the public bags and the
correct maps (with the targeted scans' maps the self-check needs), nothing of the reference
(checked here independently of the release's own leak check), and installable on its own: the
slow test installs it into a fresh virtualenv and runs `occugrid check berkeley` from it."""

from __future__ import annotations

import ast
import json
import shutil
import subprocess
from pathlib import Path

import pytest
from bundles import BUNDLE_TOP_LEVEL, bodies_found, bundle_files, function_bodies, install

from grader.berkeley.hints import MISTAKES
from grader.berkeley.scenarios import SCENARIOS
from grader.release import LABS, reference_leaks
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping" / "src" / "occupancy_grid_2d.py"
TEMPLATE = ROOT / "student_template" / "berkeley" / "mapping" / "src" / "occupancy_grid_2d.py"
PACKAGE = ("CMakeLists.txt", "launch/demo.launch", "package.xml")
PACKAGE += ("src/mapping_node.py", "src/occupancy_grid_2d.py")


@pytest.fixture(scope="module")
def bundle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("release") / "c106a-lab6"
    assert main(["release", "berkeley", "--out", str(out)]) == 0
    return out


def test_bundle_holds_the_package_bags_maps_readme_and_the_kit(bundle: Path) -> None:
    files = bundle_files(bundle)
    assert {f.split("/")[0] for f in files} - {"notebooks"} == BUNDLE_TOP_LEVEL
    assert [f for f in files if f.startswith("student_template/")] == [
        f"student_template/berkeley/mapping/{name}" for name in PACKAGE
    ]
    for name in PACKAGE:
        shipped = bundle / "student_template/berkeley/mapping" / name
        assert (
            shipped.read_bytes() == (ROOT / "student_template/berkeley/mapping" / name).read_bytes()
        )
    assert [f for f in files if f.startswith("bags/")] == [
        "bags/berkeley/README.md",
        "bags/berkeley/lab_room.bag",
        "bags/berkeley/lab_room.png",
        "bags/berkeley/lab_room_mcap/lab_room_mcap.mcap",
        "bags/berkeley/lab_room_mcap/metadata.yaml",
        "bags/berkeley/lab_room_nodrift.bag",
        "bags/berkeley/lab_room_nodrift.png",
    ]
    assert [f for f in files if f.startswith("correct_maps/")] == sorted(
        [
            *(
                f"correct_maps/berkeley/{bag}/{name}"
                for bag in ("lab_room", "lab_room_nodrift")
                for name in ("fine_map.png", "map.npy", "map.png", "replay.npz")
            ),
            *(f"correct_maps/berkeley/scenarios/{s.name}.npy" for s in SCENARIOS),
            # the correct maps after every scan: the self-check's replay viewers
            *(f"correct_maps/berkeley/scenarios/{s.name}_replay.npz" for s in SCENARIOS),
            # the maps of the known mistakes, from which the check names them: never their code
            *(
                f"correct_maps/berkeley/mistakes/{mistake}/{name}"
                for mistake in MISTAKES
                for name in (
                    "lab_room/map.npy",
                    "lab_room_nodrift/map.npy",
                    *(f"scenarios/{s.name}.npy" for s in SCENARIOS),
                )
            ),
        ]
    )
    readme = (ROOT / "docs" / "students_berkeley.md").read_text()
    assert (bundle / "README.md").read_text() == readme
    for picture in ("berkeley_lab_room_nodrift_map.png", "berkeley_pose_ignored_map_diff.png"):
        assert f'src="images/{picture}"' in readme
        assert (bundle / "images" / picture).is_file()


def test_bundle_leaves_out_the_reference_tests_and_the_other_lab(bundle: Path) -> None:
    files = bundle_files(bundle)
    assert not [f for f in files if f.split("/")[0] in ("reference_solution", "tests", "bench")]
    assert "kth" not in {
        part for f in files if f.split("/")[0] != "grader" for part in f.split("/")[:2]
    }
    assert "grader/berkeley/check.py" in files
    assert not {"grader/release.py", "grader/kth/mistakes.py"} & set(files)
    assert not {"grader/berkeley/mistakes.py"} & set(files)
    assert {"grader/roles.py", "grader/roles.json", "grader/berkeley/hints.py"} <= set(files)
    assert not [f for f in files if f.startswith("grader/gradescope/")]
    # notebook 01 runs the reference: it cannot run in a student's kit
    assert "notebooks/01_log_odds.ipynb" not in files
    for notebook in (f for f in files if f.startswith("notebooks/")):
        cells = json.loads((bundle / notebook).read_text())["cells"]
        code = "".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
        assert "reference_solution" not in code, notebook
        assert Path(notebook).name.startswith("berkeley_"), notebook


def test_no_reference_function_students_write_is_in_the_bundle(bundle: Path) -> None:
    # the functions the lab hands out are in the template as they are in the reference; every
    # other function of the reference is what students write (or the reference's own way of it)
    given = function_bodies(TEMPLATE.read_text())
    secret = {
        b: name for b, name in function_bodies(REFERENCE.read_text()).items() if b not in given
    }
    assert {"LoadParameters", "SensorCallback", "Visualize"} <= set(secret.values())
    assert not {"PointToVoxel", "ProbabilityToLogOdds", "Colormap"} & set(secret.values())
    assert bodies_found(bundle, secret) == []
    reference_files = {p.read_bytes() for p in REFERENCE.parent.glob("*.py")}
    assert not reference_files & {p.read_bytes() for p in bundle.rglob("*.py")}


def test_leak_check_finds_sensor_callback_with_renamed_variables(
    bundle: Path, tmp_path: Path
) -> None:
    tampered = tmp_path / "tampered"
    shutil.copytree(bundle / "student_template", tampered / "student_template")
    source = REFERENCE.read_text()
    callback = next(
        n for n in ast.walk(ast.parse(source)) if getattr(n, "name", "") == "SensorCallback"
    )
    copied = ast.get_source_segment(source, callback).replace("msg", "scan")
    (tampered / "mine.py").write_text("class Mine:\n    " + copied.replace("\n", "\n    ") + "\n")
    spec = LABS["berkeley"]
    public = [ROOT / spec.template, ROOT / "occugrid"]
    leaks = reference_leaks(tampered, ROOT / spec.reference, spec.given, public)
    assert (
        "mine.py: Mine.SensorCallback is occupancy_grid_2d.py:OccupancyGrid2d.SensorCallback"
        in leaks
    )
    assert reference_leaks(bundle, ROOT / spec.reference, spec.given, public) == []


@pytest.mark.slow
def test_slow_bundle_installs_in_a_fresh_venv_and_checks_the_template(
    bundle: Path, tmp_path: Path
) -> None:
    """pip install -e from the bundle alone, then the self-check of the untouched template."""
    bin_dir, env = install(bundle, tmp_path)
    done = subprocess.run(
        [bin_dir / "occugrid", "check", "berkeley", "--out", str(tmp_path / "check")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    template = bundle / "student_template" / "berkeley" / "mapping"
    assert lines[0] == f"Berkeley lab 6 self-check of {template}"
    assert "Checkpoint 1: not passed" in lines and "Checkpoint 2: not passed" in lines
    # all but one: 8 + 11 (the overrides' topics and frames are 2 of the 8)
    assert sum(line.startswith("  FAILED  ") for line in lines) == 19
    assert (
        "  passed  Initialize() returns False without ~update/free_threshold"
        " (advice: not counted for the checkpoint)"
    ) in lines
    # the template's node stops in RegisterCallbacks: no map, so no pictures of one
    assert sorted(p.name for p in (tmp_path / "check").iterdir()) == ["report.html"]
