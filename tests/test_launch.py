"""roslaunch XML: the Berkeley demo.launch, substitutions, overrides, includes, groups, errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from occugrid.errors import LaunchError
from occugrid.ros.launch import LaunchConfig, load_launch, parse_overrides

DEMO = Path(__file__).parent / "fixtures" / "berkeley" / "demo.launch"

DEMO_ARGS = {
    "sensor_topic": "/scan",
    "vis_topic": "/vis/map",
    "sensor_frame": "base_link",
    "fixed_frame": "odom",
    "occupied_update": "0.7",
    "occupied_threshold": "0.97",
    "free_update": "0.3",
    "free_threshold": "0.03",
    "x_num": "25",
    "x_min": "-10.0",
    "x_max": "10.0",
    "y_num": "25",
    "y_min": "-10.0",
    "y_max": "10.0",
    "random_downsample": "0.1",
}


def write(tmp_path: Path, text: str, name: str = "test.launch") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def launch(tmp_path: Path, body: str, **overrides: str) -> LaunchConfig:
    return load_launch(write(tmp_path, f"<launch>\n{body}\n</launch>\n"), overrides)


# -- the lab's demo.launch -------------------------------------------------------------------------


def test_demo_launch_declares_the_15_args_with_the_lab_defaults() -> None:
    config = load_launch(DEMO)
    assert config.args == DEMO_ARGS
    assert config.warnings == []


def test_demo_launch_params_are_private_to_mapper_and_typed() -> None:
    params = load_launch(DEMO).params
    assert params == {
        "/mapper/frames/sensor": "base_link",
        "/mapper/frames/fixed": "odom",
        "/mapper/topics/sensor": "/scan",
        "/mapper/topics/vis": "/vis/map",
        "/mapper/update/occupied": 0.7,
        "/mapper/update/occupied_threshold": 0.97,
        "/mapper/update/free": 0.3,
        "/mapper/update/free_threshold": 0.03,
        "/mapper/x/num": 25,
        "/mapper/x/min": -10.0,
        "/mapper/x/max": 10.0,
        "/mapper/y/num": 25,
        "/mapper/y/min": -10.0,
        "/mapper/y/max": 10.0,
        "/mapper/random_downsample": 0.1,
    }
    assert type(params["/mapper/x/num"]) is int
    assert type(params["/mapper/x/min"]) is float


def test_demo_launch_starts_the_mapper_node() -> None:
    [mapper] = load_launch(DEMO).nodes
    assert (mapper.name, mapper.pkg, mapper.type, mapper.output) == (
        "/mapper",
        "mapping",
        "mapping_node.py",
        "screen",
    )
    assert (mapper.namespace, mapper.remaps, mapper.args) == ("/", [], [])
    assert mapper.argv() == ["__name:=mapper"]
    assert load_launch(DEMO).node("mapper") is not None


def test_command_line_override_changes_the_value_and_its_type() -> None:
    config = load_launch(DEMO, parse_overrides(["x_num:=50", "sensor_frame:=base_scan"]))
    assert config.params["/mapper/x/num"] == 50
    assert config.params["/mapper/frames/sensor"] == "base_scan"
    assert config.params["/mapper/y/num"] == 25
    assert load_launch(DEMO, {"x_num": "50.0"}).params["/mapper/x/num"] == 50.0


def test_override_of_an_unknown_arg_lists_the_declared_ones() -> None:
    with pytest.raises(LaunchError) as err:
        load_launch(DEMO, {"xnum": "50"})
    assert str(err.value) == (
        f"{DEMO}: no arg named 'xnum' in this launch file (it declares: fixed_frame, "
        "free_threshold, free_update, occupied_threshold, occupied_update, random_downsample, "
        "sensor_frame, sensor_topic, vis_topic, x_max, x_min, x_num, y_max, y_min, y_num)"
    )


def test_malformed_override_is_refused() -> None:
    with pytest.raises(LaunchError, match=r"'x_num=50' is not of the form name:=value"):
        parse_overrides(["x_num=50"])


# -- params ----------------------------------------------------------------------------------------


def test_param_types_follow_roslaunch(tmp_path: Path) -> None:
    config = launch(
        tmp_path,
        """
        <param name="auto_int" value="10" />
        <param name="auto_float" value=" 0.1 " />
        <param name="auto_bool" value="True" />
        <param name="auto_exp" value="1e-3" />
        <param name="as_str" value="10" type="str" />
        <param name="as_double" value="10" type="double" />
        <param name="as_bool" value="1" type="bool" />
        <param name="as_yaml" value="[1, 2.5, yes]" type="yaml" />
        """,
    )
    assert config.params == {
        "/auto_int": 10,
        "/auto_float": 0.1,
        "/auto_bool": True,
        "/auto_exp": "1e-3",
        "/as_str": "10",
        "/as_double": 10.0,
        "/as_bool": True,
        "/as_yaml": [1, 2.5, True],
    }


def test_param_of_the_wrong_type_names_file_and_line(tmp_path: Path) -> None:
    with pytest.raises(LaunchError) as err:
        launch(tmp_path, '<param name="n" value="ten" type="int" />')
    assert str(err.value) == f"{tmp_path / 'test.launch'}:2: param 'n': 'ten' is not a valid int"


def test_command_and_binfile_params_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match="command= runs a program, which occugrid never does"):
        launch(tmp_path, '<param name="robot_description" command="xacro robot.urdf" />')
    with pytest.raises(LaunchError, match="binfile= is not supported"):
        launch(tmp_path, '<param name="b" binfile="x.bin" />')


def test_textfile_param_is_read_relative_to_the_launch_file(tmp_path: Path) -> None:
    (tmp_path / "note.txt").write_text("hello\n")
    assert launch(tmp_path, '<param name="t" textfile="note.txt" />').params == {"/t": "hello\n"}


def test_rosparam_loads_yaml_into_the_node_namespace(tmp_path: Path) -> None:
    (tmp_path / "grid.yaml").write_text("x: {num: 30, min: -5.0}\n")
    config = launch(
        tmp_path,
        """
        <arg name="n" default="40" />
        <node name="mapper" pkg="mapping" type="mapping_node.py">
          <rosparam file="grid.yaml" />
          <rosparam param="y" subst_value="true">{num: $(arg n)}</rosparam>
        </node>
        <rosparam ns="global">{rate: 5}</rosparam>
        """,
    )
    assert config.params == {
        "/mapper/x/num": 30,
        "/mapper/x/min": -5.0,
        "/mapper/y/num": 40,
        "/global/rate": 5,
    }


# -- nodes, groups, remaps -------------------------------------------------------------------------


def test_group_namespace_applies_to_nodes_and_params(tmp_path: Path) -> None:
    config = launch(
        tmp_path,
        """
        <param name="top" value="1" />
        <group ns="robot1">
          <param name="rel" value="2" />
          <param name="/abs" value="3" />
          <group ns="arm">
            <node name="mapper" pkg="mapping" type="mapping_node.py" ns="sub">
              <param name="x/num" value="4" />
              <param name="~y" value="5" />
              <param name="/g" value="6" />
            </node>
          </group>
        </group>
        """,
    )
    assert config.params == {
        "/top": 1,
        "/robot1/rel": 2,
        "/abs": 3,
        "/robot1/arm/sub/mapper/x/num": 4,
        "/robot1/arm/sub/mapper/y": 5,
        "/g": 6,
    }
    [mapper] = config.nodes
    assert (mapper.name, mapper.namespace) == ("/robot1/arm/sub/mapper", "/robot1/arm/sub/")
    assert mapper.argv() == ["__name:=mapper", "__ns:=/robot1/arm/sub/"]


def test_remaps_are_scoped_and_node_remaps_added(tmp_path: Path) -> None:
    config = launch(
        tmp_path,
        """
        <remap from="scan" to="base_scan" />
        <group ns="g">
          <remap from="odom" to="wheel_odom" />
          <node name="a" pkg="p" type="a.py" args="--fast 'two words'">
            <remap from="vis" to="/vis/map" />
          </node>
        </group>
        <node name="b" pkg="p" type="b.py" />
        """,
    )
    a, b = config.nodes
    assert a.remaps == [("scan", "base_scan"), ("odom", "wheel_odom"), ("vis", "/vis/map")]
    assert a.args == ["--fast", "two words"]
    assert a.argv()[:5] == [
        "--fast",
        "two words",
        "scan:=base_scan",
        "odom:=wheel_odom",
        "vis:=/vis/map",
    ]
    assert b.remaps == [("scan", "base_scan")]
    assert b.output == "log"


def test_if_and_unless_select_tags(tmp_path: Path) -> None:
    body = """
        <arg name="use_b" default="false" />
        <node name="a" pkg="p" type="a.py" unless="$(arg use_b)" />
        <node name="b" pkg="p" type="b.py" if="$(arg use_b)" />
        <param name="p" value="1" if="1" />
        <param name="q" value="1" if="0" />
    """
    assert [n.name for n in launch(tmp_path, body).nodes] == ["/a"]
    config = launch(tmp_path, body, use_b="true")
    assert [n.name for n in config.nodes] == ["/b"]
    assert config.params == {"/p": 1}


# -- substitutions and includes --------------------------------------------------------------------


def test_find_dirname_env_and_optenv(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OCCUGRID_TEST_VAR", "from env")
    monkeypatch.delenv("OCCUGRID_UNSET_VAR", raising=False)
    path = write(
        tmp_path,
        """<launch>
        <param name="pkg" value="$(find mapping)/launch" />
        <param name="here" value="$(dirname)" />
        <param name="env" value="$(env OCCUGRID_TEST_VAR)" />
        <param name="opt" value="$(optenv OCCUGRID_UNSET_VAR fallback value)" />
        </launch>""",
    )
    config = load_launch(path, packages={"mapping": "/opt/pkgs/mapping"})
    assert config.params == {
        "/pkg": "/opt/pkgs/mapping/launch",
        "/here": str(tmp_path.resolve()),
        "/env": "from env",
        "/opt": "fallback value",
    }


def test_find_locates_the_package_above_the_launch_file(tmp_path: Path) -> None:
    launch_dir = tmp_path / "mapping" / "launch"
    launch_dir.mkdir(parents=True)
    path = write(launch_dir, '<launch><param name="p" value="$(find mapping)" /></launch>')
    assert load_launch(path).params == {"/p": str(tmp_path / "mapping")}
    with pytest.raises(LaunchError, match=r"\$\(find other\): package 'other' not found"):
        write(launch_dir, '<launch><param name="p" value="$(find other)" /></launch>')
        load_launch(path)


def test_include_passes_args_and_namespace(tmp_path: Path) -> None:
    pkg = tmp_path / "mapping" / "launch"
    pkg.mkdir(parents=True)
    write(
        pkg,
        """<launch>
        <arg name="x_num" />
        <arg name="fixed_frame" default="odom" />
        <node name="mapper" pkg="mapping" type="mapping_node.py">
          <param name="x/num" value="$(arg x_num)" />
          <param name="frames/fixed" value="$(arg fixed_frame)" />
        </node>
        </launch>""",
        name="mapper.launch",
    )
    top = write(
        tmp_path,
        """<launch>
        <arg name="n" default="30" />
        <include file="$(find mapping)/launch/mapper.launch" ns="robot">
          <arg name="x_num" value="$(arg n)" />
        </include>
        </launch>""",
    )
    config = load_launch(top, {"n": "60"}, packages={"mapping": tmp_path / "mapping"})
    assert config.params == {"/robot/mapper/x/num": 60, "/robot/mapper/frames/fixed": "odom"}
    assert [n.name for n in config.nodes] == ["/robot/mapper"]
    assert config.args == {"n": "60"}
    assert config.files == [str(top), str(tmp_path / "mapping" / "launch" / "mapper.launch")]


def test_include_with_an_undeclared_arg_is_an_error(tmp_path: Path) -> None:
    write(tmp_path, '<launch><arg name="a" default="1" /></launch>', name="inner.launch")
    with pytest.raises(LaunchError, match=r"test.launch:2: unused args \[b\] for include of"):
        launch(tmp_path, '<include file="inner.launch">\n<arg name="b" value="2" /></include>')


def test_include_of_itself_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match="includes itself"):
        launch(tmp_path, '<include file="test.launch" />')


# -- errors ----------------------------------------------------------------------------------------


def test_malformed_xml_names_file_and_line(tmp_path: Path) -> None:
    path = write(tmp_path, '<launch>\n  <arg name="a" default="1">\n</launch>\n')
    with pytest.raises(LaunchError) as err:
        load_launch(path)
    assert str(err.value) == f"{path}:3: malformed XML: mismatched tag (column 3)"


def test_root_must_be_launch(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match=r":1: the root tag must be <launch>, not <node>"):
        load_launch(write(tmp_path, '<node name="a" pkg="p" type="t" />'))


def test_missing_file_is_a_launch_error(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match="cannot read the launch file"):
        load_launch(tmp_path / "absent.launch")


def test_required_arg_without_a_value(tmp_path: Path) -> None:
    body = '<arg name="x_num" />\n<param name="n" value="$(arg x_num)" />'
    with pytest.raises(LaunchError) as err:
        launch(tmp_path, body)
    assert str(err.value) == (
        f"{tmp_path / 'test.launch'}:3: required arg 'x_num' has no value: pass x_num:=VALUE"
    )
    assert launch(tmp_path, body, x_num="3").params == {"/n": 3}


def test_undefined_arg_and_unknown_substitution(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match=r"test.launch:2: arg 'nope' is not defined"):
        launch(tmp_path, '<param name="n" value="$(arg nope)" />')
    with pytest.raises(LaunchError, match=r"test.launch:2: unknown substitution \$\(magic x\)"):
        launch(tmp_path, '<param name="n" value="$(magic x)" />')
    with pytest.raises(LaunchError, match=r"\$\(eval \.\.\.\) is not supported by occugrid"):
        launch(tmp_path, '<param name="n" value="$(eval 1 + 2)" />')


def test_arg_rules(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match="arg 'a' has already been declared"):
        launch(tmp_path, '<arg name="a" default="1" />\n<arg name="a" default="2" />')
    with pytest.raises(LaunchError, match="one and only one of value/default"):
        launch(tmp_path, '<arg name="a" default="1" value="2" />')
    with pytest.raises(LaunchError, match="cannot override arg 'a', which has already been set"):
        launch(tmp_path, '<arg name="a" value="1" />', a="2")


def test_node_rules(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match=r"multiple nodes named \[/a\]"):
        launch(tmp_path, '<node name="a" pkg="p" type="t" />\n<node name="a" pkg="p" type="t" />')
    with pytest.raises(LaunchError, match="must be a base name"):
        launch(tmp_path, '<node name="ns/a" pkg="p" type="t" />')
    with pytest.raises(LaunchError, match="<node> tag is missing required attribute 'type'"):
        launch(tmp_path, '<node name="a" pkg="p" />')


def test_if_unless_rules(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match="cannot set both 'if' and 'unless'"):
        launch(tmp_path, '<param name="p" value="1" if="true" unless="false" />')
    with pytest.raises(LaunchError, match="invalid boolean value for 'if': 'maybe'"):
        launch(tmp_path, '<param name="p" value="1" if="maybe" />')


def test_unknown_tags_and_attributes_are_warnings(tmp_path: Path) -> None:
    config = launch(tmp_path, '<param name="p" value="1" colour="red" />\n<machine name="m" />')
    path = tmp_path / "test.launch"
    assert config.warnings == [
        f"{path}:2: unknown <param> attribute 'colour'",
        f"{path}:3: <machine> ignored: everything runs here",
    ]
    assert config.params == {"/p": 1}
