"""The student bundle of lab 6's ROS 2 form: the ament_python package as the template, the
rosbag2 drives and their correct maps (with the ROS 1 form's maps of the targeted scans and the
known mistakes, which the self-check reuses), nothing of either form's reference (checked here
independently of the release's own leak check, and the leak check shown to refuse a template
holding the ROS 2 reference's code), and installable on its own: the slow test installs it into
a fresh virtualenv and runs `occugrid run berkeley` of a shipped bag with the template there."""

from __future__ import annotations

import ast
import contextlib
import io
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from bundles import BUNDLE_TOP_LEVEL, bodies_found, bundle_files, function_bodies, install

from grader.berkeley.hints import MISTAKES
from grader.berkeley.scenarios import SCENARIOS
from grader.release import LABS, lab_secrets, reference_leaks
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "berkeley_ros2" / "mapping"
TEMPLATE = ROOT / "student_template" / "berkeley_ros2" / "mapping"
ROS1_REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping" / "src"
PACKAGE = (
    "launch/demo.launch.xml",
    "mapping/__init__.py",
    "mapping/mapping_node.py",
    "mapping/occupancy_grid_2d.py",
    "package.xml",
    "resource/mapping",
    "setup.cfg",
    "setup.py",
)
DRIVES = ("lab_room", "lab_room_lds02_mcap", "lab_room_mcap", "lab_room_nodrift")
STORAGE = {
    "lab_room": "lab_room.db3",
    "lab_room_lds02_mcap": "lab_room_lds02_mcap.mcap",
    "lab_room_mcap": "lab_room_mcap.mcap",
    "lab_room_nodrift": "lab_room_nodrift.db3",
}


@pytest.fixture(scope="module")
def released(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    """The bundle, and what `occugrid release berkeley_ros2` printed."""
    out = tmp_path_factory.mktemp("release") / "c106a-lab6-ros2"
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        assert main(["release", "berkeley_ros2", "--out", str(out)]) == 0
    return out, printed.getvalue().splitlines()


@pytest.fixture(scope="module")
def bundle(released: tuple[Path, list[str]]) -> Path:
    return released[0]


def _source_of(path: Path, name: str) -> str:
    source = path.read_text()
    node = next(n for n in ast.walk(ast.parse(source)) if getattr(n, "name", "") == name)
    return ast.get_source_segment(source, node)


def test_bundle_holds_the_ros2_package_bags_maps_readme_and_the_kit(bundle: Path) -> None:
    files = bundle_files(bundle)
    assert {f.split("/")[0] for f in files} - {"notebooks"} == BUNDLE_TOP_LEVEL
    assert [f for f in files if f.startswith("student_template/")] == [
        f"student_template/berkeley_ros2/mapping/{name}" for name in PACKAGE
    ]
    for name in PACKAGE:
        assert (bundle / "student_template/berkeley_ros2/mapping" / name).read_bytes() == (
            TEMPLATE / name
        ).read_bytes()
    assert [f for f in files if f.startswith("bags/")] == sorted(
        [
            "bags/berkeley_ros2/README.md",
            "bags/berkeley_ros2/lab_room.png",
            "bags/berkeley_ros2/lab_room_nodrift.png",
            *(f"bags/berkeley_ros2/{d}/{STORAGE[d]}" for d in DRIVES),
            *(f"bags/berkeley_ros2/{d}/metadata.yaml" for d in DRIVES),
        ]
    )
    assert [f for f in files if f.startswith("correct_maps/")] == sorted(
        [
            *(
                f"correct_maps/berkeley_ros2/{drive}/{name}"
                for drive in DRIVES
                for name in ("fine_map.png", "map.npy", "map.png", "replay.npz")
            ),
            # the ROS 1 form's maps the self-check reuses: the targeted scans' (with their
            # replays, for the viewers), and those of the known mistakes (maps only, never their
            # code)
            *(f"correct_maps/berkeley/scenarios/{s.name}.npy" for s in SCENARIOS),
            *(f"correct_maps/berkeley/scenarios/{s.name}_replay.npz" for s in SCENARIOS),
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
    assert (bundle / "README.md").read_text() == (
        ROOT / "docs" / "students_berkeley_ros2.md"
    ).read_text()
    assert "notebooks/berkeley_student.ipynb" in files


def test_bundle_leaves_out_the_references_tests_and_the_ros1_forms_files(bundle: Path) -> None:
    files = bundle_files(bundle)
    assert not [f for f in files if f.split("/")[0] in ("reference_solution", "tests", "bench")]
    # of the ROS 1 form: no template, no bags, no bag maps; of DD2410: nothing but grader code
    assert not [f for f in files if f.startswith(("student_template/berkeley/", "bags/berkeley/"))]
    assert not [f for f in files if f.startswith("correct_maps/berkeley/lab_room")]
    assert "kth" not in {
        part for f in files if f.split("/")[0] != "grader" for part in f.split("/")[:2]
    }
    # the same grader modules as the ROS 1 form's bundle: the ones `occugrid check` imports
    assert "grader/berkeley/check.py" in files
    assert not {"grader/release.py", "grader/kth/mistakes.py", "grader/berkeley/mistakes.py"} & set(
        files
    )
    assert not [f for f in files if f.startswith("grader/gradescope/")]
    assert [f for f in files if f.startswith("notebooks/")] == ["notebooks/berkeley_student.ipynb"]


def test_release_says_what_it_left_out_and_how_students_check(
    released: tuple[Path, list[str]],
) -> None:
    bundle, printed = released
    assert printed[0].startswith(f"wrote {bundle}: {len(bundle_files(bundle))} files, ")
    assert "  left out notebooks/01_log_odds.ipynb: it runs the reference solution" in printed
    assert "  left out grader/berkeley/mistakes.py: the grading side only" in printed
    assert printed[-1] == f"students: cd {bundle} && pip install -e . && occugrid check berkeley"


def test_no_function_of_either_reference_students_write_is_in_the_bundle(bundle: Path) -> None:
    # the functions the starter hands out are in the template as they are in the reference
    given = {body for path in TEMPLATE.rglob("*.py") for body in function_bodies(path.read_text())}
    secret = {
        b: f"{path.name}:{name}"
        for path in [*REFERENCE.glob("*.py"), *ROS1_REFERENCE.glob("*.py")]
        for b, name in function_bodies(path.read_text()).items()
        if b not in given
    }
    names = set(secret.values())
    assert {
        "occupancy_grid_2d.py:load_parameters",
        "occupancy_grid_2d.py:sensor_callback",
        "occupancy_grid_2d.py:visualize",
        "ray_updates.py:update_map",  # the core the ROS 2 reference links to
        "occupancy_grid_2d.py:SensorCallback",  # the ROS 1 form's
    } <= names
    assert not {"occupancy_grid_2d.py:point_to_voxel", "mapping_node.py:main"} & names
    assert bodies_found(bundle, secret) == []
    reference_files = {
        p.read_bytes() for folder in (REFERENCE, ROS1_REFERENCE) for p in folder.glob("*.py")
    }
    # a reference file that is the starter's byte for byte (mapping_node.py) is no secret
    handed_out = {(TEMPLATE / f).read_bytes() for f in PACKAGE if f.endswith(".py")}
    shipped = {p.read_bytes() for p in bundle.rglob("*.py")}
    assert not (reference_files - handed_out) & shipped
    for secret_args in lab_secrets(ROOT, "berkeley_ros2"):
        assert reference_leaks(bundle, *secret_args) == []


def _kit_with_template(kit: Path, occupancy_grid_2d: str) -> Path:
    """A copy of the checkout's layout (folders linked) whose ROS 2 template's
    occupancy_grid_2d.py is `occupancy_grid_2d`."""
    kit.mkdir()
    for name in ("pyproject.toml", "docs", "occugrid", "grader", "notebooks", "bags"):
        (kit / name).symlink_to(ROOT / name)
    for name in ("correct_maps", "reference_solution"):
        (kit / name).symlink_to(ROOT / name)
    (kit / "student_template").mkdir()
    (kit / "student_template" / "berkeley").symlink_to(ROOT / "student_template" / "berkeley")
    template = kit / "student_template" / "berkeley_ros2" / "mapping"
    shutil.copytree(TEMPLATE, template)
    (template / "mapping" / "occupancy_grid_2d.py").write_text(occupancy_grid_2d)
    return kit


def test_release_refuses_a_template_holding_the_ros2_references_sensor_callback(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    source = (TEMPLATE / "mapping" / "occupancy_grid_2d.py").read_text()
    mine = _source_of(TEMPLATE / "mapping" / "occupancy_grid_2d.py", "sensor_callback")
    theirs = _source_of(REFERENCE / "occupancy_grid_2d.py", "sensor_callback")
    pasted = source.replace(mine, theirs.replace("msg", "scan"))  # and a variable renamed
    assert pasted != source
    kit = _kit_with_template(tmp_path / "kit", pasted)
    monkeypatch.setenv("OCCUGRID_ROOT", str(kit))
    out = tmp_path / "bundle"
    assert main(["release", "berkeley_ros2", "--out", str(out)]) == 2
    # the function named, renamed variable and all (its lines, with `scan`, are not the
    # reference's lines); the whole error is one message, as the command line prints it
    assert capsys.readouterr().err.splitlines() == [
        "occugrid: error: the bundle would hold the reference solution:",
        "  student_template/berkeley_ros2/mapping/mapping/occupancy_grid_2d.py: "
        "OccupancyGrid2d.sensor_callback is occupancy_grid_2d.py:OccupancyGrid2d.sensor_callback",
    ]
    assert not out.exists()
    assert not list(tmp_path.glob(".bundle*"))  # nothing half written


def test_leak_check_finds_the_shared_core_and_each_forms_reference_in_the_other_bundle(
    tmp_path: Path,
) -> None:
    # ray_updates.py, which the ROS 2 reference reaches through a symbolic link, with renamed
    # variables; and the ROS 2 reference's load_parameters in what a ROS 1 bundle would ship
    core = _source_of(ROS1_REFERENCE / "ray_updates.py", "update_map").replace("scan", "laser")
    load = _source_of(REFERENCE / "occupancy_grid_2d.py", "load_parameters")
    for name, code in (("core.py", core), ("load.py", load)):
        (tmp_path / name).write_text("class Mine:\n    " + code.replace("\n", "\n    ") + "\n")
    ros2 = [
        leak for s in lab_secrets(ROOT, "berkeley_ros2") for leak in reference_leaks(tmp_path, *s)
    ]
    assert "core.py: Mine.update_map is ray_updates.py:RayUpdates.update_map" in ros2
    ros1 = [leak for s in lab_secrets(ROOT, "berkeley") for leak in reference_leaks(tmp_path, *s)]
    assert (
        "load.py: Mine.load_parameters is occupancy_grid_2d.py:OccupancyGrid2d.load_parameters"
        in (ros1)
    )
    assert [ROOT / LABS[lab].reference for lab in ("berkeley", "berkeley_ros2")] == [
        secret[0] for secret in lab_secrets(ROOT, "berkeley")
    ]


@pytest.mark.slow
def test_slow_bundle_installs_in_a_fresh_venv_runs_and_checks_the_template(
    bundle: Path, tmp_path: Path
) -> None:
    """pip install -e from the bundle alone, then `occugrid run berkeley` of the untouched
    template (the default there: the bundle holds only the ROS 2 form) on a shipped bag, and
    `occugrid check berkeley` of it: the grader's ROS 2 tests against the shipped maps."""
    bin_dir, env = install(bundle, tmp_path)
    out = tmp_path / "run"
    done = subprocess.run(
        [
            bin_dir / "occugrid",
            "run",
            "berkeley",
            "bags/berkeley_ros2/lab_room_nodrift",
            "--out",
            out,
        ],
        cwd=bundle,
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == (
        "note: the node subscribes to /todo/sensor_topic (sensor_msgs/LaserScan), which the bag "
        "does not carry (its LaserScan topics: /scan)"
    )
    assert sum("which the node never declares: rclpy ignores it" in line for line in lines) == 10
    assert (
        "bags/berkeley_ros2/lab_room_nodrift: 0 scans, 0.000 s in sensor_callback "
        "(0.000 s of it in visualize)"
    ) in lines
    log = (out / "node.log").read_text()
    template = bundle / "student_template" / "berkeley_ros2" / "mapping" / "mapping"
    assert (
        "TODO not filled in yet: load_parameters: topics (self._sensor_topic, self._vis_topic) "
        f"({template / 'occupancy_grid_2d.py'})"
    ) in log
    assert np.load(out / "map.npy", allow_pickle=False).tolist() == [[0.0]]
    stats = json.loads((out / "stats.json").read_text())
    assert stats["ros"] == 2 and stats["scans"] == 0
    checked = subprocess.run(
        [bin_dir / "occugrid", "check", "berkeley", "--out", tmp_path / "check"],
        cwd=bundle,
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    assert checked.returncode == 0, checked.stderr
    lines = checked.stdout.splitlines()
    assert lines[0] == f"Berkeley lab 6 self-check of {template.parent}"
    assert "Checkpoint 1: not passed" in lines and "Checkpoint 2: not passed" in lines
    # checkpoint 1: both parameter tables, the overrides' topics and frames, and the 10 names
    # the TODOs declare; checkpoint 2: the 8 targeted scans, downsampling and the 4 bags (the
    # 1 x 1 placeholder map)
    assert sum(line.startswith("  FAILED  ") for line in lines) == 14 + 13
    assert [line for line in lines if line.startswith("  passed  ")] == [
        f"  passed  the node declares '{name}'"
        for name in (
            "update/occupied",
            "update/occupied_threshold",
            "update/free",
            "update/free_threshold",
            "random_downsample",
        )
    ]
    assert (
        "      The launch file passes 'x/num' (25) but the node declares no parameter of that "
        "name, nor one like it (declared and not set by the launch: none): rclpy ignores "
        "'x/num'; declare it, self.declare_parameter('x/num', 25)."
    ) in lines
    assert sorted(p.name for p in (tmp_path / "check").iterdir()) == [*DRIVES, "report.html"]
    where = subprocess.run(
        [bin_dir / "python", "-c", "import occugrid; print(occugrid.__file__)"],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        cwd=tmp_path,
    )
    assert where.stdout.strip() == str(bundle / "occugrid" / "__init__.py")
