"""The Berkeley simulator: LDS-01, the lab room, the teleop drive, drifting odometry, its bags."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader

from occugrid import bags, cli
from occugrid.errors import SimError
from occugrid.sim import laser, odometry, record_berkeley, teleop, worlds
from occugrid.sim.laser import LDS_01
from occugrid.sim.motion import States
from occugrid.sim.record_berkeley import BERKELEY_SEED, BERKELEY_TOPICS

BAGS = Path(__file__).resolve().parent.parent / "bags" / "berkeley"
MS = 1_000_000
SHORT = 6.0  # s of the short recordings


@pytest.fixture(scope="module")
def scenario() -> record_berkeley.Scenario:
    return record_berkeley.berkeley_scenario(BERKELEY_SEED)


# -- the LDS-01 -----------------------------------------------------------------------------------


def test_lds01_has_the_turtlebot3_driver_beam_geometry() -> None:
    increment = float(np.float32(2 * math.pi / 360))
    assert LDS_01.beams == 360
    assert LDS_01.angle_min == 0.0
    assert LDS_01.angle_increment == increment
    assert LDS_01.angle_max == float(np.float32(2 * math.pi - increment))
    assert (LDS_01.range_min, LDS_01.range_max) == (float(np.float32(0.12)), 3.5)
    assert (LDS_01.rate_hz, LDS_01.frame_id, LDS_01.no_return) == (5.0, "base_scan", 0.0)
    for value in (LDS_01.angle_increment, LDS_01.angle_max, LDS_01.range_min, LDS_01.scan_time):
        assert float(np.float32(value)) == value
    angles = LDS_01.angles()
    assert len(angles) == 360
    assert angles[-1] == pytest.approx(LDS_01.angle_max, abs=1e-6)
    assert math.degrees(angles[90]) == pytest.approx(90.0, abs=1e-4)


def test_lds01_reports_0_for_no_return_too_close_and_too_far() -> None:
    exact = dataclasses.replace(LDS_01, noise_sigma=0.0, dropout=0.0)
    rng = np.random.default_rng(0)
    ranges = laser.measure(np.array([1.0, 3.5, 3.6, math.inf, 0.05, 0.12]), exact, rng, rng)
    assert ranges.dtype == np.float32
    assert ranges.tolist() == [1.0, 3.5, 0.0, 0.0, 0.0, float(np.float32(0.12))]


def test_lds01_noisy_return_past_range_max_reads_0_not_range_max() -> None:
    ranges = laser.measure(
        np.full(2000, 3.495), LDS_01, np.random.default_rng(1), np.random.default_rng(2)
    )
    assert ranges.max() <= np.float32(3.5)
    assert np.count_nonzero(ranges == 0.0) > 500
    assert not np.isnan(ranges).any() and not np.isinf(ranges).any()


def test_lds01_ranges_are_whole_millimetres() -> None:
    ranges = laser.measure(
        np.linspace(0.5, 3.0, 1000), LDS_01, np.random.default_rng(3), np.random.default_rng(4)
    )
    returns = ranges[ranges > 0].astype(float)
    np.testing.assert_array_equal(
        returns.astype(np.float32), (np.round(returns * 1000) / 1000).astype(np.float32)
    )


def test_lds01_drops_about_one_percent_of_returns_to_0() -> None:
    ranges = laser.measure(
        np.full(100_000, 2.0), LDS_01, np.random.default_rng(5), np.random.default_rng(6)
    )
    assert 900 <= np.count_nonzero(ranges == 0.0) <= 1100


# -- the lab room ---------------------------------------------------------------------------------


def test_lab_room_fits_the_lab_default_grid_with_margin() -> None:
    room = worlds.lab_room()
    assert np.abs(room.segments).max() <= 6.6 < 10.0 - 3.0
    xmin, ymin, xmax, ymax = room.interior
    assert (xmax - xmin, ymax - ymin) == (8.0, 8.0)
    assert xmin < 0.0 < xmax and ymin < 0.0 < ymax
    assert room.distance(np.zeros((1, 2)))[0] > 0.6  # the robot's start
    assert (len(room.walls), len(room.circles)) == (13, 9)


def test_lab_room_laser_sees_through_the_doorway_into_the_corridor() -> None:
    room = worlds.lab_room()
    up = np.array([math.pi / 2])
    north_face = worlds.LAB_ROOM_INTERIOR[3]
    far_face = north_face + worlds.LAB_WALL_THICKNESS + worlds.LAB_CORRIDOR_WIDTH
    door_x = sum(worlds.LAB_DOORWAY) / 2
    assert laser.cast(np.array([door_x, 3.0]), up, room)[0] == pytest.approx(far_face - 3.0)
    assert laser.cast(np.array([0.0, 3.0]), up, room)[0] == pytest.approx(north_face - 3.0)
    # along the corridor, out of the laser's reach
    assert laser.cast(np.array([door_x, 4.9]), np.array([0.0]), room)[0] == math.inf


def test_lab_room_is_the_same_every_time() -> None:
    a, b = worlds.lab_room(), worlds.lab_room()
    np.testing.assert_array_equal(a.segments, b.segments)
    np.testing.assert_array_equal(a.circles, b.circles)


# -- the teleop drive -----------------------------------------------------------------------------


def test_teleop_drive_integrates_commands_as_exact_arcs() -> None:
    ticks = np.array([0.0, 1.0, 2.0, 2.0 + math.pi / 2])
    drive = teleop.TeleopDrive(ticks, np.array([0.2, 0.0, 1.0]), np.array([0.0, math.pi / 2, 1.0]))
    s = drive.sample(np.array([0.5, 1.0, 2.0, 2.0 + math.pi / 4, ticks[-1], 10.0]))
    # the arc turns left from +y round (-0.8, 0), radius 1
    np.testing.assert_allclose(s.x, [0.1, 0.2, 0.2, math.sqrt(0.5) - 0.8, -0.8, -0.8], atol=1e-12)
    np.testing.assert_allclose(s.y, [0, 0, 0, math.sqrt(0.5), 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(s.yaw, [0, 0, math.pi / 2, 3 * math.pi / 4, math.pi, math.pi])
    assert s.v.tolist() == [0.2, 0.0, 1.0, 1.0, 0.0, 0.0]  # at rest after the last tick
    assert drive.duration == ticks[-1]


def test_teleop_drive_keeps_clear_of_obstacles(scenario) -> None:
    for drive in (scenario.drive, teleop.explore_room(scenario.world, np.random.default_rng(7))):
        s = drive.sample(np.arange(0.0, drive.duration, 0.02))
        clearance = scenario.world.distance(s.xy) - teleop.ROBOT_RADIUS
        assert clearance.min() >= teleop.MIN_CLEARANCE
        xmin, ymin, xmax, ymax = scenario.world.interior
        assert xmin < s.x.min() and s.x.max() < xmax and ymin < s.y.min() and s.y.max() < ymax


def test_teleop_commands_are_key_steps_at_about_10_hz(scenario) -> None:
    drive = scenario.drive
    steps = np.diff(drive.ticks)
    assert steps.min() >= 0.098 and steps.max() <= 0.106
    np.testing.assert_array_equal(np.round(drive.v / 0.01) * 0.01, drive.v)
    np.testing.assert_array_equal(np.round(drive.w / 0.1) * 0.1, drive.w)
    assert drive.v.min() == 0.0 and drive.v.max() <= 0.22
    assert np.abs(drive.w).max() <= 1.0
    # the commands ramp: two key steps a tick at most
    assert np.abs(np.diff(drive.v)).max() <= 0.02 + 1e-12
    assert np.abs(np.diff(drive.w)).max() <= 0.2 + 1e-12


def test_teleop_drive_has_straights_stops_turns_on_the_spot_and_arcs(scenario) -> None:
    drive = scenario.drive
    dt = np.diff(drive.ticks)
    straight = (drive.v >= 0.17) & (drive.w == 0)
    still = (drive.v == 0) & (drive.w == 0)
    on_the_spot = (drive.v == 0) & (drive.w != 0)
    arc = (drive.v > 0) & (np.abs(drive.w) >= 0.3)
    assert dt[straight].sum() > 40.0
    assert dt[still].sum() > 3.0
    assert dt[on_the_spot].sum() > 15.0
    assert dt[arc].sum() > 2.0
    assert 90.0 <= drive.duration <= 120.0


def test_teleop_drive_starts_at_rest_at_the_origin_and_ends_back_there(scenario) -> None:
    drive = scenario.drive
    start = drive.sample(np.array([0.0, 0.5]))
    assert start.x.tolist() == [0.0, 0.0] and start.yaw.tolist() == [0.0, 0.0]
    assert start.v.tolist() == [0.0, 0.0]
    end = drive.sample(np.array([drive.duration]))
    assert math.hypot(end.x[0], end.y[0]) < 0.1
    assert (end.v[0], end.w[0]) == (0.0, 0.0)
    # the last thing the person does is a full turn on the spot
    spin = np.flatnonzero(drive.v > 0)[-1] + 1
    turned = np.sum(drive.w[spin:] * np.diff(drive.ticks)[spin:])
    assert abs(turned) == pytest.approx(2 * math.pi, abs=0.15)


def test_teleop_drive_is_deterministic_per_generator_seed(scenario) -> None:
    again = record_berkeley.berkeley_scenario(BERKELEY_SEED).drive
    np.testing.assert_array_equal(again.ticks, scenario.drive.ticks)
    np.testing.assert_array_equal(again.v, scenario.drive.v)
    other = record_berkeley.berkeley_scenario(BERKELEY_SEED + 1).drive
    assert len(other.v) != len(again.v) or not np.array_equal(other.v, again.v)


# -- wheel odometry -------------------------------------------------------------------------------


def line_states(n: int = 101, length: float = 10.0) -> States:
    t = np.linspace(0.0, 10.0, n)
    return States(
        t=t, x=np.linspace(0.0, length, n), y=np.zeros(n), yaw=np.zeros(n), v=np.ones(n), w=0 * t
    )


def test_zero_drift_gives_odometry_equal_to_the_truth_exactly(scenario) -> None:
    truth = scenario.drive.sample(np.arange(0.0, scenario.drive.duration, 1 / 30))
    odom = odometry.wheel_odometry(
        truth, odometry.DEFAULT_DRIFT.scaled(0.0), np.random.default_rng(1)
    )
    for field in ("x", "y", "yaw", "v", "w"):
        np.testing.assert_array_equal(getattr(odom, field), getattr(truth, field))


def test_linear_scale_stretches_a_straight_drive() -> None:
    model = odometry.DriftModel(linear_scale=0.01)
    odom = odometry.wheel_odometry(line_states(), model, np.random.default_rng(0))
    assert odom.x[-1] == pytest.approx(10.1, abs=1e-12)
    assert np.abs(odom.y).max() == 0.0 and np.abs(odom.yaw).max() == 0.0
    assert odom.v[0] == pytest.approx(1.01)


def test_curvature_bias_bends_a_straight_drive() -> None:
    model = odometry.DriftModel(curvature_bias=0.004)
    odom = odometry.wheel_odometry(line_states(1001), model, np.random.default_rng(0))
    assert odom.yaw[-1] == pytest.approx(0.04, abs=1e-12)
    # a constant-curvature arc: the end is length^2 * curvature / 2 to the left
    assert odom.y[-1] == pytest.approx(250 * (1 - math.cos(0.04)), rel=1e-6)


def test_angular_scale_scales_a_turn_on_the_spot() -> None:
    n = 61
    t = np.linspace(0.0, 2.0, n)
    truth = States(
        t=t, x=np.zeros(n), y=np.zeros(n), yaw=np.linspace(0, 1.5, n), v=0 * t, w=0.75 + 0 * t
    )
    odom = odometry.wheel_odometry(
        truth, odometry.DriftModel(angular_scale=-0.02), np.random.default_rng(0)
    )
    assert odom.yaw[-1] == pytest.approx(1.5 * 0.98, abs=1e-12)
    assert odom.x.tolist() == truth.x.tolist()
    assert odom.w[0] == pytest.approx(0.735)


def test_default_drift_stays_within_the_documented_range(scenario) -> None:
    schedule = record_berkeley.berkeley_schedule(BERKELEY_SEED, scenario.default_duration)
    paths = record_berkeley.trajectories(scenario, schedule, record_berkeley.drift_model(1.0))
    errors = record_berkeley.drift_summary(paths)
    # README: at worst 0.22 m and 4.8 deg, 0.14 m and 0.7 deg at the end
    assert 0.15 <= errors.max_position <= 0.3 and 3.0 <= errors.max_heading <= 6.0
    assert 0.1 <= errors.final_position <= 0.2 and errors.final_heading <= 2.0
    doubled = record_berkeley.trajectories(scenario, schedule, record_berkeley.drift_model(2.0))
    assert record_berkeley.drift_summary(doubled).max_heading > errors.max_heading


def test_odometry_noise_is_deterministic_per_seed_and_prefix_stable() -> None:
    truth = line_states(301)
    model = odometry.DEFAULT_DRIFT
    a = odometry.wheel_odometry(truth, model, np.random.default_rng(9))
    b = odometry.wheel_odometry(truth, model, np.random.default_rng(9))
    np.testing.assert_array_equal(a.x, b.x)
    short = odometry.wheel_odometry(
        dataclasses.replace(
            truth, **{f: getattr(truth, f)[:100] for f in ("t", "x", "y", "yaw", "v", "w")}
        ),
        model,
        np.random.default_rng(9),
    )
    np.testing.assert_array_equal(short.x, a.x[:100])
    assert not np.array_equal(
        a.x, odometry.wheel_odometry(truth, model, np.random.default_rng(8)).x
    )


def test_negative_drift_is_a_user_error() -> None:
    with pytest.raises(SimError, match="drift factor"):
        odometry.DEFAULT_DRIFT.scaled(-1.0)


# -- a short recording ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory, scenario) -> tuple[Path, list[bags.BagMessage]]:
    path = tmp_path_factory.mktemp("berkeley") / "short.bag"
    record_berkeley.record_berkeley_bag(BERKELEY_SEED, path, duration=SHORT, scenario=scenario)
    return path, list(bags.read_messages(path))


def stamps(messages: list[bags.BagMessage], topic: str) -> np.ndarray:
    return np.array([m.msg.header.stamp.to_nsec() for m in messages if m.topic == topic])


def test_short_recording_has_the_lab_topics_and_rates(short_bag) -> None:
    path, messages = short_bag
    assert bags.topics(path) == BERKELEY_TOPICS
    scans, odom = stamps(messages, "/scan"), stamps(messages, "/odom")
    truth = stamps(messages, "/ground_truth")
    tf = np.array(
        [m.msg.transforms[0].header.stamp.to_nsec() for m in messages if m.topic == "/tf"]
    )
    assert (len(scans), len(odom), len(truth)) == (30, 180, 60)
    assert np.diff(scans).min() >= 198 * MS and np.diff(scans).max() <= 202 * MS
    assert np.diff(odom).min() >= 30 * MS and np.diff(odom).max() <= 37 * MS
    np.testing.assert_array_equal(tf, odom)  # continuous: one /tf with every /odom, no gaps
    np.testing.assert_array_equal(truth, odom[::3])
    assert odom[0] >= record_berkeley.EPOCH_NS  # wall-clock stamps, as on the real robot
    for topic in ("/scan", "/odom", "/ground_truth"):
        seqs = [m.msg.header.seq for m in messages if m.topic == topic]
        assert seqs == list(range(len(seqs)))


def test_scans_carry_the_lds01_geometry_and_ranges(short_bag) -> None:
    _, messages = short_bag
    scans = [m.msg for m in messages if m.topic == "/scan"]
    scan = scans[0]
    assert scan.header.frame_id == "base_scan"
    assert (scan.angle_min, scan.angle_max, scan.angle_increment) == (
        LDS_01.angle_min,
        LDS_01.angle_max,
        LDS_01.angle_increment,
    )
    assert (scan.range_min, scan.range_max, scan.time_increment) == (
        float(np.float32(0.12)),
        3.5,
        0.0,
    )
    ranges = np.array([s.ranges for s in scans])
    assert ranges.shape == (30, 360)
    assert np.array_equal(ranges, ranges.astype(np.float32))
    assert not np.isnan(ranges).any() and not np.isinf(ranges).any()
    returns = ranges[ranges != 0.0]
    assert returns.min() >= scan.range_min and returns.max() <= 3.5
    assert 0.05 < np.mean(ranges == 0.0) < 0.6  # no returns through the room's far side


def test_tf_static_has_the_burger_offsets_and_is_latched(short_bag) -> None:
    path, messages = short_bag
    (static,) = [m for m in messages if m.topic == "/tf_static"]
    frames = [
        (
            t.header.frame_id,
            t.child_frame_id,
            t.transform.translation.x,
            t.transform.translation.y,
            t.transform.translation.z,
            t.transform.rotation.w,
        )
        for t in static.msg.transforms
    ]
    assert frames == [
        ("base_footprint", "base_link", 0.0, 0.0, 0.010, 1.0),
        ("base_link", "base_scan", -0.032, 0.0, 0.172, 1.0),
    ]
    assert messages[0].topic == "/tf_static"
    with Reader(path) as reader:
        latching = {c.topic: c.ext.latching for c in reader.connections}
    assert latching["/tf_static"] == 1 and latching["/tf"] is None


def test_tf_comes_before_each_scan_and_is_no_older_than_it(short_bag) -> None:
    _, messages = short_bag
    latest = None
    checked = 0
    for m in messages:
        if m.topic == "/tf":
            latest = m
        elif m.topic == "/scan":
            assert latest is not None
            assert m.timestamp - latest.timestamp <= 40 * MS
            # the node's lookup at time 0 gets a pose newer than the scan: it smears in turns
            assert latest.msg.transforms[0].header.stamp.to_nsec() > m.msg.header.stamp.to_nsec()
            checked += 1
    assert checked == 30


def test_odometry_tf_and_ground_truth_agree_with_the_model(short_bag, scenario) -> None:
    _, messages = short_bag
    odoms = [m.msg for m in messages if m.topic == "/odom"]
    tfs = [m.msg.transforms[0] for m in messages if m.topic == "/tf"]
    truths = [m.msg for m in messages if m.topic == "/ground_truth"]
    for odom, tf in zip(odoms, tfs, strict=True):
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_footprint")
        assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_footprint")
        assert tf.header.stamp == odom.header.stamp
        assert tf.transform.translation.x == odom.pose.pose.position.x
        assert tf.transform.rotation == odom.pose.pose.orientation
        assert odom.pose.covariance == [0.0] * 36
    assert (truths[0].header.frame_id, truths[0].child_frame_id) == ("odom", "base_footprint")
    schedule = record_berkeley.berkeley_schedule(BERKELEY_SEED, SHORT)
    paths = record_berkeley.trajectories(scenario, schedule, record_berkeley.drift_model(1.0))
    assert odoms[150].pose.pose.orientation.z == math.sin(paths.odom.yaw[150] / 2)
    assert truths[50].pose.pose.orientation.z == math.sin(paths.truth.yaw[150] / 2)
    # 5 s in, the robot is turning on the spot and the odometry already turns less
    assert odoms[150].pose.pose.position == truths[50].pose.pose.position
    assert abs(paths.odom.yaw[150]) < abs(paths.truth.yaw[150])


def without_seq(msg):
    """The message with every header's seq set to 0 (ROS2 headers have none)."""
    if hasattr(msg, "header"):
        msg.header.seq = 0
    for transform in getattr(msg, "transforms", []):
        transform.header.seq = 0
    return msg


def test_mcap_recording_holds_the_same_messages_but_seq(tmp_path, scenario) -> None:
    ros1 = record_berkeley.record_berkeley_bag(
        BERKELEY_SEED, tmp_path / "a.bag", duration=2.0, scenario=scenario
    ).path
    ros2 = record_berkeley.record_berkeley_bag(
        BERKELEY_SEED, tmp_path / "a", "mcap", duration=2.0, scenario=scenario
    ).path
    assert (ros2 / "metadata.yaml").exists()
    assert bags.topics(ros2) == BERKELEY_TOPICS
    a, b = list(bags.read_messages(ros1)), list(bags.read_messages(ros2))
    assert len(a) == len(b) == 1 + 10 + 60 + 60 + 20
    for x, y in zip(a, b, strict=True):
        assert (x.topic, x.timestamp) == (y.topic, y.timestamp)
        assert without_seq(x.msg) == y.msg


def test_same_seed_gives_byte_identical_bags_and_another_seed_differs(tmp_path, scenario) -> None:
    paths = [tmp_path / name for name in ("a.bag", "b.bag", "c.bag")]
    for path, seed in zip(paths, (BERKELEY_SEED, BERKELEY_SEED, 3), strict=True):
        record_berkeley.record_berkeley_bag(seed, path, duration=1.5, scenario=scenario)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert paths[0].read_bytes() != paths[2].read_bytes()


def test_a_longer_recording_starts_with_the_messages_of_a_shorter_one(scenario) -> None:
    short = record_berkeley.berkeley_records(scenario, 2.0)
    longer = record_berkeley.berkeley_records(scenario, 3.0)
    for topic in ("/scan", "/odom", "/ground_truth"):
        a = [r for r in short if r[0] == topic]
        assert a == [r for r in longer if r[0] == topic][: len(a)]


def test_too_short_a_duration_is_a_user_error(scenario) -> None:
    with pytest.raises(SimError, match="too short"):
        record_berkeley.berkeley_records(scenario, 0.1)


# -- the command and the committed bags -----------------------------------------------------------


def test_sim_berkeley_command_reports_topics_counts_and_drift(tmp_path, capsys) -> None:
    out = tmp_path / "s.bag"
    argv = ["sim", "berkeley", "--seed", "3", "--duration", "2", "--drift", "0", "--out", str(out)]
    assert cli.main([*argv, "--preview"]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out} (lab_room, seed 3, 2.0 s, drift 0," in printed
    assert "/scan          sensor_msgs/msg/LaserScan       9 messages" in printed
    assert "odometry off the truth by at most 0.00 m and 0.0 deg" in printed
    assert (tmp_path / "s.png").exists()
    assert cli.main(argv) == 2  # the bag exists already
    assert "exists already" in capsys.readouterr().err
    assert cli.main(["sim", "berkeley", "--all", "--seed", "3", "--out", str(tmp_path)]) == 2
    assert "drop --seed" in capsys.readouterr().err


COMMITTED = {"/scan": 517, "/odom": 3101, "/tf": 3101, "/tf_static": 1, "/ground_truth": 1034}


def test_committed_bags_have_the_lab_topics_and_counts() -> None:
    for name in ("lab_room.bag", "lab_room_nodrift.bag", "lab_room_mcap"):
        path = BAGS / name
        assert bags.topics(path) == BERKELEY_TOPICS
        counts: dict[str, int] = {}
        for m in bags.read_messages(path, ["/tf_static", "/ground_truth"]):
            counts[m.topic] = counts.get(m.topic, 0) + 1
        assert counts == {"/tf_static": 1, "/ground_truth": 1034}
        files = list(path.rglob("*")) if path.is_dir() else [path]
        assert sum(f.stat().st_size for f in files) < 6_000_000
    for name in ("lab_room.bag", "lab_room_nodrift.bag"):
        with Reader(BAGS / name) as reader:
            assert {c.topic: c.msgcount for c in reader.connections} == COMMITTED


def test_committed_nodrift_bag_has_odometry_equal_to_the_truth() -> None:
    for name, equal in (("lab_room_nodrift.bag", True), ("lab_room.bag", False)):
        odom = {
            m.msg.header.stamp.to_nsec(): m.msg.pose.pose
            for m in bags.read_messages(BAGS / name, ["/odom"])
        }
        truth = [m.msg for m in bags.read_messages(BAGS / name, ["/ground_truth"])]
        same = [odom[t.header.stamp.to_nsec()] == t.pose.pose for t in truth]
        assert all(same) if equal else not any(same[30:])


def test_committed_lab_bags_are_what_the_committed_commands_write(tmp_path) -> None:
    for name, extra in (("lab_room.bag", []), ("lab_room_nodrift.bag", ["--drift", "0"])):
        out = tmp_path / name
        assert cli.main(["sim", "berkeley", *extra, "--out", str(out)]) == 0
        assert out.read_bytes() == (BAGS / name).read_bytes()
