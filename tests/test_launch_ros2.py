"""ROS 2 launch: the lab's demo.launch.xml in both forms, every XML construct, YAML parameter
files, Python launch files, what launch_ros passes the node, and the errors."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

from occugrid.errors import LaunchError
from occugrid.ros import SITE_DIR_ROS2
from occugrid.ros.launch import parse_overrides
from occugrid.ros.launch_ros2 import (
    Ros2LaunchConfig,
    Ros2LaunchNode,
    load_launch_ros2,
    typed_value,
)

ROOT = Path(__file__).resolve().parents[1]
LAB_LAUNCH = ROOT / "student_template" / "berkeley_ros2" / "mapping" / "launch" / "demo.launch.xml"
LAUNCH_2026 = Path(__file__).parent / "fixtures" / "berkeley_ros2" / "demo_2026_03.launch.xml"
LAB_LAUNCH_PY = Path(__file__).parent / "fixtures" / "berkeley_ros2" / "demo.launch.py"

LAB_ARGS = {
    "fixed_frame": "odom",
    "sensor_frame": "base_link",
    "sensor_topic": "/scan",
    "vis_topic": "/vis/map",
    "x_num": "25",
    "x_min": "-10.0",
    "x_max": "10.0",
    "y_num": "25",
    "y_min": "-10.0",
    "y_max": "10.0",
    "occupied_update": "0.7",
    "occupied_threshold": "0.97",
    "free_update": "0.3",
    "free_threshold": "0.03",
    "random_downsample": "0.1",
}
COMMON_PARAMS = {
    "frames/fixed": "odom",
    "frames/sensor": "base_link",
    "topics/vis": "/vis/map",
    "topics/sensor": "/scan",
}
UPDATE_PARAMS = {
    "update/occupied": 0.7,
    "update/occupied_threshold": 0.97,
    "update/free": 0.3,
    "update/free_threshold": 0.03,
    "random_downsample": 0.1,
}
GRID = {"num": 25, "min": -10.0, "max": 10.0}


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def launch(
    tmp_path: Path, body: str, name: str = "t.launch.xml", **overrides: str
) -> Ros2LaunchConfig:
    return load_launch_ros2(write(tmp_path, name, f"<launch>\n{body}\n</launch>\n"), overrides)


def only_node(config: Ros2LaunchConfig) -> Ros2LaunchNode:
    assert len(config.nodes) == 1
    return config.nodes[0]


def error_of(tmp_path: Path, body: str, **overrides: str) -> str:
    with pytest.raises(LaunchError) as info:
        launch(tmp_path, body, **overrides)
    return str(info.value)


NODE = '<node pkg="mapping" exec="mapping_node" name="mapper">\n{}\n</node>'


# -- the lab's demo.launch.xml (Fall 2025: x/num ...) ----------------------------------------------


def test_lab_launch_declares_the_15_args_with_the_lab_defaults() -> None:
    config = load_launch_ros2(LAB_LAUNCH)
    assert config.arguments == LAB_ARGS
    assert config.unknown_arguments == []


def test_lab_launch_node_is_mapper_running_mapping_node_with_typed_parameters() -> None:
    node = only_node(load_launch_ros2(LAB_LAUNCH))
    assert (node.package, node.executable, node.name, node.namespace) == (
        "mapping",
        "mapping_node",
        "mapper",
        "/",
    )
    assert node.output == "screen"
    assert node.parameters == {
        **COMMON_PARAMS,
        **{f"{axis}/{key}": value for axis in "xy" for key, value in GRID.items()},
        **UPDATE_PARAMS,
    }
    assert type(node.parameters["x/num"]) is int
    assert type(node.parameters["x/min"]) is float
    assert node.where == f"{LAB_LAUNCH}:31"


def test_lab_launch_ros_argv_names_the_node_and_passes_each_param_typed() -> None:
    node = only_node(load_launch_ros2(LAB_LAUNCH))
    argv = node.ros_argv()
    assert argv[:4] == ["--ros-args", "-r", "__node:=mapper", "-p"]
    pairs = argv[4::2]
    assert argv[3::2] == ["-p"] * 15
    assert pairs[:6] == [
        "frames/fixed:=odom",
        "frames/sensor:=base_link",
        "topics/vis:=/vis/map",
        "topics/sensor:=/scan",
        "x/num:=25",
        "x/min:=-10.0",
    ]
    assert pairs[-1] == "random_downsample:=0.1"


def test_overrides_replace_arg_defaults_and_are_typed_by_yaml() -> None:
    config = load_launch_ros2(LAB_LAUNCH, {"x_num": "50", "x_min": "-5", "fixed_frame": "map"})
    params = only_node(config).parameters
    assert params["x/num"] == 50
    assert params["x/min"] == -5 and type(params["x/min"]) is int  # rclpy will reject an int
    assert params["frames/fixed"] == "map"
    assert config.arguments["x_num"] == "50"


def test_the_last_of_duplicate_overrides_wins_as_ros2_launch_takes_them() -> None:
    overrides = parse_overrides(["x_num:=10", "y_num:=7", "x_num:=40"])
    params = only_node(load_launch_ros2(LAB_LAUNCH, overrides)).parameters
    assert (params["x/num"], params["y/num"]) == (40, 7)


def test_an_override_no_arg_declares_is_accepted_and_listed() -> None:
    config = load_launch_ros2(LAB_LAUNCH, {"x_num_arg": "50"})
    assert config.unknown_arguments == ["x_num_arg"]
    assert only_node(config).parameters["x/num"] == 25


def test_launch_2026_03_passes_the_grid_as_x_num_param() -> None:
    config = load_launch_ros2(LAUNCH_2026, {"x_num_arg": "40"})
    assert only_node(config).parameters == {
        **COMMON_PARAMS,
        **{f"{axis}_{key}_param": value for axis in "xy" for key, value in GRID.items()},
        "x_num_param": 40,
        **UPDATE_PARAMS,
    }
    assert config.arguments["x_num_arg"] == "40"


def test_the_python_form_of_the_lab_launch_gives_the_same_node(tmp_path: Path) -> None:
    overrides = {"x_num": "40", "sensor_topic": "/scan_filtered"}
    xml = load_launch_ros2(LAB_LAUNCH, overrides)
    python = load_launch_ros2(LAB_LAUNCH_PY, overrides)
    assert python.arguments == xml.arguments == {**LAB_ARGS, **overrides}
    xml_node, python_node = only_node(xml), only_node(python)
    assert python_node.parameters == xml_node.parameters
    assert python_node.parameters["x/num"] == 40
    assert python_node.ros_argv() == xml_node.ros_argv()
    assert python_node.where == f"{LAB_LAUNCH_PY}:48"


# -- the YAML typing rule -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("25", 25),
        ("-10.0", -10.0),
        ("1.0", 1.0),
        ("1e3", "1e3"),  # YAML 1.1: no dot, so a string
        ("odom", "odom"),
        ("/scan", "/scan"),
        ("'1'", "1"),
        ("true", True),
        ("False", False),
        ("", ""),
        ("[1, 2, 3]", [1, 2, 3]),
        ("[a, b]", ["a", "b"]),
    ],
)
def test_typed_value_follows_pyyaml_safe_load(text: str, value: object) -> None:
    result = typed_value(text)
    assert result == value
    assert type(result) is type(value)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("{a: 1}", "'{a: 1}' is a dict, not a parameter value"),
        ("[1, a]", "'[1, a]' is a list, but not a non-empty one of items of one type"),
        ("[]", "'[]' is a list, but not a non-empty one of items of one type"),
        ("a: b: c", "'a: b: c' is not valid YAML (mapping values are not allowed here at line 1)"),
    ],
)
def test_typed_value_rejects_what_ros_cannot_hold(text: str, reason: str) -> None:
    with pytest.raises(ValueError) as info:
        typed_value(text)
    assert str(info.value).startswith(reason)


# -- XML constructs -------------------------------------------------------------------------------


def test_let_and_var_compose_and_let_overrides_an_arg(tmp_path: Path) -> None:
    node = only_node(
        launch(
            tmp_path,
            '<arg name="ns" default="robot"/>\n<let name="topic" value="/$(var ns)/scan"/>\n'
            '<let name="ns" value="other"/>\n'
            + NODE.format(
                '<param name="t" value="$(var topic)"/><param name="n" value="$(var ns)"/>'
            ),
        )
    )
    assert node.parameters == {"t": "/robot/scan", "n": "other"}


def test_env_substitution_uses_the_environment_or_the_default(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OCCUGRID_TEST_FRAME", "base_scan")
    monkeypatch.delenv("OCCUGRID_UNSET", raising=False)
    params = only_node(
        launch(
            tmp_path,
            NODE.format(
                '<param name="a" value="$(env OCCUGRID_TEST_FRAME)"/>'
                '<param name="b" value="$(env OCCUGRID_UNSET 12)"/>'
                '<param name="c" value="$(env OCCUGRID_UNSET \'\')"/>'
            ),
        )
    ).parameters
    assert params == {"a": "base_scan", "b": 12, "c": ""}


def test_env_without_default_and_unset_is_an_error_with_the_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("OCCUGRID_UNSET", raising=False)
    text = error_of(tmp_path, NODE.format('<param name="a" value="$(env OCCUGRID_UNSET)"/>'))
    assert (
        text
        == f"{tmp_path / 't.launch.xml'}:2: environment variable 'OCCUGRID_UNSET' does not exist"
    )


def test_set_env_and_unset_env_change_what_env_reads(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OCCUGRID_GONE", "here")
    params = only_node(
        launch(
            tmp_path,
            '<set_env name="OCCUGRID_SET" value="odom"/><unset_env name="OCCUGRID_GONE"/>\n'
            + NODE.format(
                '<param name="a" value="$(env OCCUGRID_SET)"/>'
                '<param name="b" value="$(env OCCUGRID_GONE gone)"/>'
            ),
        )
    ).parameters
    assert params == {"a": "odom", "b": "gone"}


def test_arg_choices_accept_theirs_and_refuse_others(tmp_path: Path) -> None:
    body = (
        '<arg name="lidar" default="lds01">\n<choice value="lds01"/><choice value="lds02"/>\n</arg>'
    )
    assert launch(tmp_path, body, lidar="lds02").arguments == {"lidar": "lds02"}
    assert error_of(tmp_path, body, lidar="lds03") == (
        f"{tmp_path / 't.launch.xml'}:2: launch argument 'lidar' is 'lds03', not one of its "
        "choices: lds01, lds02"
    )


def test_eval_computes_with_vars_inside_quotes(tmp_path: Path) -> None:
    params = only_node(
        launch(
            tmp_path,
            '<arg name="n" default="25"/>\n'
            + NODE.format(
                '<param name="twice" value="$(eval \'$(var n) * 2\')"/>'
                '<param name="res" value="$(eval \'20.0 / $(var n)\')"/>'
                '<param name="big" value="$(eval \'$(var n) > 10\')"/>'
                '<param name="pi" value="$(eval \'round(pi, 2)\')"/>'
            ),
        )
    ).parameters
    assert params == {"twice": 50, "res": 0.8, "big": True, "pi": 3.14}


def test_eval_that_raises_is_one_line_with_the_file_and_line(tmp_path: Path) -> None:
    text = error_of(tmp_path, NODE.format('<param name="a" value="$(eval \'1 / 0\')"/>'))
    assert text == (
        f"{tmp_path / 't.launch.xml'}:2: PythonExpression '1 / 0' raised "
        "ZeroDivisionError: division by zero"
    )


def test_find_pkg_share_uses_the_given_packages_then_package_xml_above(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    write(pkg, "package.xml", "<package format='3'><name>mapping</name></package>")
    body = NODE.format(
        '<param name="share" value="$(find-pkg-share mapping)"/>'
        '<param name="prefix" value="$(find-pkg-prefix mapping)"/>'
        '<param name="other" value="$(find-pkg-share other)/x.yaml"/>'
    )
    path = write(pkg / "launch", "t.launch.xml", f"<launch>{body}</launch>")
    params = only_node(load_launch_ros2(path, packages={"other": tmp_path / "o"})).parameters
    assert params == {
        "share": str(pkg.resolve()),
        "prefix": str(pkg.resolve()),
        "other": f"{tmp_path / 'o'}/x.yaml",
    }


def test_an_unknown_package_is_an_error_naming_it(tmp_path: Path) -> None:
    text = error_of(tmp_path, NODE.format('<param name="a" value="$(find-pkg-share nope)"/>'))
    assert text == f"{tmp_path / 't.launch.xml'}:2: package 'nope' not found (known packages: none)"


def test_node_attributes_reach_ros_argv_in_launch_ros_order(tmp_path: Path) -> None:
    node = only_node(
        launch(
            tmp_path,
            '<node pkg="mapping" exec="mapping_node" name="mapper" namespace="robot1" '
            'output="log" args="--verbose \'a b\'" ros_args="--log-level debug" exec_name="m">\n'
            '<remap from="/scan" to="/robot1/scan"/><param name="x" value="1"/>'
            '<remap from="vis" to="/vis/map"/>\n</node>',
        )
    )
    assert (node.namespace, node.output) == ("/robot1", "log")
    assert node.arguments == ["--verbose", "a b"]
    assert node.ros_arguments == ["--log-level", "debug"]
    assert node.remappings == [("/scan", "/robot1/scan"), ("vis", "/vis/map")]
    assert node.ros_argv() == [
        "--verbose", "a b",
        "--ros-args", "--log-level", "debug",
        "--ros-args", "-r", "__node:=mapper", "-r", "__ns:=/robot1",
        "-p", "x:=1",
        "-r", "/scan:=/robot1/scan", "-r", "vis:=/vis/map",
    ]  # fmt: skip


def test_args_split_into_words_keeping_substitutions_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("OCCUGRID_UNSET", raising=False)
    node = only_node(
        launch(
            tmp_path,
            '<arg name="cfg" default="map.rviz"/>\n<node pkg="rviz2" exec="rviz2" '
            "args=\"-d $(dirname)/$(var cfg) --x $(env OCCUGRID_UNSET 'a b') 'q r'\"/>",
        )
    )
    assert node.arguments == ["-d", f"{tmp_path}/map.rviz", "--x", "a b", "q r"]


def test_ros_argv_keeps_each_value_type_through_yaml(tmp_path: Path) -> None:
    node = only_node(
        launch(
            tmp_path,
            NODE.format(
                '<param name="s" value="\'1\'"/><param name="b" value="true"/>'
                '<param name="l" value="1,2" value-sep=","/><param name="e" value=""/>'
            ),
        )
    )
    assert node.parameters == {"s": "1", "b": True, "l": [1, 2], "e": ""}
    pairs = node.ros_argv()[4::2]
    assert pairs == ["s:='1'", "b:=true", "l:=[1, 2]", "e:=''"]
    assert {p.split(":=")[0]: typed_value(p.split(":=")[1]) for p in pairs} == node.parameters


def test_ros_argv_with_params_dir_writes_the_files_launch_ros_writes(tmp_path: Path) -> None:
    node = only_node(launch(tmp_path, NODE.format('<param name="x/num" value="25"/>')))
    argv = node.ros_argv(params_dir=tmp_path)
    assert argv == [
        "--ros-args",
        "-r",
        "__node:=mapper",
        "--params-file",
        str(tmp_path / "launch_params_0.yaml"),
    ]
    assert yaml.safe_load((tmp_path / "launch_params_0.yaml").read_text()) == {
        "/**": {"ros__parameters": {"x/num": 25}}
    }


def test_plain_text_yaml_cannot_type_stays_a_string_and_type_forces_one(tmp_path: Path) -> None:
    node = only_node(
        launch(
            tmp_path,
            '<arg name="n" default="25"/>\n'
            + NODE.format(
                '<param name="d" value="{b: 1}"/><param name="mixed" value="[1, a]"/>'
                '<param name="s" type="str" value="$(var n)"/>'
                '<param name="f" type="float" value="$(var n)"/>'
                '<param name="i" type="int" value="7"/>'
            ),
        )
    )
    assert node.parameters == {"d": "{b: 1}", "mixed": "[1, a]", "s": "25", "f": 25.0, "i": 7}
    assert type(node.parameters["f"]) is float


def test_nested_params_are_joined_with_dots(tmp_path: Path) -> None:
    node = only_node(
        launch(
            tmp_path,
            NODE.format(
                '<param name="grid"><param name="x"><param name="num" value="25"/></param>'
                '<param name="res" value="0.8"/></param>'
            ),
        )
    )
    assert node.parameters == {"grid.x.num": 25, "grid.res": 0.8}


def test_group_scopes_lets_and_namespaces_unless_unscoped(tmp_path: Path) -> None:
    config = launch(
        tmp_path,
        '<let name="v" value="outer"/>\n'
        '<group><push_ros_namespace namespace="robot1"/><let name="v" value="inner"/>'
        '<node pkg="p" exec="a" name="a"><param name="v" value="$(var v)"/></node></group>\n'
        '<node pkg="p" exec="b" name="b"><param name="v" value="$(var v)"/></node>\n'
        '<group scoped="false"><let name="v" value="leaked"/></group>\n'
        '<node pkg="p" exec="c" name="c"><param name="v" value="$(var v)"/></node>',
    )
    seen = [(n.name, n.namespace, n.parameters["v"]) for n in config.nodes]
    assert seen == [("a", "/robot1", "inner"), ("b", "/", "outer"), ("c", "/", "leaked")]


def test_push_ros_namespace_nests_and_an_absolute_node_namespace_replaces(tmp_path: Path) -> None:
    config = launch(
        tmp_path,
        '<push_ros_namespace namespace="fleet"/>\n<group><push_ros_namespace namespace="r1"/>'
        '<node pkg="p" exec="a" name="a"/><node pkg="p" exec="b" name="b" namespace="cam"/>'
        '<node pkg="p" exec="c" name="c" namespace="/abs"/></group>',
    )
    assert [n.namespace for n in config.nodes] == ["/fleet/r1", "/fleet/r1/cam", "/abs"]
    assert config.nodes[0].fqn == "/fleet/r1/a"


def test_if_and_unless_choose_actions(tmp_path: Path) -> None:
    body = (
        '<arg name="two" default="false"/>\n'
        '<node pkg="p" exec="a" name="a"/>\n'
        '<node pkg="p" exec="b" name="b" if="$(var two)"/>\n'
        '<node pkg="p" exec="c" name="c" unless="$(var two)"/>'
    )
    assert [n.name for n in launch(tmp_path, body).nodes] == ["a", "c"]
    assert [n.name for n in launch(tmp_path, body, two="True").nodes] == ["a", "b"]


def test_include_passes_lets_and_every_launch_configuration(tmp_path: Path) -> None:
    write(
        tmp_path,
        "inner.launch.xml",
        '<launch><arg name="x_num" default="25"/><arg name="topic"/>'
        '<node pkg="mapping" exec="mapping_node" name="mapper">'
        '<param name="x/num" value="$(var x_num)"/><param name="topic" value="$(var topic)"/>'
        '<param name="frame" value="$(var frame)"/></node></launch>',
    )
    config = launch(
        tmp_path,
        '<arg name="frame" default="odom"/>\n'
        '<include file="$(dirname)/inner.launch.xml"><let name="topic" value="/scan"/></include>',
        frame="map",
    )
    assert only_node(config).parameters == {"x/num": 25, "topic": "/scan", "frame": "map"}
    assert config.arguments == {"frame": "map", "x_num": "25", "topic": "/scan"}


def test_a_launch_file_that_includes_itself_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "t.launch.xml"
    assert error_of(tmp_path, '<include file="$(filename)"/>') == (
        f"{path}:2: {path} includes itself (through {path})"
    )


def test_timer_actions_are_evaluated_at_once(tmp_path: Path) -> None:
    config = launch(tmp_path, '<timer period="2.0"><node pkg="p" exec="e" name="late"/></timer>')
    assert [n.name for n in config.nodes] == ["late"]


def test_execute_process_is_an_error_naming_the_command(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "bag.launch.py",
        "from launch import LaunchDescription\nfrom launch.actions import ExecuteProcess\n"
        "def generate_launch_description():\n"
        "    return LaunchDescription([ExecuteProcess(cmd=['ros2', 'bag', 'play', 'x'])])\n",
    )
    with pytest.raises(LaunchError) as info:
        load_launch_ros2(path)
    assert str(info.value) == (
        f"{path}:4: ExecuteProcess runs 'ros2 bag play x', which occugrid never does (it replays "
        "the bag and runs the node itself): leave it out of the launch file the kit runs"
    )


def test_opaque_function_reads_the_context(tmp_path: Path) -> None:
    config = load_launch_ros2(
        write(
            tmp_path,
            "o.launch.py",
            "from launch import LaunchDescription\n"
            "from launch.actions import DeclareLaunchArgument, OpaqueFunction\n"
            "from launch.substitutions import LaunchConfiguration\n"
            "from launch_ros.actions import Node\n"
            "def nodes(context):\n"
            "    n = int(context.perform_substitution(LaunchConfiguration('n')))\n"
            "    return [Node(package='p', executable='e', name=f'm{i}') for i in range(n)]\n"
            "def generate_launch_description():\n"
            "    return LaunchDescription([DeclareLaunchArgument('n', default_value='1'),\n"
            "                              OpaqueFunction(function=nodes)])\n",
        ),
        {"n": "3"},
    )
    assert [n.name for n in config.nodes] == ["m0", "m1", "m2"]


def test_an_include_missing_a_required_arg_names_it_and_the_line(tmp_path: Path) -> None:
    inner = write(tmp_path, "inner.launch.xml", '<launch>\n  <arg name="topic"/>\n</launch>')
    text = error_of(tmp_path, '<include file="inner.launch.xml"/>')
    assert text == (
        f"{inner}:2: launch argument 'topic' is required (it has no default) and was not "
        "given: pass topic:=VALUE"
    )


def test_a_missing_required_arg_of_the_file_itself_is_an_error(tmp_path: Path) -> None:
    body = '<arg name="robot" description="which robot"/>\n' + NODE.format("")
    text = error_of(tmp_path, body)
    assert text == (
        f"{tmp_path / 't.launch.xml'}:2: launch argument 'robot' is required (it has no default) "
        "and was not given: pass robot:=VALUE"
    )
    assert launch(tmp_path, body, robot="tb3").arguments == {"robot": "tb3"}


# -- parameter files ------------------------------------------------------------------------------

PARAMS_YAML = """\
/**:
  ros__parameters:
    x/num: 25
    frames:
      fixed: odom
mapper:
  ros__parameters:
    x/num: 40
/robot1/mapper:
  ros__parameters:
    x/num: 60
other:
  ros__parameters:
    x/num: 1
"""


def test_param_from_file_takes_wildcard_then_the_node_s_own_keys(tmp_path: Path) -> None:
    write(tmp_path, "params.yaml", PARAMS_YAML)
    body = (
        '<node pkg="mapping" exec="mapping_node" name="mapper"{}>'
        '<param from="$(dirname)/params.yaml"/></node>'
    )
    plain = only_node(launch(tmp_path, body.format("")))
    assert plain.parameters == {"x/num": 40, "frames.fixed": "odom"}
    spaced = only_node(launch(tmp_path, body.format(' namespace="robot1"')))
    assert spaced.parameters == {"x/num": 60, "frames.fixed": "odom"}
    assert plain.ros_argv() == [
        "--ros-args", "-r", "__node:=mapper", "--params-file", str(tmp_path / "params.yaml")
    ]  # fmt: skip


def test_params_merge_in_document_order_and_a_node_key_beats_a_later_wildcard(
    tmp_path: Path,
) -> None:
    write(tmp_path, "a.yaml", "mapper:\n  ros__parameters:\n    x: 1\n    y: 1\n")
    write(tmp_path, "b.yaml", "/**:\n  ros__parameters:\n    x: 2\n    z: 2\n")
    node = only_node(
        launch(
            tmp_path,
            NODE.format(
                '<param name="y" value="3"/><param from="$(dirname)/a.yaml"/>'
                '<param from="$(dirname)/b.yaml"/><param name="z" value="4"/>'
            ),
        )
    )
    # y: the file after the inline param wins; x: mapper's key beats /** from a later file;
    # z: both are /**, the later one wins
    assert node.parameters == {"y": 1, "x": 1, "z": 4}


def test_nested_namespace_keys_make_the_node_name(tmp_path: Path) -> None:
    write(tmp_path, "p.yaml", "robot1:\n  mapper:\n    ros__parameters:\n      a: {b: true}\n")
    node = only_node(
        launch(
            tmp_path,
            '<node pkg="p" exec="e" name="mapper" namespace="/robot1">'
            '<param from="$(dirname)/p.yaml"/></node>',
        )
    )
    assert node.parameters == {"a.b": True}


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("- 1\n- 2\n", "not a ROS 2 parameters file (expected node_name: (or /**:), then "
         "ros__parameters:, then the parameters)"),
        ("x_num: 25\n", "'x_num' holds a value outside ros__parameters, so this is not a ROS 2 "
         "parameters file (expected node_name: (or /**:), then ros__parameters:, then the "
         "parameters)"),
        ("ros__parameters:\n  a: 1\n", "ros__parameters must be under a node name (expected "
         "node_name: (or /**:), then ros__parameters:, then the parameters)"),
        ("mapper:\n  ros__parameters: 5\n", "ros__parameters of mapper is not a mapping"),
        ("mapper:\n  ros__parameters:\n    a: [1, x]\n",
         "parameter 'a' has a value ROS 2 cannot hold ([1, 'x'])"),
        ("mapper: [\n", "not valid YAML (expected the node content, but found '<stream end>' "
         "at line 2)"),
    ],
)  # fmt: skip
def test_a_file_that_is_not_parameters_is_one_line_naming_it(
    tmp_path: Path, text: str, reason: str
) -> None:
    path = write(tmp_path, "bad.yaml", text)
    message = error_of(tmp_path, NODE.format('<param from="$(dirname)/bad.yaml"/>'))
    assert message == f"{path}: {reason}"


def test_a_missing_parameters_file_is_an_error_with_the_node_line(tmp_path: Path) -> None:
    message = error_of(tmp_path, NODE.format('<param from="$(dirname)/none.yaml"/>'))
    assert message == (
        f"{tmp_path / 't.launch.xml'}:2: parameters file {tmp_path / 'none.yaml'} does not exist"
    )


# -- XML errors -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("body", "line", "reason"),
    [
        ('<node pkg="mapping" type="mapping_node.py" name="mapper"/>', 2,
         "unexpected attribute(s) of <node>: type (ROS 2 names the executable exec=)"),
        ('<arg name="x" value="1"/>', 2, "unexpected attribute(s) of <arg>: value (a ROS 2 <arg> "
         "has only default=; set a value with <let name value>)"),
        ('<node pkg="mapping" name="mapper"/>', 2, "<node> is missing the attribute exec="),
        ('<rosparam file="x.yaml"/>', 2,
         "<rosparam> is not allowed here (in ROS 2 launch XML); is this a ROS 1 launch file?"),
        ('<param name="a" value="1"/>', 2,
         "<param> is not allowed here (inside <node>); is this a ROS 1 launch file?"),
        ('<executable cmd="ls"/>', 2, "<executable> runs a program, which occugrid never "
         "does (it replays the bag and runs the node itself): leave it out of the launch file the "
         "kit runs"),
        ('<frobnicate/>', 2, "unknown tag <frobnicate>"),
        (NODE.format('<param name="a"/>'), 3, "<param name='a'> needs value= (or nested <param>s)"),
        (NODE.format('<param name="a" value="$(arg x)"/>'), 3,
         "unknown substitution $(arg) (ROS 2 reads a launch argument with $(var NAME)) in "
         "'$(arg x)'"),
        (NODE.format('<param name="a" value="$(find mapping)"/>'), 3,
         "unknown substitution $(find) (ROS 2 finds a package with $(find-pkg-share NAME)) in "
         "'$(find mapping)'"),
        (NODE.format('<param name="a" value="$(frob)"/>'), 3,
         "unknown substitution $(frob) in '$(frob)'"),
        (NODE.format('<param name="a" value="$(var x"/>'), 3, "unterminated $(var in '$(var x'"),
        (NODE.format('<param name="a" value="$(command ls)"/>'), 3, "$(command) runs a program or "
         "needs a ROS install, which occugrid never does in '$(command ls)'"),
        (NODE.format('<param name="a" value="$(var nope)"/>'), 2,
         "launch configuration 'nope' does not exist (declare it with an arg or a let)"),
        ('<let name="d" value="{b: 1}"/>' + NODE.format('<param name="a" value="$(var d)"/>'),
         2, "parameter 'a': '{b: 1}' is a dict, "
         "not a parameter value (bool, int, float, str or a list of one of them): quote it to "
         "make it a string"),
        ('<node pkg="p" exec="e" name="a/b"/>', 2,
         "node name 'a/b' is not a valid ROS 2 node name (letters, digits, '_')"),
        ('<arg name="c" default="x"/><node pkg="p" exec="e" if="$(var c)"/>', 2,
         "condition 'x' is not a boolean ('true', 'false', '1' or '0')"),
    ],
)  # fmt: skip
def test_xml_errors_are_one_line_with_file_and_line(
    tmp_path: Path, body: str, line: int, reason: str
) -> None:
    assert error_of(tmp_path, body) == f"{tmp_path / 't.launch.xml'}:{line}: {reason}"


def test_the_launch_root_may_carry_a_version(tmp_path: Path) -> None:
    path = write(
        tmp_path, "v.launch.xml", '<launch version="0.1.1"><arg name="a" default="1"/></launch>'
    )
    assert load_launch_ros2(path).arguments == {"a": "1"}


def test_malformed_xml_names_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, "bad.launch.xml", "<launch>\n<arg name='x'>\n</launch>\n")
    with pytest.raises(LaunchError) as info:
        load_launch_ros2(path)
    assert str(info.value) == f"{path}:3: malformed XML: mismatched tag (column 3)"


def test_a_ros1_launch_file_is_named_as_such(tmp_path: Path) -> None:
    path = write(tmp_path, "demo.launch", "<launch/>")
    with pytest.raises(LaunchError) as info:
        load_launch_ros2(path)
    assert str(info.value) == (
        f"{path}: a ROS 1 roslaunch file; ROS 2 launch reads *.launch.xml and *.launch.py"
    )


# -- Python launch files --------------------------------------------------------------------------

PY_LAUNCH = """\
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction
from launch.substitutions import LaunchConfiguration, PythonExpression, TextSubstitution
from launch_ros.actions import Node, PushRosNamespace
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    x_num = LaunchConfiguration('x_num')
    return LaunchDescription([
        DeclareLaunchArgument('x_num', default_value='25'),
        DeclareLaunchArgument('fixed_frame', default_value=TextSubstitution(text='odom')),
        Node(
            package='mapping',
            executable='mapping_node',
            name='mapper',
            output='screen',
            parameters=[
                {'x/num': x_num, 'frames': {'fixed': LaunchConfiguration('fixed_frame')},
                 'x/res': PythonExpression(['20.0 / ', x_num]), 'label': ParameterValue(
                     '1', value_type=str), 'plain': 0.5, 'ints': [1, 2], 'flag': 'true'},
                PARAMS,
            ],
            remappings=[('/scan', '/scan_filtered')],
            arguments=['--extra'],
            ros_arguments=['--log-level', 'debug'],
        ),
        GroupAction([PushRosNamespace('robot1'),
                     Node(package='mapping', executable='other', namespace='cam')]),
    ])
"""


def py_launch(tmp_path: Path, text: str, **overrides: str) -> Ros2LaunchConfig:
    return load_launch_ros2(write(tmp_path, "demo.launch.py", text), overrides)


def test_python_launch_file_is_evaluated_like_launch_ros(tmp_path: Path) -> None:
    params = write(tmp_path, "p.yaml", "mapper:\n  ros__parameters:\n    plain: 0.25\n")
    config = py_launch(tmp_path, PY_LAUNCH.replace("PARAMS", repr(str(params))), x_num="40")
    assert config.arguments == {"x_num": "40", "fixed_frame": "odom"}
    mapper, other = config.nodes
    assert mapper.parameters == {
        "x/num": 40,
        "frames.fixed": "odom",
        "x/res": 0.5,
        "label": "1",
        "plain": 0.25,
        "ints": [1, 2],
        "flag": True,
    }
    assert mapper.remappings == [("/scan", "/scan_filtered")]
    assert mapper.where == f"{tmp_path / 'demo.launch.py'}:13"
    assert mapper.ros_argv() == [
        "--extra", "--ros-args", "--log-level", "debug",
        "--ros-args", "-r", "__node:=mapper",
        "-p", "x/num:=40", "-p", "frames.fixed:=odom", "-p", "x/res:=0.5", "-p", "label:='1'",
        "-p", "plain:=0.5", "-p", "ints:=[1, 2]", "-p", "flag:=true",
        "--params-file", str(params),
        "-r", "/scan:=/scan_filtered",
    ]  # fmt: skip
    assert (other.name, other.namespace, other.executable) == (None, "/robot1/cam", "other")


def test_python_launch_leaves_no_stand_in_module_behind(tmp_path: Path) -> None:
    py_launch(tmp_path, PY_LAUNCH.replace("PARAMS", "{}"))
    assert SITE_DIR_ROS2 not in sys.path
    assert not [m for m in sys.modules if m.split(".")[0] in ("launch", "launch_ros")]


def test_a_run_with_the_stand_ins_on_sys_path_keeps_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(SITE_DIR_ROS2 + "/")
    monkeypatch.delitem(sys.modules, "launch", raising=False)
    py_launch(tmp_path, PY_LAUNCH.replace("PARAMS", "{}"))
    assert sys.path.count(SITE_DIR_ROS2) == 0
    assert sys.modules["launch"].__file__ == f"{SITE_DIR_ROS2}/launch/__init__.py"
    for name in [m for m in sys.modules if m.split(".")[0] in ("launch", "launch_ros")]:
        monkeypatch.delitem(sys.modules, name)


def test_python_include_passes_launch_arguments_and_reads_xml(tmp_path: Path) -> None:
    write(tmp_path, "inner.launch.xml",
          '<launch><arg name="n"/><node pkg="p" exec="e" name="xml_node">'
          '<param name="n" value="$(var n)"/></node></launch>')  # fmt: skip
    write(
        tmp_path,
        "inner.launch.py",
        "from launch import LaunchDescription\nfrom launch.actions import DeclareLaunchArgument\n"
        "from launch.substitutions import LaunchConfiguration\n"
        "from launch_ros.actions import Node\n"
        "def generate_launch_description():\n"
        "    return LaunchDescription([DeclareLaunchArgument('n'), Node(package='p',"
        " executable='e', name='py_node', parameters=[{'n': LaunchConfiguration('n')}])])\n",
    )
    config = load_launch_ros2(
        write(
            tmp_path,
            "top.launch.py",
            "import os\nfrom ament_index_python.packages import get_package_share_directory\n"
            "from launch import LaunchDescription\n"
            "from launch.actions import IncludeLaunchDescription\n"
            "from launch.launch_description_sources import PythonLaunchDescriptionSource, "
            "XMLLaunchDescriptionSource\n"
            "def generate_launch_description():\n"
            "    share = get_package_share_directory('mapping')\n"
            "    return LaunchDescription([\n"
            "        IncludeLaunchDescription(PythonLaunchDescriptionSource(\n"
            "            os.path.join(share, 'inner.launch.py')),\n"
            "            launch_arguments={'n': '3'}.items()),\n"
            "        IncludeLaunchDescription(XMLLaunchDescriptionSource(\n"
            "            os.path.join(share, 'inner.launch.xml')),\n"
            "            launch_arguments=[('n', '4')]),\n"
            "    ])\n",
        ),
        packages={"mapping": tmp_path},
    )
    assert [(n.name, n.parameters) for n in config.nodes] == [
        ("py_node", {"n": 3}),
        ("xml_node", {"n": 4}),
    ]


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("def generate_launch_description():\n    return 1 / 0\n",
         ":2: generate_launch_description() raised ZeroDivisionError: division by zero"),
        ("import nonexistent_pkg\n",
         ":1: importing the launch file raised ModuleNotFoundError: No module named "
         "'nonexistent_pkg'"),
        ("def generate_launch_description(:\n", ":1: syntax error: invalid syntax"),
        ("x = 1\n", ": no generate_launch_description() function (what ros2 launch calls)"),
        ("def generate_launch_description():\n    return []\n",
         ": generate_launch_description() returned list, not a launch.LaunchDescription"),
        ("from launch import LaunchDescription\nfrom launch_ros.actions import Node\n"
         "def generate_launch_description():\n"
         "    return LaunchDescription([Node(package='p', executable='e', parameters={'a': 1})])\n",
         ":4: generate_launch_description() raised TypeError: Node parameters must be a list of "
         "dicts and file paths, not {'a': 1}"),
        ("from launch import LaunchDescription\nfrom launch.actions import DeclareLaunchArgument\n"
         "def generate_launch_description():\n"
         "    return LaunchDescription([DeclareLaunchArgument('n', default_value=25)])\n",
         ":4: DeclareLaunchArgument raised TypeError: expected str or Substitution, got int: 25"),
        ("from launch import LaunchDescription\nfrom launch.actions import OpaqueFunction\n"
         "def boom(context):\n    raise KeyError('x')\n"
         "def generate_launch_description():\n"
         "    return LaunchDescription([OpaqueFunction(function=boom)])\n",
         ":6: OpaqueFunction raised KeyError: 'x'"),
    ],
)  # fmt: skip
def test_python_launch_errors_name_the_exception_and_the_file(
    tmp_path: Path, text: str, reason: str
) -> None:
    path = write(tmp_path, "bad.launch.py", text)
    with pytest.raises(LaunchError) as info:
        load_launch_ros2(path)
    assert str(info.value) == f"{path}{reason}"
