"""The simulator: ray casting, the laser model, collision-free motion, and the bags it records."""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader

from occugrid import bags, cli
from occugrid.errors import SimError
from occugrid.sim import laser, planning, record, routes, worlds
from occugrid.sim.laser import GAZEBO_LDS
from occugrid.sim.worlds import World

BAGS = Path(__file__).resolve().parent.parent / "bags" / "kth"
MS = 1_000_000


def bare_world(segments: list | None = None, circles: list | None = None) -> World:
    return World(
        name="hand-made",
        segments=np.asarray(segments or [], dtype=float).reshape(-1, 2, 2),
        circles=np.asarray(circles or [], dtype=float).reshape(-1, 3),
        walls=(),
        interior=(-3.0, -3.0, 3.0, 3.0),
    )


# -- ray casting ----------------------------------------------------------------------------------


def test_cast_hits_a_wall_across_plus_x_at_its_distance() -> None:
    world = bare_world([[[1.0, -1.0], [1.0, 1.0]]])
    assert laser.cast(np.array([0.0, 0.0]), np.array([0.0]), world).tolist() == [1.0]
    assert laser.cast(np.array([0.25, 0.5]), np.array([0.0]), world).tolist() == [0.75]


def test_cast_hits_the_near_face_of_a_circle() -> None:
    world = bare_world(circles=[[2.0, 0.0, 0.5]])
    assert laser.cast(np.array([0.0, 0.0]), np.array([0.0]), world).tolist() == [1.5]
    assert laser.cast(np.array([2.0, -3.0]), np.array([math.pi / 2]), world)[0] == pytest.approx(
        2.5
    )


def test_cast_without_a_hit_is_inf() -> None:
    world = bare_world([[[1.0, -1.0], [1.0, 1.0]]], [[2.0, 0.0, 0.5]])
    assert laser.cast(np.array([0.0, 0.0]), np.array([math.pi]), world).tolist() == [math.inf]
    assert laser.cast(np.array([0.0, 0.0]), np.array([0.0]), bare_world()).tolist() == [math.inf]


def test_cast_takes_the_nearest_of_walls_and_moving_circles() -> None:
    world = bare_world([[[1.0, -1.0], [1.0, 1.0]]])
    mover = np.array([[0.5, 0.0, 0.25]])
    assert laser.cast(np.array([0.0, 0.0]), np.array([0.0]), world, mover).tolist() == [0.25]


def test_cast_of_many_origins_equals_casting_each() -> None:
    world = worlds.kth_stage(4)
    origins = np.array([[0.0, 0.0], [1.5, -1.0], [-1.2, 1.7]])
    angles = GAZEBO_LDS.angles()[None, :] + np.array([[0.0], [1.0], [-2.0]])
    movers = np.array([[[0.5, 0.5, 0.1]], [[1.0, -1.0, 0.1]], [[-1.0, 1.0, 0.1]]])
    together = laser.cast(origins, angles, world, movers)
    for i in range(3):
        np.testing.assert_array_equal(
            together[i], laser.cast(origins[i], angles[i], world, movers[i])
        )


# -- the laser model ------------------------------------------------------------------------------


def test_gazebo_laser_has_the_course_beam_geometry() -> None:
    assert GAZEBO_LDS.beams == 90
    assert GAZEBO_LDS.angle_min == 0.0
    assert GAZEBO_LDS.angle_increment == float(np.float32(2 * math.pi / 89))
    assert GAZEBO_LDS.angle_max == float(np.float32(2 * math.pi))
    assert (GAZEBO_LDS.range_min, GAZEBO_LDS.range_max) == (float(np.float32(0.12)), 3.5)
    angles = GAZEBO_LDS.angles()
    assert len(angles) == 90
    # the first and the last beam point the same way
    assert math.cos(angles[89]) == pytest.approx(1.0, abs=1e-12)
    assert abs(math.sin(angles[89])) < 1e-6
    for value in (GAZEBO_LDS.angle_increment, GAZEBO_LDS.angle_max, GAZEBO_LDS.range_min):
        assert float(np.float32(value)) == value


def test_measure_clamps_to_the_range_limits_and_reports_no_return_as_inf() -> None:
    exact = dataclasses.replace(GAZEBO_LDS, noise_sigma=0.0, dropout=0.0)
    rng = np.random.default_rng(0)
    ranges = laser.measure(np.array([1.0, 3.5, 3.6, math.inf, 0.05]), exact, rng, rng)
    assert ranges.dtype == np.float32
    assert ranges.tolist() == [1.0, 3.5, math.inf, math.inf, float(np.float32(0.12))]


def test_noisy_return_beyond_range_max_reads_exactly_range_max() -> None:
    distances = np.full(2000, 3.495)
    ranges = laser.measure(
        distances, GAZEBO_LDS, np.random.default_rng(1), np.random.default_rng(2)
    )
    noisy = distances + np.random.default_rng(1).normal(0.0, GAZEBO_LDS.noise_sigma, 2000)
    assert ranges.max() == np.float32(3.5)
    assert np.count_nonzero(ranges == np.float32(3.5)) >= np.count_nonzero(noisy > 3.5) > 500
    assert np.isfinite(ranges).all()


def test_dropout_reports_a_return_as_exactly_range_max() -> None:
    always = dataclasses.replace(GAZEBO_LDS, dropout=1.0)
    rng = np.random.default_rng(3)
    ranges = laser.measure(np.array([0.5, 2.0, 9.0]), always, rng, rng)
    assert ranges.tolist() == [3.5, 3.5, math.inf]


# -- worlds and motion ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def stage_scenarios() -> dict[int, record.Scenario]:
    return {
        n: record.kth_scenario(worlds.kth_stage(n), s) for n, s in record.KTH_STAGE_SEEDS.items()
    }


def test_stages_fit_the_course_map_with_margin() -> None:
    for n in (1, 2, 3, 4):
        world = worlds.kth_stage(n)
        assert np.abs(world.segments).max() <= 2.4 + 1e-9 < 3.75 - 1.0
        assert (len(world.circles), len(world.walls) - 4) == {
            1: (0, 0),
            2: (4, 1),
            3: (6, 2),
            4: (6, 5),
        }[n]


def test_robots_keep_clear_of_obstacles_and_of_each_other(stage_scenarios) -> None:
    t = np.arange(0.0, 120.0, 0.05)
    for scenario in stage_scenarios.values():
        robot, other = scenario.robot.sample(t), scenario.other.sample(t)
        assert scenario.world.distance(robot.xy).min() > routes.ROBOT_RADIUS + routes.SAFETY
        assert scenario.world.distance(other.xy).min() > routes.OTHER_RADIUS + routes.SAFETY
        assert np.hypot(*(robot.xy - other.xy).T).min() > routes.SEPARATION
        xmin, ymin, xmax, ymax = scenario.world.interior
        assert xmin < robot.x.min() and robot.x.max() < xmax
        assert ymin < robot.y.min() and robot.y.max() < ymax


def test_robot_motion_stays_within_turtlebot_limits(stage_scenarios) -> None:
    t = np.arange(0.0, 90.0, 1 / 30)
    for scenario in stage_scenarios.values():
        s = scenario.robot.sample(t)
        assert s.v.max() <= 0.22 and s.v.min() >= 0.0
        assert np.abs(s.w).max() <= 2.84
        # the pose really moves at those rates
        assert np.hypot(*np.diff(s.xy, axis=0).T).max() * 30 <= 0.22
        assert np.abs(np.angle(np.exp(1j * np.diff(s.yaw)))).max() * 30 <= 2.84


def test_robot_starts_at_its_loop_start_and_laps_in_about_a_minute(stage_scenarios) -> None:
    for scenario in stage_scenarios.values():
        start = scenario.robot.sample(np.array([0.0]))
        assert (start.x[0], start.y[0]) == tuple(scenario.robot.loop[0])
        assert 45.0 < scenario.robot.lap_time < 100.0
        assert 9.0 < scenario.robot.length < 16.0


def test_random_worlds_are_fresh_and_traversable() -> None:
    a, b = worlds.random_world(5), worlds.random_world(6)
    assert a.name == "random_5"
    np.testing.assert_array_equal(a.segments, worlds.random_world(5).segments)
    assert a.segments.shape != b.segments.shape or not np.array_equal(a.segments, b.segments)
    for world in (a, b):
        grid = planning.Grid.over(world.interior, 0.05)
        free = world.distance(grid.centers()) >= worlds.PASSAGE_CLEARANCE
        assert planning.components(free.reshape(grid.shape)).max() == 1
        assert 1 <= len(world.walls) - 4 <= 4 and 2 <= len(world.circles) <= 7


def test_unknown_stage_is_a_user_error() -> None:
    with pytest.raises(SimError, match="stage 5"):
        worlds.kth_stage(5)


# -- the recorded bag -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory) -> tuple[record.RecordSummary, list[bags.BagMessage]]:
    path = tmp_path_factory.mktemp("sim") / "short.bag"
    summary = record.record_kth_bag(worlds.kth_stage(2), 7, 5.0, path)
    return summary, list(bags.read_messages(path))


def stamps(messages: list[bags.BagMessage], topic: str) -> np.ndarray:
    return np.array([m.msg.header.stamp.to_nsec() for m in messages if m.topic == topic])


def test_bag_has_the_course_topics_and_rates(short_bag) -> None:
    summary, messages = short_bag
    assert bags.topics(summary.path) == record.KTH_TOPICS
    scans, odom = stamps(messages, "/scan"), stamps(messages, "/odom")
    assert len(scans) == 50
    assert np.diff(scans).min() >= 98 * MS and np.diff(scans).max() <= 102 * MS
    steps = np.diff(odom)
    assert set(steps[steps < 40 * MS].tolist()) == {33 * MS, 34 * MS}
    assert np.count_nonzero(steps >= 40 * MS) == 1  # the odometry gap
    assert len(odom) == summary.topics["/odom"][1] == summary.topics["/tf"][1]
    assert 150 - 8 <= len(odom) <= 150 - 3
    assert summary.topics["/tf_static"] == ("tf2_msgs/msg/TFMessage", 1)
    # sim time, not zero, and seq counting up per topic
    assert scans[0] > 1_000_000_000
    assert [m.msg.header.seq for m in messages if m.topic == "/scan"] == list(range(50))


def test_scan_messages_carry_the_laser_geometry(short_bag) -> None:
    _, messages = short_bag
    scans = [m.msg for m in messages if m.topic == "/scan"]
    scan = scans[0]
    assert scan.header.frame_id == "base_scan"
    assert (scan.angle_min, scan.angle_max, scan.angle_increment) == (
        0.0,
        float(np.float32(2 * math.pi)),
        float(np.float32(2 * math.pi / 89)),
    )
    assert (scan.range_min, scan.range_max) == (float(np.float32(0.12)), 3.5)
    assert (scan.time_increment, scan.scan_time) == (0.0, float(np.float32(0.1)))
    ranges = np.array([s.ranges for s in scans])
    assert ranges.shape == (50, 90)
    assert np.array_equal(ranges, ranges.astype(np.float32))
    assert np.count_nonzero(ranges == 3.5) > 0
    assert np.count_nonzero(np.isinf(ranges)) > 0
    assert np.nanmin(ranges) > 0.12


def test_tf_static_has_the_burger_offsets_and_is_latched(short_bag) -> None:
    summary, messages = short_bag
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
    with Reader(summary.path) as reader:
        latching = {c.topic: c.ext.latching for c in reader.connections}
    assert latching["/tf_static"] == 1 and latching["/tf"] is None


def test_odometry_and_tf_give_the_same_true_pose(short_bag) -> None:
    _, messages = short_bag
    odoms = [m.msg for m in messages if m.topic == "/odom"]
    tfs = [m.msg.transforms[0] for m in messages if m.topic == "/tf"]
    assert len(odoms) == len(tfs)
    for odom, tf in zip(odoms[::10], tfs[::10], strict=False):
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_footprint")
        assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_footprint")
        assert tf.header.stamp == odom.header.stamp
        assert tf.transform.translation.x == odom.pose.pose.position.x
        assert tf.transform.rotation == odom.pose.pose.orientation
    scenario = record.kth_scenario(worlds.kth_stage(2), 7)
    start = record.kth_schedule(7, 5.0).start_ns
    truth = scenario.robot.sample(np.array([(odoms[40].header.stamp.to_nsec() - start) / 1e9]))
    assert odoms[40].pose.pose.position.x == truth.x[0]
    assert odoms[40].twist.twist.linear.x == truth.v[0]


def test_odometry_gap_leaves_the_announced_scans_without_odometry(short_bag) -> None:
    summary, messages = short_bag
    scans, odom = stamps(messages, "/scan"), stamps(messages, "/odom")
    nearest = np.abs(scans[:, None] - odom[None, :]).min(axis=1)
    unpaired = int(np.count_nonzero(nearest > 10 * MS))
    assert unpaired == summary.scans_without_odom == record.scans_without_odom(scans, odom)
    assert 1 <= unpaired <= 3
    # every other scan has odometry within 2 ms
    assert np.sort(nearest)[: 50 - unpaired].max() <= 2 * MS
    # the publisher's seq runs on through the messages the recorder lost
    seqs = [m.msg.header.seq for m in messages if m.topic == "/odom"]
    jumps = [b - a for a, b in itertools.pairwise(seqs) if b != a + 1]
    assert len(jumps) == 1 and 4 <= jumps[0] <= 9
    assert seqs[-1] == 149


def test_same_seed_gives_byte_identical_bags_and_another_seed_differs(tmp_path) -> None:
    world = worlds.kth_stage(1)
    paths = [tmp_path / name for name in ("a.bag", "b.bag", "c.bag")]
    for path, seed in zip(paths, (3, 3, 4), strict=True):
        record.record_kth_bag(world, seed, 3.0, path)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert paths[0].read_bytes() != paths[2].read_bytes()


def test_a_longer_recording_starts_with_the_scans_of_a_shorter_one() -> None:
    world = worlds.kth_stage(1)
    short = [r for r in record.kth_records(world, 3, 2.0) if r[0] == "/scan"]
    longer = [r for r in record.kth_records(world, 3, 3.0) if r[0] == "/scan"]
    assert short == longer[: len(short)]


def test_mcap_format_writes_a_ros2_bag(tmp_path) -> None:
    summary = record.record_kth_bag(worlds.kth_stage(1), 3, 1.0, tmp_path / "b", fmt="mcap")
    assert (tmp_path / "b" / "metadata.yaml").exists()
    assert bags.topics(summary.path) == record.KTH_TOPICS


# -- the command and the committed bags -----------------------------------------------------------


def test_sim_command_reports_topics_counts_and_skipped_scans(tmp_path, capsys) -> None:
    out = tmp_path / "s.bag"
    argv = ["sim", "kth", "--stage", "1", "--seed", "3", "--duration", "2", "--out", str(out)]
    assert cli.main([*argv, "--preview"]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out} (stage_1, seed 3, 2 s," in printed
    assert "/scan       sensor_msgs/msg/LaserScan      20 messages" in printed
    assert "the course's runner skips them): " in printed
    assert (tmp_path / "s.png").exists()
    assert cli.main(argv) == 2  # the bag exists already
    assert "exists already" in capsys.readouterr().err


COMMITTED = {
    1: {"/scan": 600, "/odom": 1797, "/tf": 1797, "/tf_static": 1},
    2: {"/scan": 600, "/odom": 1794, "/tf": 1794, "/tf_static": 1},
    3: {"/scan": 600, "/odom": 1792, "/tf": 1792, "/tf_static": 1},
    4: {"/scan": 600, "/odom": 1794, "/tf": 1794, "/tf_static": 1},
}


def test_committed_stage_bags_have_the_course_topics_and_counts() -> None:
    for n, counts in COMMITTED.items():
        path = BAGS / f"stage_{n}.bag"
        assert bags.topics(path) == record.KTH_TOPICS
        with Reader(path) as reader:
            assert {c.topic: c.msgcount for c in reader.connections} == counts
        assert path.stat().st_size < 3_000_000


def test_committed_stage_1_bag_is_what_the_committed_command_writes(tmp_path) -> None:
    assert cli.main(["sim", "kth", "--stage", "1", "--out", str(tmp_path / "s1.bag")]) == 0
    assert (tmp_path / "s1.bag").read_bytes() == (BAGS / "stage_1.bag").read_bytes()
