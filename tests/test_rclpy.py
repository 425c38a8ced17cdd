"""rclpy on the in-process ROS 2 graph, rule by rule as Humble has it (facts
berkeley-lab6-ros2.md §2): init and --ros-args, parameters and their exceptions, QoS, the rcutils
logger, Time and Duration, spin and timers on bag time."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from ros2_site import ros2_modules

from occugrid.ros import graph_ros2

SEC = 1_000_000_000


@pytest.fixture(scope="module")
def ros2() -> Iterator[SimpleNamespace]:
    with ros2_modules() as modules:
        yield modules


@pytest.fixture
def graph() -> graph_ros2.Ros2Graph:
    return graph_ros2.reset()


def mapper(ros2: SimpleNamespace, *ros_args: str, **kwargs: Any) -> Any:
    """A node named as demo.launch.xml names it, the command line carrying `ros_args`."""
    ros2.rclpy.init(args=["mapping_node", "--ros-args", "-r", "__node:=mapper", *ros_args])
    return ros2.rclpy_node.Node("occupancy_grid_2d", **kwargs)


# -- init, names ---------------------------------------------------------------------------------


def test_node_takes_the_name_the_launch_remaps_it_to(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2)
    assert node.get_name() == "mapper"
    assert node.get_fully_qualified_name() == "/mapper"
    assert node.get_logger().name == "mapper"


def test_node_before_init_raises_not_initialized(ros2: SimpleNamespace, graph: Any) -> None:
    with pytest.raises(ros2.rclpy_exceptions.NotInitializedException) as caught:
        ros2.rclpy_node.Node("occupancy_grid_2d")
    assert str(caught.value) == "rclpy.init() has not been called. msg:cannot create node"


def test_second_init_raises(ros2: SimpleNamespace, graph: Any) -> None:
    ros2.rclpy.init(args=[])
    with pytest.raises(RuntimeError, match=r"^Context.init\(\) must only be called once$"):
        ros2.rclpy.init(args=[])


def test_shutdown_before_init_raises_but_try_shutdown_does_not(
    ros2: SimpleNamespace, graph: Any
) -> None:
    with pytest.raises(RuntimeError, match="must be initialized before it can be shutdown"):
        ros2.rclpy.shutdown()
    ros2.rclpy.try_shutdown()
    assert ros2.rclpy.ok() is False


def test_node_name_with_a_dash_is_invalid(ros2: SimpleNamespace, graph: Any) -> None:
    ros2.rclpy.init(args=[])
    with pytest.raises(ros2.rclpy_exceptions.InvalidNodeNameException) as caught:
        ros2.rclpy_node.Node("occupancy-grid")
    assert str(caught.value).splitlines()[0] == (
        "Invalid node name: node name must not contain characters other than alphanumerics or '_':"
    )


def test_unknown_ros_argument_is_refused(ros2: SimpleNamespace, graph: Any) -> None:
    with pytest.raises(graph_ros2.UnknownROSArgsError, match=r"\['--bogus'\]"):
        ros2.rclpy.init(args=["x", "--ros-args", "--bogus"])


def test_remove_ros_args_keeps_the_programs_own_arguments(ros2: SimpleNamespace) -> None:
    argv = ["mapping_node", "--verbose", "--ros-args", "-r", "__node:=mapper", "--", "extra"]
    assert ros2.rclpy.utilities.remove_ros_args(argv) == ["mapping_node", "--verbose", "extra"]


def test_create_node_is_a_node_and_topics_resolve_in_its_namespace(
    ros2: SimpleNamespace, graph: Any
) -> None:
    ros2.rclpy.init(args=["x", "--ros-args", "-r", "__ns:=/robot", "-r", "scan:=scan_filtered"])
    node = ros2.rclpy.create_node("tf_waiter")
    assert isinstance(node, ros2.rclpy_node.Node)
    assert node.get_fully_qualified_name() == "/robot/tf_waiter"
    assert node.resolve_topic_name("scan") == "/robot/scan_filtered"
    assert node.resolve_topic_name("~/debug") == "/robot/tf_waiter/debug"
    assert node.resolve_topic_name("/tf") == "/tf"


# -- parameters ----------------------------------------------------------------------------------


def test_declare_parameter_takes_the_launch_override(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2, "-p", "x/num:=50", "-p", "frames/fixed:=odom")
    param = node.declare_parameter("x/num", 25)
    assert (param.name, param.value, param.type_.name) == ("x/num", 50, "INTEGER")
    assert node.declare_parameter("frames/fixed", "map").value == "odom"
    assert node.declare_parameter("x/min", -10.0).value == -10.0
    assert node.get_parameter("x/num").value == 50


def test_int_override_of_a_float_parameter_raises_invalid_type(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2, "-p", "x/min:=-10")
    with pytest.raises(ros2.rclpy_exceptions.InvalidParameterTypeException) as caught:
        node.declare_parameter("x/min", -10.0)
    assert str(caught.value) == (
        "Trying to set parameter 'x/min' to '-10' of type 'INTEGER', expecting type 'DOUBLE': x/min"
    )
    assert not node.has_parameter("x/min")


def test_float_or_text_override_of_an_int_parameter_raises_invalid_type(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2, "-p", "x/num:=25.0", "-p", "y/num:=abc")
    errors = ros2.rclpy_exceptions.InvalidParameterTypeException
    with pytest.raises(
        errors, match=r"^Trying to set parameter 'x/num' to '25.0' of type 'DOUBLE'"
    ):
        node.declare_parameter("x/num", 25)
    with pytest.raises(errors, match=r"to 'abc' of type 'STRING', expecting type 'INTEGER'"):
        node.declare_parameter("y/num", 25)


def test_undeclared_parameter_read_raises_not_declared(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2, "-p", "x/num:=25")
    with pytest.raises(ros2.rclpy_exceptions.ParameterNotDeclaredException) as caught:
        node.get_parameter("x/num")
    assert str(caught.value) == "Invalid access to undeclared parameter(s): x/num"


def test_second_declaration_raises_already_declared(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2)
    node.declare_parameter("x/num", 25)
    with pytest.raises(ros2.rclpy_exceptions.ParameterAlreadyDeclaredException) as caught:
        node.declare_parameter("x/num", 30)
    assert str(caught.value) == "Parameter(s) already declared: ['x/num']"


def test_overrides_for_names_never_declared_are_ignored(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2, "-p", "x/num:=25")
    assert node.declare_parameter("x_num", 100).value == 100
    assert node.has_parameter("x/num") is False
    assert sorted(node._parameters) == ["use_sim_time", "x_num"]


def test_use_sim_time_is_declared_on_every_node(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2)
    assert node.get_parameter("use_sim_time").value is False
    with pytest.raises(ros2.rclpy_exceptions.ParameterAlreadyDeclaredException):
        node.declare_parameter("use_sim_time", True)


def test_declare_parameters_joins_the_namespace_with_a_dot(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2, "-p", "x.num:=7")
    params = node.declare_parameters("x", [("num", 25), ("min", -10.0)])
    assert [(p.name, p.value) for p in params] == [("x.num", 7), ("x.min", -10.0)]
    assert {k: p.value for k, p in node.get_parameters_by_prefix("x").items()} == {
        "num": 7,
        "min": -10.0,
    }


def test_get_parameter_or_returns_the_alternative_as_given(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2)
    assert node.get_parameter_or("x/num", 5) == 5
    missing = node.get_parameter_or("x/num")
    assert (missing.name, missing.type_.name, missing.value) == ("x/num", "NOT_SET", None)
    node.declare_parameter("x/num", 25)
    assert node.get_parameter_or("x/num", 5).value == 25
    assert [p.value for p in node.get_parameters(["x/num", "use_sim_time"])] == [25, False]


def test_statically_typed_parameter_without_value_is_uninitialized(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2)
    integer = ros2.rclpy_parameter.Parameter.Type.INTEGER
    node.declare_parameter("x/num", integer)
    with pytest.raises(ros2.rclpy_exceptions.ParameterUninitializedException) as caught:
        node.get_parameter("x/num")
    assert str(caught.value) == "The parameter 'x/num' is not initialized: x/num"


def test_declaring_only_a_name_warns_and_types_dynamically(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2, "-p", "x/num:=25.5")
    with pytest.warns(UserWarning, match="declaring a parameter only providing its name"):
        param = node.declare_parameter("x/num")
    assert param.value == 25.5


def test_undeclared_parameters_allowed_read_as_not_set(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2, allow_undeclared_parameters=True)
    assert node.get_parameter("x/num").type_.name == "NOT_SET"


def test_parameter_type_is_inferred_bool_before_int(ros2: SimpleNamespace) -> None:
    kind = ros2.rclpy_parameter.Parameter.Type.from_parameter_value
    assert [kind(v).name for v in (True, 1, 1.0, np.float64(2.0), "a", [1, 2], [1.0], None)] == [
        "BOOL", "INTEGER", "DOUBLE", "DOUBLE", "STRING", "INTEGER_ARRAY", "DOUBLE_ARRAY",
        "NOT_SET",
    ]  # fmt: skip
    with pytest.raises(TypeError, match="not one of the allowed types"):
        kind(np.int64(3))


def test_params_file_entries_for_the_node_and_later_p_win(
    ros2: SimpleNamespace, graph: Any, tmp_path: Path
) -> None:
    params = tmp_path / "params.yaml"
    params.write_text(
        "/**:\n  ros__parameters:\n    x: {num: 30, min: -5.0}\n"
        "mapper:\n  ros__parameters:\n    frames: {fixed: map}\n"
        "other_node:\n  ros__parameters:\n    y: {num: 99}\n"
    )
    node = mapper(ros2, "--params-file", str(params), "-p", "x.num:=40")
    assert node.declare_parameter("x.num", 25).value == 40
    assert node.declare_parameter("x.min", -10.0).value == -5.0
    assert node.declare_parameter("frames.fixed", "odom").value == "map"
    assert node.declare_parameter("y.num", 25).value == 25


def test_params_file_without_ros__parameters_is_refused(
    ros2: SimpleNamespace, graph: Any, tmp_path: Path
) -> None:
    params = tmp_path / "params.yaml"
    params.write_text("mapper:\n  x_num: 25\n")
    with pytest.raises(graph_ros2.RCLError) as caught:
        ros2.rclpy.init(args=["x", "--ros-args", "--params-file", str(params)])
    assert str(caught.value) == (
        f"Failed to parse parameters file {params}: 'mapper/x_num' holds a value outside "
        "ros__parameters, so this is not a ROS 2 parameters file (expected node_name: (or /**:), "
        "then ros__parameters:, then the parameters)"
    )


def test_params_file_own_name_beats_a_later_wildcard_and_other_wildcards_are_not_matched(
    ros2: SimpleNamespace, graph: Any, tmp_path: Path
) -> None:
    own = tmp_path / "own.yaml"
    own.write_text("mapper:\n  ros__parameters:\n    x: {num: 50}\n")
    later = tmp_path / "later.yaml"
    later.write_text(
        "/**:\n  ros__parameters:\n    x: {num: 30, min: -5.0}\n"
        "/*:\n  ros__parameters:\n    y: {num: 99}\n"
    )
    node = mapper(ros2, "--params-file", str(own), "--params-file", str(later))
    assert node.declare_parameter("x.num", 25).value == 50
    assert node.declare_parameter("x.min", -10.0).value == -5.0
    assert node.declare_parameter("y.num", 25).value == 25


# -- QoS and topics ------------------------------------------------------------------------------


def test_qos_profile_needs_history_or_depth(ros2: SimpleNamespace) -> None:
    qos = ros2.rclpy_qos
    with pytest.raises(ros2.rclpy_exceptions.InvalidQoSProfileException) as caught:
        qos.QoSProfile(reliability=qos.ReliabilityPolicy.BEST_EFFORT)
    assert caught.value.args == (
        "Invalid QoSProfile",
        "History and/or depth settings are required.",
    )
    with pytest.raises(ros2.rclpy_exceptions.InvalidQoSProfileException, match="without a depth"):
        qos.QoSProfile(history=qos.HistoryPolicy.KEEP_LAST)
    with pytest.raises(AssertionError, match="Invalid arguments passed to constructor"):
        qos.QoSProfile(depht=10)


def test_qos_profile_defaults_and_presets(ros2: SimpleNamespace) -> None:
    qos = ros2.rclpy_qos
    lab = qos.QoSProfile(depth=10, reliability=qos.ReliabilityPolicy.BEST_EFFORT)
    assert (lab.history, lab.depth, lab.reliability, lab.durability) == (1, 10, 2, 2)
    sensor = qos.qos_profile_sensor_data
    assert (sensor.history.name, sensor.depth, sensor.reliability.name, sensor.durability.name) == (
        "KEEP_LAST", 5, "BEST_EFFORT", "VOLATILE",
    )  # fmt: skip
    assert qos.QoSPresetProfiles.SENSOR_DATA.value == sensor
    assert qos.QoSReliabilityPolicy is qos.ReliabilityPolicy
    assert qos.QoSDurabilityPolicy.TRANSIENT_LOCAL == 1


def test_subscription_depth_is_validated_as_rclpy_does(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2)
    scan = ros2.sensor_msgs_msg.LaserScan
    with pytest.raises(ValueError, match=r"^history depth must be greater than or equal to zero$"):
        node.create_subscription(scan, "/scan", print, -1)
    with pytest.raises(TypeError) as caught:
        node.create_publisher(scan, "/scan", "10")
    assert str(caught.value) == "Expected QoSProfile or int, but received <class 'str'>"
    with pytest.raises(ros2.rclpy_exceptions.NoTypeSupportImportedException):
        node.create_subscription(dict, "/scan", print, 10)


def test_publish_of_another_type_raises(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2)
    pub = node.create_publisher(ros2.visualization_msgs_msg.Marker, "/vis/map", 10)
    with pytest.raises(TypeError, match=r"^Expected <class 'visualization_msgs\.msg\.Marker'>"):
        pub.publish(ros2.geometry_msgs_msg.Point())


# -- logging -------------------------------------------------------------------------------------


def texts(graph: graph_ros2.Ros2Graph) -> list[str]:
    return [f"{r.level} {r.node}: {r.text}" for r in graph.log]


def test_logger_prints_rcutils_format_at_info_by_default(
    ros2: SimpleNamespace, graph: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    logger = mapper(ros2).get_logger()
    graph.set_time(12 * SEC + 5)
    assert logger.debug("not shown") is False
    assert logger.info("hello") is True
    assert logger.warn("careful") is True
    assert capsys.readouterr().err.splitlines() == [
        "[INFO] [12.000000005] [mapper]: hello",
        "[WARN] [12.000000005] [mapper]: careful",
    ]
    assert texts(graph) == ["INFO mapper: hello", "WARN mapper: careful"]


def test_log_level_argument_sets_the_default_or_one_logger(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2, "--log-level", "mapper:=debug")
    other = ros2.rclpy_logging.get_logger("other")
    node.get_logger().debug("mine")
    other.debug("theirs")
    other.info("theirs too")
    assert texts(graph) == ["DEBUG mapper: mine", "INFO other: theirs too"]
    assert node.get_logger().get_effective_level().name == "DEBUG"


def test_once_skip_first_and_throttle_filter_per_call_site(
    ros2: SimpleNamespace, graph: Any
) -> None:
    logger = mapper(ros2).get_logger()
    for step in range(6):
        graph.set_time(step * 4 * SEC // 10)  # 0.0, 0.4, ..., 2.0 s of bag time
        logger.info("once", once=True)
        logger.info("skip", skip_first=True)
        logger.info(f"throttled at {step * 0.4:.1f}", throttle_duration_sec=1.0)
    assert texts(graph).count("INFO mapper: once") == 1
    assert texts(graph).count("INFO mapper: skip") == 5
    assert [t for t in texts(graph) if "throttled" in t] == [
        "INFO mapper: throttled at 0.0",
        "INFO mapper: throttled at 1.2",
    ]


def test_a_call_site_cannot_change_its_severity(ros2: SimpleNamespace, graph: Any) -> None:
    logger = mapper(ros2).get_logger()

    def log_at(severity: int) -> bool:
        return logger.log("same line", severity)

    log_at(20)
    with pytest.raises(ValueError, match=r"^Logger severity cannot be changed between calls\.$"):
        log_at(30)


def test_unknown_logging_option_is_a_type_error(ros2: SimpleNamespace, graph: Any) -> None:
    with pytest.raises(TypeError, match='parameter "throttle" is not one of the recognized'):
        mapper(ros2).get_logger().info("x", throttle=1.0)


# -- time ----------------------------------------------------------------------------------------


def test_time_and_duration_are_keyword_only_and_checked(ros2: SimpleNamespace) -> None:
    time, duration = ros2.rclpy_time.Time, ros2.rclpy_duration.Duration
    with pytest.raises(TypeError):
        time(1)
    with pytest.raises(ValueError, match=r"^Seconds value must not be negative$"):
        time(seconds=-1)
    with pytest.raises(OverflowError):
        time(nanoseconds=2**63)
    with pytest.raises(TypeError):
        duration(seconds=1) == 1  # noqa: B015  # the comparison is what raises
    stamp = time(seconds=3, nanoseconds=5).to_msg()
    assert (type(stamp).__name__, stamp.sec, stamp.nanosec) == ("Time", 3, 5)
    back = time.from_msg(stamp)
    assert (back.nanoseconds, back.clock_type.name) == (3 * SEC + 5, "ROS_TIME")
    with pytest.raises(TypeError, match="different clock types"):
        back < time(seconds=4)  # noqa: B015
    assert (back + duration(seconds=1)).nanoseconds == 4 * SEC + 5


def test_node_clock_reads_bag_time(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2)
    graph.set_time(1_700_000_000 * SEC + 42)
    now = node.get_clock().now()
    assert (now.nanoseconds, now.clock_type.name) == (1_700_000_000 * SEC + 42, "ROS_TIME")
    assert (now.to_msg().sec, now.to_msg().nanosec) == (1_700_000_000, 42)
    assert ros2.rclpy.time is ros2.rclpy_time  # reachable after a bare `import rclpy`


# -- spin ----------------------------------------------------------------------------------------


def strings(ros2: SimpleNamespace, *stamps: float) -> list[tuple[str, int, Any]]:
    from occugrid import msgs_ros2  # noqa: PLC0415

    string = msgs_ros2.msg_class("std_msgs/msg/String")
    return [("/chatter", int(s * SEC), string(data=f"at {s}")) for s in stamps]


def test_spin_delivers_the_bag_then_ok_is_false_and_shutdown_works_once(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2)
    got: list[str] = []
    node.create_subscription(ros2.std_msgs_msg.String, "/chatter", lambda m: got.append(m.data), 10)
    graph.replay(strings(ros2, 1.0, 2.0, 3.0))
    ros2.rclpy.spin(node)
    assert got == ["at 1.0", "at 2.0", "at 3.0"]
    assert ros2.rclpy.ok() is False
    ros2.rclpy.shutdown()
    with pytest.raises(RuntimeError):
        ros2.rclpy.shutdown()


def test_spin_once_delivers_within_the_timeout_else_moves_the_clock(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2)
    got: list[str] = []
    node.create_subscription(ros2.std_msgs_msg.String, "/chatter", lambda m: got.append(m.data), 10)
    graph.replay(strings(ros2, 1.0, 1.05, 2.0))
    ros2.rclpy.spin_once(node)  # no timeout: the next message whenever it is
    ros2.rclpy.spin_once(node, timeout_sec=0.1)
    ros2.rclpy.spin_once(node, timeout_sec=0.1)
    assert got == ["at 1.0", "at 1.05"]
    assert graph.now == int(1.15 * SEC)
    while ros2.rclpy.ok():
        ros2.rclpy.spin_once(node, timeout_sec=0.1)
    assert got == ["at 1.0", "at 1.05", "at 2.0"]


def test_callback_exception_ends_spin_with_that_exception(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2)
    got: list[str] = []

    def callback(msg: Any) -> None:
        got.append(msg.data)
        if len(got) == 2:
            1 / 0  # noqa: B018  # the student's bug

    node.create_subscription(ros2.std_msgs_msg.String, "/chatter", callback, 10)
    graph.replay(strings(ros2, 1.0, 2.0, 3.0))
    with pytest.raises(ZeroDivisionError):
        ros2.rclpy.spin(node)
    assert got == ["at 1.0", "at 2.0"]


def test_timer_fires_on_bag_time(ros2: SimpleNamespace, graph: Any) -> None:
    node = mapper(ros2)
    fired: list[int] = []
    node.create_timer(0.5, lambda: fired.append(node.get_clock().now().nanoseconds))
    graph.replay(strings(ros2, 1.0, 2.2))
    ros2.rclpy.spin(node)
    assert fired == [int(t * SEC) for t in (1.0, 1.5, 2.0)]


def test_ok_loop_that_never_spins_ends_with_the_bag_and_receives_nothing(
    ros2: SimpleNamespace, graph: Any
) -> None:
    node = mapper(ros2)
    got: list[str] = []
    node.create_subscription(ros2.std_msgs_msg.String, "/chatter", lambda m: got.append(m.data), 10)
    graph.replay(strings(ros2, 1.0, 2.0, 3.0))
    loops = 0
    while ros2.rclpy.ok():
        loops += 1
    assert (loops, got, graph.now) == (4, [], 3 * SEC)
