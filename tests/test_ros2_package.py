"""The Berkeley lab's ROS 2 package as students make it: every layout of the facts, console
scripts read without running setup.py, the launch file found by name, what is borrowed from the
lab, the errors, ROS 1 / ROS 2 detection, and the lab's own package files."""

from __future__ import annotations

import ast
import importlib
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from occugrid.assignments.ros2_package import (
    entry_points_of,
    import_mapping,
    lab_package,
    resolve_ros2_package,
    ros_version_of,
)
from occugrid.errors import SubmissionError
from occugrid.ros.launch_ros2 import load_launch_ros2

ROOT = Path(__file__).resolve().parents[1]
LAB = ROOT / "student_template" / "berkeley_ros2" / "mapping"
ROS1_TEMPLATE = ROOT / "student_template" / "berkeley" / "mapping"
GRID = "import rclpy\nWHO = 'student'\n"


def make_package(folder: Path, *, launch_at: str = "launch", grid: str = GRID) -> Path:
    """A package as `ros2 pkg create` + the lab's files make it, at `folder`."""
    shutil.copytree(LAB, folder)
    (folder / "mapping" / "occupancy_grid_2d.py").write_text(grid)
    if launch_at != "launch":
        target = folder / launch_at / "demo.launch.xml"
        target.parent.mkdir(parents=True, exist_ok=True)
        (folder / "launch" / "demo.launch.xml").rename(target)
        (folder / "launch").rmdir()
    (folder / "test").mkdir()
    (folder / "test" / "test_flake8.py").write_text("def test_flake8():\n    pass\n")
    return folder


@pytest.fixture
def clean_mapping() -> Iterator[None]:
    yield
    for name in [m for m in sys.modules if m == "mapping" or m.startswith("mapping.")]:
        del sys.modules[name]


# -- layouts --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("given", "package"),
    [
        ("mapping", "mapping"),  # the package folder itself
        ("lab6", "lab6/src/mapping"),  # the lab folder holding src/mapping
        ("lab6/src", "lab6/src/mapping"),  # a workspace's src
        ("lab6b", "lab6b/mapping"),  # the package straight in the lab folder
    ],
)
def test_every_package_layout_resolves_to_the_students_package(
    tmp_path: Path, given: str, package: str
) -> None:
    make_package(tmp_path / package)
    resolved = resolve_ros2_package(tmp_path / given)
    root = tmp_path / package
    assert resolved.name == "mapping"
    assert resolved.root == root
    assert resolved.python_paths == [root, LAB]
    assert resolved.package_dirs == [root / "mapping", LAB / "mapping"]
    assert resolved.entry_points == {"mapping_node": "mapping.mapping_node:main"}
    assert resolved.borrowed == []
    assert resolved.entry_point("mapping_node") == ("mapping.mapping_node", "main")
    assert (
        resolved.module_file("mapping.occupancy_grid_2d")
        == root / "mapping" / "occupancy_grid_2d.py"
    )
    assert resolved.module_file("mapping.mapping_node") == root / "mapping" / "mapping_node.py"
    assert resolved.find_launch("demo.launch.xml") == root / "launch" / "demo.launch.xml"


def test_a_launch_file_installed_to_share_mapping_itself_is_found(tmp_path: Path) -> None:
    make_package(tmp_path / "mapping", launch_at=".")
    resolved = resolve_ros2_package(tmp_path / "mapping")
    assert resolved.find_launch("demo.launch.xml") == tmp_path / "mapping" / "demo.launch.xml"
    assert resolved.borrowed == []


def test_what_a_package_lacks_comes_from_the_lab(tmp_path: Path) -> None:
    root = make_package(tmp_path / "mapping")
    (root / "mapping" / "mapping_node.py").unlink()
    shutil.rmtree(root / "launch")
    resolved = resolve_ros2_package(root)
    assert resolved.borrowed == ["mapping/mapping_node.py", "launch/demo.launch.xml"]
    assert resolved.module_file("mapping.mapping_node") == LAB / "mapping" / "mapping_node.py"
    assert (
        resolved.module_file("mapping.occupancy_grid_2d")
        == root / "mapping" / "occupancy_grid_2d.py"
    )
    assert resolved.find_launch("demo.launch.xml") == LAB / "launch" / "demo.launch.xml"


def test_the_starters_flat_folder_is_a_package_with_the_lab_s_setup(tmp_path: Path) -> None:
    flat = tmp_path / "lab6"
    flat.mkdir()
    (flat / "occupancy_grid_2d.py").write_text(GRID)
    shutil.copy(LAB / "mapping" / "mapping_node.py", flat)
    shutil.copy(LAB / "launch" / "demo.launch.xml", flat)
    resolved = resolve_ros2_package(flat)
    assert resolved.root == flat
    assert resolved.package_dirs == [flat, LAB / "mapping"]
    assert resolved.borrowed == ["setup.py", "mapping/__init__.py"]
    assert resolved.entry_point("mapping_node") == ("mapping.mapping_node", "main")
    assert resolved.module_file("mapping.mapping_node") == flat / "mapping_node.py"
    assert resolved.module_file("mapping.occupancy_grid_2d") == flat / "occupancy_grid_2d.py"
    assert resolved.find_launch("demo.launch.xml") == flat / "demo.launch.xml"


def test_a_single_node_file_of_any_name_is_the_lab_package_s_grid_module(tmp_path: Path) -> None:
    node_file = tmp_path / "my_grid.py"
    node_file.write_text(GRID)
    resolved = resolve_ros2_package(node_file)
    assert resolved.root == LAB
    assert resolved.modules == {"occupancy_grid_2d": node_file}
    assert resolved.module_file("mapping.occupancy_grid_2d") == node_file
    assert resolved.borrowed == ["mapping/mapping_node.py", "launch/demo.launch.xml", "setup.py"]


def test_no_solution_is_the_lab_s_own_package() -> None:
    resolved = resolve_ros2_package(None)
    assert (resolved.root, resolved.borrowed, resolved.package_dirs) == (
        LAB,
        [],
        [LAB / "mapping"],
    )
    assert lab_package() == LAB


def test_import_mapping_takes_the_submission_s_modules_then_the_lab_s(
    tmp_path: Path, clean_mapping: None
) -> None:
    root = make_package(tmp_path / "mapping", grid="WHO = 'student'\n")
    (root / "mapping" / "mapping_node.py").unlink()
    package = import_mapping(resolve_ros2_package(root))
    assert package.__path__ == [str(root / "mapping"), str(LAB / "mapping")]
    occupancy_grid_2d = importlib.import_module("mapping.occupancy_grid_2d")
    assert occupancy_grid_2d.WHO == "student"
    assert Path(occupancy_grid_2d.__file__) == root / "mapping" / "occupancy_grid_2d.py"


def test_import_mapping_loads_a_single_file_as_mapping_occupancy_grid_2d(
    tmp_path: Path, clean_mapping: None
) -> None:
    node_file = tmp_path / "submission.py"
    node_file.write_text("WHO = 'file'\n")
    package = import_mapping(resolve_ros2_package(node_file))
    assert sys.modules["mapping.occupancy_grid_2d"].WHO == "file"
    assert package.occupancy_grid_2d.WHO == "file"


def test_the_lab_s_launch_file_loads_with_find_pkg_share_of_the_package(tmp_path: Path) -> None:
    root = make_package(tmp_path / "lab6" / "src" / "mapping")
    resolved = resolve_ros2_package(tmp_path / "lab6")
    config = load_launch_ros2(resolved.find_launch("demo.launch.xml"), {"x_num": "30"},
                              packages={"mapping": resolved.root})  # fmt: skip
    node = config.node("mapping_node")
    assert (node.name, node.parameters["x/num"]) == ("mapper", 30)
    assert resolved.entry_point(node.executable) == ("mapping.mapping_node", "main")
    assert config.path == root / "launch" / "demo.launch.xml"


# -- console scripts ------------------------------------------------------------------------------


def test_an_entry_point_named_mapper_is_what_exec_mapper_runs(tmp_path: Path) -> None:
    root = make_package(tmp_path / "mapping")
    setup = root / "setup.py"
    setup.write_text(setup.read_text().replace("'mapping_node = ", "'mapper = "))
    launch = root / "launch" / "demo.launch.xml"
    launch.write_text(launch.read_text().replace('exec="mapping_node"', 'exec="mapper"'))
    resolved = resolve_ros2_package(root)
    assert resolved.entry_points == {"mapper": "mapping.mapping_node:main"}
    node = load_launch_ros2(resolved.find_launch("demo.launch.xml")).node()
    assert (node.executable, node.name) == ("mapper", "mapper")
    assert resolved.entry_point(node.executable) == ("mapping.mapping_node", "main")
    with pytest.raises(SubmissionError) as info:
        resolved.entry_point("mapping_node")
    assert str(info.value) == (
        f"{setup}: no console_scripts entry point 'mapping_node' (the launch file's exec=); "
        "it has: mapper"
    )


def test_setup_py_is_read_not_run_with_names_and_f_strings_resolved(tmp_path: Path) -> None:
    root = tmp_path / "mapping"
    root.mkdir()
    marker = tmp_path / "ran"
    (root / "setup.py").write_text(
        "from setuptools import setup\n"
        f"open({str(marker)!r}, 'w').write('setup.py was run')\n"
        "package_name = 'mapping'\nnode = package_name + '.mapping_node'\n"
        "setup(name=package_name, entry_points={'console_scripts': [\n"
        "    f'mapping_node = {node}:main',\n"
        "    'grid = ' + package_name + '.occupancy_grid_2d:main',\n"
        "    'extra=mapping.extra:run',\n"
        "]}, data_files=some_call())\n"
    )
    (root / "setup.cfg").write_text(
        "[develop]\nscript_dir=$base/lib/mapping\n"
        "[options.entry_points]\nconsole_scripts =\n    grid = mapping.other:main\n"
        "    cfg_only = mapping.cfg:main\n"
    )
    assert entry_points_of(root) == {
        "mapping_node": "mapping.mapping_node:main",
        "grid": "mapping.occupancy_grid_2d:main",
        "extra": "mapping.extra:run",
    }
    assert not marker.exists()


def test_setup_cfg_gives_the_entry_points_when_setup_py_has_none(tmp_path: Path) -> None:
    (tmp_path / "setup.py").write_text("from setuptools import setup\nsetup(name='mapping')\n")
    (tmp_path / "setup.cfg").write_text(
        "[options.entry_points]\nconsole_scripts =\n    mapping_node = mapping.mapping_node:main\n"
    )
    assert entry_points_of(tmp_path) == {"mapping_node": "mapping.mapping_node:main"}
    (tmp_path / "setup.cfg").write_text("[options.entry_points]\nconsole_scripts =\n    broken\n")
    with pytest.raises(SubmissionError) as info:
        entry_points_of(tmp_path)
    assert str(info.value) == (
        f"{tmp_path / 'setup.cfg'}: console_scripts entry 'broken' is not 'name = module:function'"
    )


def test_an_entry_point_to_a_missing_module_is_one_line(tmp_path: Path) -> None:
    root = make_package(tmp_path / "mapping")
    setup = root / "setup.py"
    setup.write_text(
        setup.read_text().replace(
            "'mapping_node = mapping.mapping_node:main',",
            "'mapping_node = mapping.mapping_node:main',\n            "
            "'occupancy = mapping.occupancy:main',",
        )
    )
    resolved = resolve_ros2_package(root)
    with pytest.raises(SubmissionError) as info:
        resolved.entry_point("occupancy")
    assert str(info.value) == (
        f"{setup}: entry point 'occupancy = mapping.occupancy:main' names module "
        "mapping.occupancy, which the package does not have"
    )


def test_a_setup_py_that_does_not_parse_names_its_line(tmp_path: Path) -> None:
    root = make_package(tmp_path / "mapping")
    (root / "setup.py").write_text("from setuptools import setup\nsetup(name='mapping'\n")
    with pytest.raises(SubmissionError) as info:
        resolve_ros2_package(root)
    assert str(info.value) == f"{root / 'setup.py'}:2: syntax error: '(' was never closed"


# -- errors ---------------------------------------------------------------------------------------


def test_a_package_not_named_mapping_is_one_line(tmp_path: Path) -> None:
    root = make_package(tmp_path / "mapper")
    manifest = root / "package.xml"
    manifest.write_text(manifest.read_text().replace("<name>mapping</name>", "<name>mapper</name>"))
    with pytest.raises(SubmissionError) as info:
        resolve_ros2_package(root)
    assert str(info.value) == (
        f"{root}: the package is named 'mapper', not 'mapping' (the launch file runs "
        'pkg="mapping" and mapping_node.py imports mapping.occupancy_grid_2d): rename it'
    )


def test_two_launch_files_of_one_name_are_one_line(tmp_path: Path) -> None:
    root = make_package(tmp_path / "mapping")
    shutil.copy(root / "launch" / "demo.launch.xml", root / "demo.launch.xml")
    resolved = resolve_ros2_package(root)
    with pytest.raises(SubmissionError) as info:
        resolved.find_launch("demo.launch.xml")
    assert str(info.value) == (
        f"{root}: 2 launch files named demo.launch.xml (demo.launch.xml, launch/demo.launch.xml); "
        "ros2 launch refuses to choose: keep one"
    )


def test_build_and_install_folders_are_not_part_of_the_package(tmp_path: Path) -> None:
    lab6 = tmp_path / "lab6"
    root = make_package(lab6 / "src" / "mapping")
    share = lab6 / "install" / "mapping" / "share" / "mapping"
    share.mkdir(parents=True)
    shutil.copy(root / "package.xml", share)
    shutil.copy(root / "launch" / "demo.launch.xml", share)
    resolved = resolve_ros2_package(lab6)
    assert resolved.root == root
    assert resolved.find_launch("demo.launch.xml") == root / "launch" / "demo.launch.xml"


def test_a_folder_that_is_neither_package_nor_node_file_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(SubmissionError) as info:
        resolve_ros2_package(tmp_path)
    assert str(info.value) == (
        f"{tmp_path}: neither a ROS 2 package (no package.xml or setup.py in it or below) nor a "
        "folder with occupancy_grid_2d.py: give the mapping package folder or occupancy_grid_2d.py"
    )


def test_exec_with_the_ros1_script_name_says_to_run_the_console_script(tmp_path: Path) -> None:
    resolved = resolve_ros2_package(make_package(tmp_path / "mapping"))
    with pytest.raises(SubmissionError) as info:
        resolved.entry_point("mapping_node.py")
    assert str(info.value) == (
        f"{tmp_path / 'mapping' / 'setup.py'}: no console_scripts entry point 'mapping_node.py' "
        "(the launch file's exec=); it has: mapping_node (ROS 2 runs the console script: "
        'exec="mapping_node")'
    )


def test_a_grid_module_beside_setup_py_is_named_where_it_is(tmp_path: Path) -> None:
    root = make_package(tmp_path / "mapping")
    (root / "mapping" / "occupancy_grid_2d.py").rename(root / "occupancy_grid_2d.py")
    with pytest.raises(SubmissionError) as info:
        resolve_ros2_package(root)
    assert str(info.value) == (
        f"{root}: the package has no mapping/occupancy_grid_2d.py (ros2 pkg create makes the "
        "mapping/ folder: put occupancy_grid_2d.py in it); it is at "
        f"{root / 'occupancy_grid_2d.py'}, where colcon does not install it"
    )


def test_a_package_without_the_grid_module_is_one_line(tmp_path: Path) -> None:
    root = make_package(tmp_path / "mapping")
    (root / "mapping" / "occupancy_grid_2d.py").unlink()
    with pytest.raises(SubmissionError) as info:
        resolve_ros2_package(root)
    assert str(info.value) == (
        f"{root}: the package has no mapping/occupancy_grid_2d.py (ros2 pkg create makes the "
        "mapping/ folder: put occupancy_grid_2d.py in it)"
    )


def test_two_packages_none_named_mapping_is_one_line(tmp_path: Path) -> None:
    for name in ("alpha", "beta"):
        (tmp_path / "src" / name).mkdir(parents=True)
        (tmp_path / "src" / name / "package.xml").write_text(
            f"<package><name>{name}</name></package>"
        )
    with pytest.raises(SubmissionError) as info:
        resolve_ros2_package(tmp_path)
    assert str(info.value) == (
        f"{tmp_path}: 2 packages and none named 'mapping': src/alpha (alpha), src/beta (beta)"
    )


def test_not_a_python_file_and_a_missing_path_are_one_line(tmp_path: Path) -> None:
    text = tmp_path / "grid.txt"
    text.write_text("x")
    with pytest.raises(SubmissionError) as info:
        resolve_ros2_package(text)
    assert str(info.value) == (
        f"{text}: not a Python file (give the mapping package or occupancy_grid_2d.py)"
    )
    with pytest.raises(SubmissionError) as info:
        resolve_ros2_package(tmp_path / "nope")
    assert str(info.value) == f"{tmp_path / 'nope'}: no such file or folder"


# -- which ROS ------------------------------------------------------------------------------------


def test_ros_version_of_tells_the_two_forms_apart(tmp_path: Path) -> None:
    assert ros_version_of(None) == 1
    assert ros_version_of(ROS1_TEMPLATE) == 1
    assert ros_version_of(ROS1_TEMPLATE / "src" / "occupancy_grid_2d.py") == 1
    assert ros_version_of(LAB) == 2
    ros2_file = tmp_path / "grid.py"
    ros2_file.write_text("from rclpy.node import Node\n")
    assert ros_version_of(ros2_file) == 2
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "occupancy_grid_2d.py").write_text("import numpy as np\n")
    assert ros_version_of(bare) == 1
    shutil.copy(LAB / "launch" / "demo.launch.xml", bare)
    assert ros_version_of(bare) == 2
    manifest_only = tmp_path / "manifest"
    manifest_only.mkdir()
    shutil.copy(LAB / "package.xml", manifest_only)
    assert ros_version_of(manifest_only) == 2


def test_no_solution_is_the_ros2_template_in_a_kit_that_holds_only_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the ROS 2 form's student bundle ships student_template/berkeley_ros2 alone
    (tmp_path / "student_template" / "berkeley_ros2").mkdir(parents=True)
    monkeypatch.setenv("OCCUGRID_ROOT", str(tmp_path))
    assert ros_version_of(None) == 2
    (tmp_path / "student_template" / "berkeley").mkdir()
    assert ros_version_of(None) == 1


# -- the lab's package files ----------------------------------------------------------------------


def test_lab_package_is_what_ros2_pkg_create_makes_with_the_lab_s_files() -> None:
    files = sorted(str(p.relative_to(LAB)) for p in LAB.rglob("*") if p.is_file())
    assert files == [
        "launch/demo.launch.xml",
        "mapping/__init__.py",
        "mapping/mapping_node.py",
        "mapping/occupancy_grid_2d.py",
        "package.xml",
        "resource/mapping",
        "setup.cfg",
        "setup.py",
    ]
    assert (LAB / "resource" / "mapping").read_text() == ""
    manifest = ET.parse(LAB / "package.xml").getroot()
    assert manifest.get("format") == "3"
    assert manifest.findtext("name") == "mapping"
    assert manifest.findtext("export/build_type") == "ament_python"
    assert [d.text for d in manifest.findall("depend")] == [
        "rclpy", "visualization_msgs", "geometry_msgs", "sensor_msgs", "std_msgs", "tf2_ros",
    ]  # fmt: skip
    assert entry_points_of(LAB) == {"mapping_node": "mapping.mapping_node:main"}
    assert "install_scripts=$base/lib/mapping" in (LAB / "setup.cfg").read_text()


def test_lab_mapping_node_imports_the_grid_from_the_mapping_package() -> None:
    tree = ast.parse((LAB / "mapping" / "mapping_node.py").read_text())
    imports = [
        (n.module, [a.name for a in n.names]) for n in tree.body if isinstance(n, ast.ImportFrom)
    ]
    assert imports == [("mapping.occupancy_grid_2d", ["OccupancyGrid2d"])]
    main = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "main")
    calls = [ast.unparse(n.func) for n in ast.walk(main) if isinstance(n, ast.Call)]
    assert sorted(calls) == [
        "OccupancyGrid2d", "node.destroy_node", "node.get_logger", "node.get_logger().error",
        "rclpy.init", "rclpy.shutdown", "rclpy.spin",
    ]  # fmt: skip
