"""The Berkeley student template: the lab's package as it ships, run unmodified; it says which
TODO to fill and never contains the solution."""

from __future__ import annotations

import ast
import importlib.util
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from berkeley_bags import drive_records, write

from occugrid.assignments.berkeley import run_berkeley
from occugrid.errors import NodeError
from occugrid.ros import SITE_DIR
from occugrid.ros.launch import load_launch

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "student_template" / "berkeley" / "mapping"
SOURCE = TEMPLATE / "src" / "occupancy_grid_2d.py"
PER_RAY = ROOT / "tests" / "submissions" / "berkeley" / "perray_walk.py"
FIXTURE_LAUNCH = ROOT / "tests" / "fixtures" / "berkeley" / "demo.launch"

LAB_PARAMS = {
    "/mapper/random_downsample": 0.1,
    "/mapper/x/num": 25,
    "/mapper/x/min": -10.0,
    "/mapper/x/max": 10.0,
    "/mapper/y/num": 25,
    "/mapper/y/min": -10.0,
    "/mapper/y/max": 10.0,
    "/mapper/update/occupied": 0.7,
    "/mapper/update/occupied_threshold": 0.97,
    "/mapper/update/free": 0.3,
    "/mapper/update/free_threshold": 0.03,
    "/mapper/topics/sensor": "/scan",
    "/mapper/topics/vis": "/vis/map",
    "/mapper/frames/sensor": "base_link",
    "/mapper/frames/fixed": "odom",
}


@pytest.fixture(scope="module")
def drive_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write(tmp_path_factory.mktemp("bags") / "drive.bag", drive_records())


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for n in ast.walk(tree):
        if isinstance(n, ast.Import):
            names.update(a.name for a in n.names)
        elif isinstance(n, ast.ImportFrom):
            names.update(f"{n.module}.{a.name}" for a in n.names)
    return names


def method_source(path: Path, name: str) -> str:
    tree = ast.parse(path.read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef))
    method = next(n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == name)
    return ast.get_source_segment(path.read_text(), method) or ""


def test_package_has_the_labs_files() -> None:
    files = sorted(str(p.relative_to(TEMPLATE)) for p in TEMPLATE.rglob("*") if p.is_file())
    assert files == [
        "CMakeLists.txt",
        "launch/demo.launch",
        "package.xml",
        "src/mapping_node.py",
        "src/occupancy_grid_2d.py",
    ]
    assert "<name>mapping</name>" in (TEMPLATE / "package.xml").read_text()
    assert "project(mapping)" in (TEMPLATE / "CMakeLists.txt").read_text()


def test_source_makes_the_labs_imports_and_has_its_methods() -> None:
    assert imports(SOURCE) == {
        "rospy",
        "tf2_ros",
        "tf",
        "numpy",
        "sensor_msgs.msg.LaserScan",
        "visualization_msgs.msg.Marker",
        "geometry_msgs.msg.Point",
        "std_msgs.msg.ColorRGBA",
    }
    assert imports(TEMPLATE / "src" / "mapping_node.py") == {
        "sys",
        "rospy",
        "occupancy_grid_2d.OccupancyGrid2d",
    }
    tree = ast.parse(SOURCE.read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef))
    assert cls.name == "OccupancyGrid2d"
    assert [n.name for n in cls.body if isinstance(n, ast.FunctionDef)] == [
        "__init__",
        "Initialize",
        "LoadParameters",
        "RegisterCallbacks",
        "SensorCallback",
        "PointToVoxel",
        "VoxelCenter",
        "ProbabilityToLogOdds",
        "LogOddsToProbability",
        "Colormap",
        "Visualize",
    ]


def test_launch_file_declares_the_labs_args_and_parameters() -> None:
    config = load_launch(TEMPLATE / "launch" / "demo.launch")
    assert config.params == LAB_PARAMS
    assert len(config.args) == 15
    (mapper,) = config.nodes
    assert (mapper.name, mapper.pkg, mapper.type, mapper.output) == (
        "/mapper",
        "mapping",
        "mapping_node.py",
        "screen",
    )
    assert load_launch(FIXTURE_LAUNCH).params == LAB_PARAMS
    assert (
        load_launch(TEMPLATE / "launch" / "demo.launch", {"x_num": "50"}).params["/mapper/x/num"]
        == 50
    )


def test_skeleton_loads_only_what_the_lab_gave() -> None:
    loaded = set(re.findall(r'get_param\("([^"]+)"', method_source(SOURCE, "LoadParameters")))
    assert loaded == {
        "~random_downsample",
        "~update/occupied",
        "~update/occupied_threshold",
        "~update/free",
        "~update/free_threshold",
    }
    callback = method_source(SOURCE, "SensorCallback")
    assert "angle_increment" not in callback and "self._map[" not in callback
    assert callback.count("# TODO!") == 2


def test_given_helpers_compute_the_handouts_values() -> None:
    if SITE_DIR not in sys.path:
        sys.path.insert(0, SITE_DIR)
    spec = importlib.util.spec_from_file_location("berkeley_template_helpers", SOURCE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    grid = object.__new__(module.OccupancyGrid2d)
    grid._x_min, grid._y_min, grid._x_res, grid._y_res = -10.0, -10.0, 0.8, 0.8
    assert grid.PointToVoxel(0.79, -10.0) == (13, 0)
    assert grid.PointToVoxel(-10.5, 0.0) == (0, 12)  # int() truncates toward zero
    assert grid.VoxelCenter(0, 24) == pytest.approx((-9.6, 9.6))
    table = [grid.ProbabilityToLogOdds(p / 10) for p in range(1, 10)]
    assert [round(v, 3) for v in table] == [
        -2.197, -1.386, -0.847, -0.405, 0.0, 0.405, 0.847, 1.386, 2.197,
    ]  # fmt: skip
    assert grid.LogOddsToProbability(0.0) == 0.5
    grid._map = np.array([[math.log(3.0)]])
    colour = grid.Colormap(0, 0)
    assert (colour.r, colour.g, colour.b, colour.a) == pytest.approx((0.75, 0.1, 0.25, 0.75))


def test_template_as_shipped_stops_at_its_load_parameters_todos(drive_bag: Path) -> None:
    with pytest.raises(NodeError) as caught:
        run_berkeley(drive_bag)
    text = str(caught.value)
    assert text.startswith(f"the node crashed: {SOURCE}:")
    assert (
        "in RegisterCallbacks: AttributeError: 'OccupancyGrid2d' object has no attribute " in text
    )
    assert text.endswith(
        "'_sensor_topic' (fill the TODOs in LoadParameters: self._sensor_topic is set under "
        "'Topics')"
    )
    run = caught.value.run  # type: ignore[attr-defined]
    todos = [r.text.split(" (")[0] for r in run.log if r.level == "WARN"]
    assert todos == [
        "TODO not filled in yet: LoadParameters: dimensions and bounds",
        "TODO not filled in yet: LoadParameters: topics",
        "TODO not filled in yet: LoadParameters: frames",
    ]


def test_template_with_parameters_filled_runs_and_names_its_sensor_callback_todos(
    drive_bag: Path, tmp_path: Path
) -> None:
    source = SOURCE.read_text()
    start, end = source.index("    def LoadParameters"), source.index("    def RegisterCallbacks")
    solved = PER_RAY.read_text()
    load = solved[
        solved.index("    def LoadParameters") : solved.index("    def RegisterCallbacks")
    ]
    student = tmp_path / "occupancy_grid_2d.py"
    student.write_text(source[:start] + load + source[end:])
    run = run_berkeley(drive_bag, student, overrides={"random_downsample": "1.0"})
    assert run.grid is not None and run.grid.shape == (25, 25)
    assert not run.grid.any()  # all unknown
    todos = [r.text.split(" (")[0] for r in run.log if r.text.startswith("TODO")]
    assert todos == [
        "TODO not filled in yet: SensorCallback: the angle of the ray in the fixed frame",
        "TODO not filled in yet: SensorCallback: the walk along the ray that updates self._map",
    ]
    assert run.scans == 25
    assert run.marker is not None and len(run.marker.points) == 625
    assert np.allclose(run.marker.colors, [0.5, 0.1, 0.5, 0.75])
