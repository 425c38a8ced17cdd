"""The rospy surface on the in-process master: params, topics, replay, clock, logs, shutdown;
and an original-style lab node run unmodified in its own process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from occugrid.bags import BagMessage
from occugrid.ros import SITE_DIR, node

if SITE_DIR not in sys.path:
    sys.path.insert(0, SITE_DIR)

import rospy  # from SITE_DIR, as student code gets it
from std_msgs.msg import ColorRGBA, String

FIXTURES = Path(__file__).parent / "fixtures" / "berkeley"
SEC = 1_000_000_000


@pytest.fixture
def master() -> node.Master:
    return node.reset()


def _mapper(master: node.Master) -> node.Master:
    master.params.update({"/mapper/x/num": 25, "/mapper/x/min": -10.0, "/rate": 5})
    master.configure_node("mapper")
    rospy.init_node("mapping_node")
    return master


# -- node and parameters ---------------------------------------------------------------------------


def test_launch_name_overrides_the_init_node_name(master: node.Master) -> None:
    _mapper(master)
    assert rospy.get_name() == "/mapper"
    assert rospy.get_namespace() == "/"
    assert rospy.resolve_name("~x") == "/mapper/x"


def test_init_node_name_is_used_without_a_launch_name(master: node.Master) -> None:
    rospy.init_node("mapping_node", argv=[])
    assert rospy.get_name() == "/mapping_node"


def test_second_init_node_with_other_arguments_fails(master: node.Master) -> None:
    rospy.init_node("a", argv=[])
    rospy.init_node("a", argv=[])
    with pytest.raises(rospy.ROSException, match="already been called"):
        rospy.init_node("b", argv=[])


def test_private_params_are_read_through_the_node_name(master: node.Master) -> None:
    _mapper(master)
    assert rospy.has_param("~x/num")
    assert rospy.get_param("~x/num") == 25
    assert rospy.get_param("~x") == {"num": 25, "min": -10.0}
    assert rospy.get_param("/mapper/x/min") == -10.0


def test_missing_param_raises_key_error_unless_a_default_is_given(master: node.Master) -> None:
    _mapper(master)
    assert not rospy.has_param("~y/num")
    with pytest.raises(KeyError):
        rospy.get_param("~y/num")
    assert rospy.get_param("~y/num", 7) == 7
    assert rospy.get_param("~y/num", None) is None


def test_set_delete_and_search_param(master: node.Master) -> None:
    _mapper(master)
    rospy.set_param("~update/free", 0.3)
    assert master.params.get("/mapper/update/free") == 0.3
    assert rospy.search_param("rate") == "/rate"
    assert rospy.search_param("x/num") == "/mapper/x/num"
    rospy.delete_param("~update")
    assert not rospy.has_param("~update/free")
    with pytest.raises(KeyError):
        rospy.delete_param("~update")


# -- topics ----------------------------------------------------------------------------------------


def test_subscriber_gets_delivered_messages_with_callback_args(master: node.Master) -> None:
    _mapper(master)
    got: list[tuple[str, str, int]] = []
    rospy.Subscriber("chatter", String, lambda m, a: got.append((m.data, a, master.now)), "A")
    rospy.Subscriber("/chatter", String, lambda m: got.append((m.data, "-", master.now)))
    assert master.deliver("/chatter", String("hi"), 3 * SEC) == 2
    assert got == [("hi", "A", 3 * SEC), ("hi", "-", 3 * SEC)]


def test_remapped_subscriber_listens_on_the_target_topic(master: node.Master) -> None:
    master.configure_node("mapper", remaps={"/scan": "/base_scan"})
    rospy.init_node("mapping_node")
    got: list[str] = []
    sub = rospy.Subscriber("/scan", String, lambda m: got.append(m.data))
    assert sub.resolved_name == "/base_scan"
    master.deliver("/scan", String("wrong topic"), SEC)
    master.deliver("/base_scan", String("right"), SEC)
    assert got == ["right"]


def test_unregistered_subscriber_gets_nothing(master: node.Master) -> None:
    _mapper(master)
    got: list[str] = []
    sub = rospy.Subscriber("/a", String, lambda m: got.append(m.data))
    sub.unregister()
    master.deliver("/a", String("x"), SEC)
    assert got == []


def test_subscriber_of_another_type_is_not_called_and_an_error_is_logged(
    master: node.Master,
) -> None:
    _mapper(master)
    got: list[object] = []
    rospy.Subscriber("/a", ColorRGBA, got.append)
    master.deliver("/a", String("x"), SEC)
    master.deliver("/a", String("y"), SEC)
    assert got == []
    errors = [r.text for r in master.log if r.level == "ERROR"]
    assert errors == [
        "subscriber of /a wants type [std_msgs/ColorRGBA] but the topic carries "
        "[std_msgs/String]: its messages are not delivered"
    ]


def test_publisher_records_copies_at_replay_time(master: node.Master) -> None:
    _mapper(master)
    pub = rospy.Publisher("vis/map", String, queue_size=10)
    master.set_time(2 * SEC)
    msg = String("first")
    pub.publish(msg)
    msg.data = "changed after publish"
    master.set_time(3 * SEC)
    pub.publish(data="by field")
    pub.publish("positional")
    assert [(p.topic, p.stamp, p.msg.data) for p in master.published] == [
        ("/vis/map", 2 * SEC, "first"),
        ("/vis/map", 3 * SEC, "by field"),
        ("/vis/map", 3 * SEC, "positional"),
    ]
    assert pub.get_num_connections() == 1


def test_publish_of_the_wrong_type_or_before_init_fails(master: node.Master) -> None:
    pub = rospy.Publisher("/a", String, queue_size=1)
    with pytest.raises(rospy.ROSException, match="init_node"):
        pub.publish(String("x"))
    rospy.init_node("n", argv=[])
    with pytest.raises(TypeError, match=r"expected \[std_msgs/String\] but got"):
        pub.publish(ColorRGBA())


def test_publisher_without_queue_size_warns_like_rospy(master: node.Master) -> None:
    rospy.init_node("n", argv=[])
    rospy.Publisher("/a", String)
    [warning] = [r.text for r in master.log if r.level == "WARN"]
    assert "explicit keyword argument 'queue_size'" in warning
    assert warning.startswith(__file__)


def test_in_process_publication_reaches_a_subscriber_after_the_callback(
    master: node.Master,
) -> None:
    _mapper(master)
    order: list[str] = []
    pub = rospy.Publisher("/echo", String, queue_size=1)

    def on_input(msg: String) -> None:
        pub.publish(String(msg.data + "!"))
        order.append("input done")

    rospy.Subscriber("/input", String, on_input)
    rospy.Subscriber("/echo", String, lambda m: order.append(m.data))
    master.deliver("/input", String("x"), SEC)
    assert order == ["input done", "x!"]


def test_latched_bag_topic_reaches_a_late_subscriber(master: node.Master) -> None:
    _mapper(master)
    master.replay(
        [("/tf_static", SEC, String("static")), ("/scan", 2 * SEC, String("scan"))],
        latched=["/tf_static"],
    )
    got: list[str] = []

    def on_scan(msg: String) -> None:
        got.append(msg.data)
        rospy.Subscriber("/tf_static", String, lambda m: got.append(m.data))

    rospy.Subscriber("/scan", String, on_scan)
    rospy.spin()
    assert got == ["scan", "static"]


def test_replay_reads_bag_messages_and_latches_tf_static_by_default(master: node.Master) -> None:
    _mapper(master)
    master.replay(
        [
            BagMessage("/tf_static", SEC, "std_msgs/msg/String", String("static")),
            BagMessage("/scan", 2 * SEC, "std_msgs/msg/String", String("scan")),
        ]
    )
    got: list[tuple[str, int]] = []
    rospy.Subscriber("/scan", String, lambda m: got.append((m.data, master.now)))
    rospy.sleep(0.5)
    rospy.Subscriber("/tf_static", String, lambda m: got.append((m.data, master.now)))
    rospy.spin()
    assert got == [("static", SEC + SEC // 2), ("scan", 2 * SEC)]


def test_callback_exception_is_logged_and_replay_goes_on(master: node.Master) -> None:
    _mapper(master)
    seen: list[str] = []

    def broken(msg: String) -> None:
        seen.append(msg.data)
        raise IndexError("index 25 is out of bounds")

    rospy.Subscriber("/a", String, broken)
    master.replay([("/a", SEC, String("1")), ("/a", 2 * SEC, String("2"))])
    rospy.spin()
    assert seen == ["1", "2"]
    assert len(master.callback_errors) == 2
    assert master.callback_errors[0].startswith("bad callback: <function")
    assert "IndexError: index 25 is out of bounds" in master.callback_errors[0]


# -- replay, clock, shutdown -----------------------------------------------------------------------


def test_spin_replays_the_bag_then_shuts_down(master: node.Master) -> None:
    _mapper(master)
    stamps: list[int] = []
    rospy.Subscriber("/a", String, lambda m: stamps.append(rospy.Time.now().to_nsec()))
    hooks: list[str] = []
    rospy.on_shutdown(lambda: hooks.append("down"))
    master.replay([("/a", SEC + k, String(str(k))) for k in range(3)])
    assert not rospy.is_shutdown()
    rospy.spin()
    assert stamps == [SEC, SEC + 1, SEC + 2]
    assert rospy.is_shutdown()
    assert hooks == ["down"]
    master.shutdown("again")
    assert hooks == ["down"]


def test_signal_shutdown_in_a_callback_ends_the_replay(master: node.Master) -> None:
    _mapper(master)
    pub = rospy.Publisher("/out", String, queue_size=1)
    got: list[str] = []

    def on_msg(msg: String) -> None:
        got.append(msg.data)
        if msg.data == "stop":
            rospy.signal_shutdown("asked to")

    rospy.Subscriber("/a", String, on_msg)
    rospy.on_shutdown(lambda: pub.publish(String("last words")))
    master.replay([("/a", SEC * (k + 1), String(d)) for k, d in enumerate(["go", "stop", "x"])])
    rospy.spin()
    pub.publish(String("after shutdown"))
    assert got == ["go", "stop"]
    assert master.shutdown_reason == "asked to"
    assert [p.msg.data for p in master.published] == ["last words"]


def test_spin_before_init_node_fails(master: node.Master) -> None:
    with pytest.raises(rospy.ROSInitException, match="init_node"):
        rospy.spin()


def test_time_follows_the_replay_clock(master: node.Master) -> None:
    _mapper(master)
    assert rospy.Time.now() == rospy.Time(0)
    assert rospy.Time().is_zero()
    master.set_time(rospy.Time(12, 500_000_000))
    assert rospy.Time.now() == rospy.Time(12, 500_000_000)
    assert rospy.get_rostime().to_nsec() == 12_500_000_000
    assert rospy.get_time() == 12.5
    assert (rospy.Time.now() + rospy.Duration(1)).to_nsec() == 13_500_000_000


def test_busy_is_shutdown_loop_consumes_the_bag_and_ends(master: node.Master) -> None:
    _mapper(master)
    got: list[str] = []
    rospy.Subscriber("/a", String, lambda m: got.append(m.data))
    master.replay([("/a", SEC * (k + 1), String(str(k))) for k in range(3)])
    assert not rospy.is_shutdown()
    assert got == []  # a single check consumes nothing
    loops = 0
    while not rospy.is_shutdown():
        loops += 1
    assert got == ["0", "1", "2"]
    assert loops == 3


def test_rate_loop_replays_in_time_steps_and_ends_with_interrupt(master: node.Master) -> None:
    _mapper(master)
    got: list[tuple[str, int]] = []
    rospy.Subscriber("/a", String, lambda m: got.append((m.data, master.now)))
    master.replay([("/a", 10 * SEC, String("a")), ("/a", 10 * SEC + SEC // 2, String("b"))])
    rate = rospy.Rate(4)
    wakeups: list[int] = []
    with pytest.raises(rospy.ROSInterruptException):
        while not rospy.is_shutdown():
            rate.sleep()
            wakeups.append(master.now)
    assert got == [("a", 10 * SEC), ("b", 10 * SEC + SEC // 2)]
    # waits for the clock (the first message) and a quarter second; rospy's Rate then makes one
    # catch-up sleep of no time after that jump of the clock, then a quarter second per sleep
    assert wakeups == [10 * SEC + SEC // 4, 10 * SEC + SEC // 4, 10 * SEC + SEC // 2]
    assert rospy.is_shutdown()


def test_sleep_past_the_end_of_the_bag_interrupts(master: node.Master) -> None:
    _mapper(master)
    master.replay([("/a", SEC, String("a")), ("/a", 2 * SEC, String("b"))])
    rospy.sleep(0.5)
    assert master.now == SEC + SEC // 2
    rospy.sleep(rospy.Duration(0, SEC // 2))
    assert master.now == 2 * SEC
    with pytest.raises(rospy.ROSInterruptException, match="ROS shutdown request"):
        rospy.sleep(0.1)


def test_timer_fires_on_replay_time(master: node.Master) -> None:
    _mapper(master)
    fired: list[int] = []
    rospy.Timer(rospy.Duration(0, SEC // 2), lambda e: fired.append(e.current_real.to_nsec()))
    master.replay([("/a", 10 * SEC, String()), ("/a", 11 * SEC + 1, String())])
    rospy.spin()
    assert fired == [10 * SEC, 10 * SEC + SEC // 2, 11 * SEC]


def test_wait_for_message_replays_until_the_topic_has_one(master: node.Master) -> None:
    _mapper(master)
    before: list[str] = []
    rospy.Subscriber("/b", String, lambda m: before.append(m.data))
    master.replay([("/b", SEC, String("b")), ("/a", 2 * SEC, String("a"))])
    msg = rospy.wait_for_message("/a", String)
    assert (msg.data, before, master.now) == ("a", ["b"], 2 * SEC)
    with pytest.raises(rospy.ROSInterruptException):
        rospy.wait_for_message("/a", String)


def test_wait_for_message_times_out_on_bag_time(master: node.Master) -> None:
    _mapper(master)
    master.replay([("/b", SEC, String("b")), ("/a", 5 * SEC, String("a"))])
    rospy.sleep(0)
    with pytest.raises(rospy.ROSException, match="timeout exceeded while waiting for message on"):
        rospy.wait_for_message("/a", String, timeout=1.0)
    assert master.now == 2 * SEC


def test_wait_for_message_at_start_up_counts_its_timeout_from_the_bags_first_message(
    master: node.Master,
) -> None:
    # real ROS 1 (tests/test_conformance_ros1.py): a node calling wait_for_message(timeout=60)
    # before the bag plays gets the bag's first scan, stamped long after time 0 + 60 s
    _mapper(master)
    master.replay([("/b", 1000 * SEC, String("b")), ("/a", 1030 * SEC, String("a"))])
    assert rospy.wait_for_message("/a", String, timeout=60).data == "a"
    master = _mapper(node.reset())
    master.replay([("/b", 1000 * SEC, String("b")), ("/a", 1100 * SEC, String("a"))])
    with pytest.raises(rospy.ROSException, match="timeout exceeded"):
        rospy.wait_for_message("/a", String, timeout=60)
    assert master.now == 1060 * SEC


def test_sleep_inside_a_callback_queues_that_subscribers_messages(master: node.Master) -> None:
    _mapper(master)
    events: list[str] = []

    def slow(msg: String) -> None:
        events.append(f"start {msg.data}")
        rospy.sleep(1.0)
        events.append(f"end {msg.data}")

    rospy.Subscriber("/slow", String, slow, queue_size=1)
    rospy.Subscriber("/fast", String, lambda m: events.append(f"fast {m.data}"))
    master.replay(
        [
            ("/slow", SEC, String("1")),
            ("/fast", SEC + 1, String("f")),
            ("/slow", SEC + 2, String("2")),
            ("/slow", SEC + 3, String("3")),
            ("/fast", 5 * SEC, String("g")),
        ]
    )
    rospy.spin()
    # "2" was dropped from the one-slot queue while "1" slept; "3" ran after it
    assert events == ["start 1", "fast f", "end 1", "start 3", "end 3", "fast g"]
    assert master.callback_errors == []


# -- logging ---------------------------------------------------------------------------------------


def test_every_log_call_is_kept_with_level_time_and_text(
    master: node.Master, capsys: pytest.CaptureFixture[str]
) -> None:
    _mapper(master)
    master.set_time(1_500_000_000)
    rospy.loginfo("x = %d", 3)
    rospy.logwarn("careful")
    rospy.logdebug("hidden")
    records = [(r.level, r.stamp, r.node, r.text) for r in master.log]
    assert records == [
        ("INFO", 1_500_000_000, "/mapper", "x = 3"),
        ("WARN", 1_500_000_000, "/mapper", "careful"),
        ("DEBUG", 1_500_000_000, "/mapper", "hidden"),
    ]
    assert capsys.readouterr().err == "[INFO] [1.500000]: x = 3\n[WARN] [1.500000]: careful\n"


def test_identical_warnings_are_printed_three_times_then_counted(
    master: node.Master, capsys: pytest.CaptureFixture[str]
) -> None:
    _mapper(master)
    for _ in range(1000):
        rospy.logwarn("range out of bounds")
    rospy.logwarn("another")
    master.shutdown("done")
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "[WARN] [0.000000]: range out of bounds",
        "[WARN] [0.000000]: range out of bounds",
        "[WARN] [0.000000]: range out of bounds",
        "(occugrid: further repeats of this message are counted, not printed)",
        "[WARN] [0.000000]: another",
        "[occugrid] 997 repeats of 1 warning/error message(s) were not printed "
        "(each was printed the first 3 times)",
    ]
    assert len(master.log) == 1001
    assert master.log_counts[("WARN", "range out of bounds")] == 1000
    assert master.suppressed() == 997


def test_throttle_and_once_follow_replay_time_and_call_site(master: node.Master) -> None:
    _mapper(master)
    for k in range(11):
        master.set_time(k * SEC // 4)
        rospy.logwarn_throttle(1.0, f"throttled {k}")
        rospy.loginfo_once(f"once {k}")
    # rospy logs again only once more than the period has passed
    assert [r.text for r in master.log] == ["throttled 0", "once 0", "throttled 5", "throttled 10"]


# -- an original-style node, unmodified, in its own process -------------------------------------


_DRIVER = """
import json, math, runpy, sys
sys.path.insert(0, {site!r})
from occugrid.ros import node
from occugrid.msgs import msg_class
import rospy

LaserScan = msg_class("sensor_msgs/msg/LaserScan")
TFMessage = msg_class("tf2_msgs/msg/TFMessage")
TransformStamped = msg_class("geometry_msgs/msg/TransformStamped")

def tf(parent, child, t, x, yaw, z=0.0):
    msg = TransformStamped()
    msg.header.stamp = rospy.Time(0, t)
    msg.header.frame_id, msg.child_frame_id = parent, child
    msg.transform.translation.x, msg.transform.translation.z = x, z
    msg.transform.rotation.z, msg.transform.rotation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return TFMessage([msg])

def scan(t):
    msg = LaserScan()
    msg.header.stamp = rospy.Time(0, t)
    msg.header.frame_id = "base_scan"
    msg.angle_min, msg.angle_increment = 0.0, math.pi / 2
    msg.range_min, msg.range_max = 0.12, 3.5
    msg.ranges = [1.0, float("nan"), 5.0, 2.0]
    return msg

S = 1_000_000_000
master = node.reset()
master.params.update(json.loads(sys.argv[1]))
master.configure_node("mapper")
master.replay([
    ("/tf_static", S, tf("base_footprint", "base_link", S, 0.0, 0.0, z=0.01)),
    ("/tf", S, tf("odom", "base_footprint", S, 1.0, 0.0)),
    ("/scan", S + S // 10, scan(S + S // 10)),
    ("/tf", S + S // 5, tf("odom", "base_footprint", S + S // 5, 2.0, math.pi / 2)),
    ("/scan", S + S // 5, scan(S + S // 5)),
], latched=["/tf_static"])
sys.argv = [{script!r}, "__name:=mapper"]
status = 0
try:
    runpy.run_path({script!r}, run_name="__main__")
except SystemExit as exc:
    status = exc.code
master.shutdown("end of replay")
out = {{
    "status": status,
    "published": [
        [p.topic, p.stamp, p.msg.header.frame_id, p.msg.type,
         [[q.x, q.y, q.z] for q in p.msg.points], [c.r for c in p.msg.colors]]
        for p in master.published
    ],
    "log": [[r.level, r.text] for r in master.log],
}}
with open({result!r}, "w") as f:
    json.dump(out, f)
"""

_PARAMS = {
    "/mapper/x/num": 25,
    "/mapper/frames/sensor": "base_link",
    "/mapper/frames/fixed": "odom",
    "/mapper/topics/sensor": "/scan",
    "/mapper/topics/vis": "/vis/map",
}


def _run_lab_node(tmp_path: Path, params: dict[str, object]) -> dict[str, object]:
    result = tmp_path / "result.json"
    driver = _DRIVER.format(
        site=SITE_DIR, script=str(FIXTURES / "mini_mapper.py"), result=str(result)
    )
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, "-c", driver, json.dumps(params)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"},
        timeout=600,  # a hung driver fails; a slow machine does not
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    data: dict[str, object] = json.loads(result.read_text())
    data["stderr"] = proc.stderr
    return data


def test_original_style_node_runs_unmodified_and_its_markers_are_captured(
    tmp_path: Path,
) -> None:
    data = _run_lab_node(tmp_path, _PARAMS)
    assert data["status"] == 0
    published = data["published"]
    assert isinstance(published, list)
    assert [p[:4] for p in published] == [
        ["/vis/map", SEC + SEC // 10, "odom", 6],
        ["/vis/map", SEC + SEC // 5, "odom", 6],
    ]
    first, second = published[0][4], published[1][4]
    # first scan: sensor at (1, 0, 0.01), yaw 0; rays 0 and 3 (3*pi/2) are in range
    flat = [c for p in first for c in p]
    assert flat == pytest.approx([2.0, 0.0, 0.01, 1.0, -2.0, 0.01], abs=1e-12)
    # second scan: latest TF, sensor at (2, 0), yaw pi/2
    flat = [c for p in second for c in p]
    assert flat == pytest.approx([2.0, 1.0, 0.01, 4.0, 0.0, 0.01], abs=1e-12)
    assert published[0][5] == [1.0, 1.0]
    log = data["log"]
    assert ["WARN", "mapper: ray 2 out of range (5.0)"] in log
    assert ["INFO", "/mapper/grid_map_2d: initialized, 25 cells along x"] in log
    assert "[WARN]" in str(data["stderr"])


def test_original_style_node_exits_1_when_a_parameter_is_missing(tmp_path: Path) -> None:
    params = {k: v for k, v in _PARAMS.items() if k != "/mapper/topics/vis"}
    data = _run_lab_node(tmp_path, params)
    assert data["status"] == 1
    assert data["published"] == []
    assert data["log"] == [
        ["ERROR", "/mapper/grid_map_2d: Error loading parameters."],
        ["ERROR", "Failed to initialize the mapping node."],
    ]
    assert "[ERROR] [0.000000]: Failed to initialize the mapping node." in str(data["stderr"])
