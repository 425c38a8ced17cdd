"""The Berkeley recordings in their ROS 2 Humble form: rosbag2 storages, offered QoS, the Burger's
TF tree, the LDS-02 and its driver, the committed bags of bags/berkeley_ros2/."""

from __future__ import annotations

import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from ruamel.yaml import YAML  # rosbags' YAML library; the kit has no other yet

from occugrid import bags, cli
from occugrid.errors import SimError
from occugrid.sim import lds02, record_berkeley
from occugrid.sim.record_berkeley import BERKELEY_SEED, BERKELEY_TOPICS

ROOT = Path(__file__).resolve().parent.parent
BAGS = ROOT / "bags" / "berkeley_ros2"
MS = 1_000_000


@pytest.fixture(scope="module")
def scenario() -> record_berkeley.Scenario:
    return record_berkeley.berkeley_scenario(BERKELEY_SEED)


def record(tmp: Path, name: str, scenario, storage: str, *, lidar: str = "lds01", duration=3.0):
    return record_berkeley.record_berkeley_bag(
        BERKELEY_SEED,
        tmp / name,
        storage,  # type: ignore[arg-type]
        duration=duration,
        scenario=scenario,
        ros=2,
        lidar=lidar,  # type: ignore[arg-type]
    ).path


def offered(path: Path) -> dict[str, tuple[QosHistory, int, QosReliability, QosDurability]]:
    out = {}
    for topic, (profile,) in bags.offered_qos(path).items():
        out[topic] = (profile.history, profile.depth, profile.reliability, profile.durability)
    return out


def assert_same_messages(a: list[bags.BagMessage], b: list[bags.BagMessage]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert (x.topic, x.timestamp, x.msgtype) == (y.topic, y.timestamp, y.msgtype)
        assert nan_safe(x.msg) == nan_safe(y.msg)


def nan_safe(msg):
    """The message with NaN ranges and intensities as None: NaN != NaN would fail every compare."""
    for field in ("ranges", "intensities"):
        if hasattr(msg, field):
            setattr(msg, field, [None if math.isnan(v) else v for v in getattr(msg, field)])
    return msg


# -- storages and QoS -----------------------------------------------------------------------------


@pytest.mark.parametrize("lidar", ["lds01", "lds02"])
def test_sqlite3_and_mcap_recordings_of_one_drive_hold_the_same_messages(
    tmp_path, scenario, lidar
) -> None:
    db3 = record(tmp_path, "a", scenario, "sqlite3", lidar=lidar)
    mcap = record(tmp_path, "b", scenario, "mcap", lidar=lidar)
    assert [p.name for p in sorted(db3.iterdir())] == ["a.db3", "metadata.yaml"]
    assert [p.name for p in sorted(mcap.iterdir())] == ["b.mcap", "metadata.yaml"]
    assert bags.topics(db3) == bags.topics(mcap) == BERKELEY_TOPICS
    a, b = list(bags.read_messages(db3)), list(bags.read_messages(mcap))
    scans = 15 if lidar == "lds01" else 18
    assert len(a) == 1 + scans + 90 + 90 + 30
    assert_same_messages(a, b)


def test_ros2_topics_carry_the_profiles_humble_publishers_offer(tmp_path, scenario) -> None:
    for storage in ("sqlite3", "mcap"):
        path = record(tmp_path, storage, scenario, storage, duration=1.0)
        keep_last, reliable, best_effort = (
            QosHistory.KEEP_LAST,
            QosReliability.RELIABLE,
            QosReliability.BEST_EFFORT,
        )
        volatile, transient_local = QosDurability.VOLATILE, QosDurability.TRANSIENT_LOCAL
        assert offered(path) == {
            "/scan": (keep_last, 5, best_effort, volatile),
            "/tf_static": (keep_last, 1, reliable, transient_local),
            "/tf": (keep_last, 100, reliable, volatile),
            "/odom": (keep_last, 10, reliable, volatile),
            "/ground_truth": (keep_last, 10, reliable, volatile),
        }
    meta = YAML(typ="safe").load(tmp_path / "sqlite3" / "metadata.yaml")
    info = meta["rosbag2_bagfile_information"]
    assert (info["version"], info["storage_identifier"]) == (8, "sqlite3")
    # Humble's form: each topic's profiles are one YAML string
    assert all(
        isinstance(t["topic_metadata"]["offered_qos_profiles"], str)
        for t in info["topics_with_message_count"]
    )


def test_ros1_lab_mcap_keeps_recording_without_profiles_but_tf_static(tmp_path, scenario) -> None:
    path = record_berkeley.record_berkeley_bag(
        BERKELEY_SEED, tmp_path / "m", "mcap", duration=1.0, scenario=scenario
    ).path
    profiles = bags.offered_qos(path)
    assert [t for t, p in profiles.items() if p] == ["/tf_static"]
    assert profiles["/tf_static"] == (bags.TF_STATIC_QOS,)
    ros1 = record_berkeley.record_berkeley_bag(
        BERKELEY_SEED, tmp_path / "m.bag", duration=1.0, scenario=scenario
    ).path
    assert set(bags.offered_qos(ros1).values()) == {()}


def humble_layout(path: Path) -> None:
    """Rewrite a rosbags-written sqlite3 bag as Humble writes one: schema 3 (no message
    definitions, no type hashes), metadata version 5."""
    with sqlite3.connect(path / f"{path.name}.db3") as db:
        db.execute("DROP TABLE message_definitions")
        db.execute("ALTER TABLE topics DROP COLUMN type_description_hash")
        db.execute("UPDATE schema SET schema_version = 3, ros_distro = 'humble'")
    yaml = YAML(typ="safe")
    meta = yaml.load(path / "metadata.yaml")
    info = meta["rosbag2_bagfile_information"]
    info["version"], info["ros_distro"] = 5, "humble"
    for topic in info["topics_with_message_count"]:
        del topic["topic_metadata"]["type_description_hash"]
    yaml.dump(meta, path / "metadata.yaml")


def test_humble_sqlite3_bag_without_message_definitions_reads(tmp_path, scenario) -> None:
    path = record(tmp_path, "humble", scenario, "sqlite3", duration=1.0)
    want = list(bags.read_messages(path))
    humble_layout(path)
    with sqlite3.connect(path / "humble.db3") as db:
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert "message_definitions" not in tables
    got = list(bags.read_messages(path))
    assert got[0].topic == "/tf_static" and len(got) == 1 + 5 + 30 + 30 + 10
    assert_same_messages(got, want)


def test_writer_names_the_formats_it_writes(tmp_path) -> None:
    with pytest.raises(bags.BagError, match="use 'ros1', 'mcap' or 'sqlite3'"):
        bags.write_bag(tmp_path / "x", [], "db3")  # type: ignore[arg-type]


# -- what a ROS 2 recording holds -----------------------------------------------------------------


def test_ros2_lds01_recording_equals_the_ros1_one_but_header_seq(tmp_path, scenario) -> None:
    ros1 = record_berkeley.record_berkeley_bag(
        BERKELEY_SEED, tmp_path / "a.bag", duration=2.0, scenario=scenario
    ).path
    ros2 = record(tmp_path, "a", scenario, "sqlite3", duration=2.0)
    a, b = list(bags.read_messages(ros1)), list(bags.read_messages(ros2))
    for m in a:
        if hasattr(m.msg, "header"):
            m.msg.header.seq = 0
        for t in getattr(m.msg, "transforms", []):
            t.header.seq = 0
    assert_same_messages(a, b)


def test_ros2_tf_tree_is_the_humble_bringups(tmp_path, scenario) -> None:
    path = record(tmp_path, "tf", scenario, "mcap", duration=1.0)
    messages = list(bags.read_messages(path, ["/tf", "/tf_static"]))
    assert messages[0].topic == "/tf_static"
    static = [
        (t.header.frame_id, t.child_frame_id, t.transform.translation.z)
        for t in messages[0].msg.transforms
    ]
    assert static == [("base_footprint", "base_link", 0.010), ("base_link", "base_scan", 0.172)]
    dynamic = {
        (t.header.frame_id, t.child_frame_id) for m in messages[1:] for t in m.msg.transforms
    }
    assert dynamic == {("odom", "base_footprint")}
    assert [m.topic for m in messages].count("/tf_static") == 1


def test_lds02_needs_ros2_and_ros2_needs_a_rosbag2(tmp_path, scenario) -> None:
    with pytest.raises(SimError, match="LDS-02 is recorded as the ROS 2 ld08_driver"):
        record_berkeley.record_berkeley_bag(
            BERKELEY_SEED, tmp_path / "x.bag", duration=1.0, scenario=scenario, lidar="lds02"
        )
    with pytest.raises(SimError, match="give the storage, sqlite3 or mcap"):
        record_berkeley.record_berkeley_bag(
            BERKELEY_SEED, tmp_path / "y.bag", duration=1.0, scenario=scenario, ros=2
        )
    assert not (tmp_path / "x.bag").exists() and not (tmp_path / "y.bag").exists()


# -- the LDS-02 -----------------------------------------------------------------------------------


def test_ld08_driver_bins_points_keeps_the_nearest_leaves_nan_and_writes_zero_as_0() -> None:
    # speed 2300 deg/s: beams one degree wide (in the driver's radians)
    frame = lds02.Frame(2300.0, 0, 0, float(lds02.to_radian(1.0)), 0, 0.2, 0.0, 100.0, "b", 0.0)
    # clockwise readings; the driver turns them counter-clockwise (360 - a) and shifts each by
    # the emitter's offset, 6.0-6.4 degrees at these distances: 16.21, 16.52, 19.41 degrees;
    # the point without a return (345) keeps 15 degrees and becomes the first beam
    reported = np.array([350.0, 349.5, 347.0, 345.0], dtype=np.float32)
    distance = np.array([2000, 1500, 3000, 0])
    confidence = np.array([200, 210, 190, 0])
    done, ranges, intensities = lds02.to_laserscan(frame, reported, distance, confidence)
    assert done.angle_min == float(lds02.to_radian(np.float32(15.0)))
    assert done.angle_max == pytest.approx(math.radians(19.407) * 3.14159 / math.pi, abs=1e-5)
    assert (done.range_min, done.range_max) == (0.0, 100.0)
    # 16.21 and 16.52 share beam 1: the nearer (1.5 m, its offset-corrected 1514 mm) stays;
    # nothing falls into beams 2 and 3
    f32 = np.float32
    assert np.array_equal(
        ranges, np.array([0.0, f32(1.514), np.nan, np.nan, f32(3.024)], dtype=f32), equal_nan=True
    )
    assert np.array_equal(
        intensities, np.array([0, 210, np.nan, np.nan, 190], dtype=f32), equal_nan=True
    )


def test_lds02_scans_have_the_driver_geometry_and_vary_with_the_spin(tmp_path, scenario) -> None:
    path = record(tmp_path, "l2", scenario, "mcap", lidar="lds02", duration=10.0)
    scans = [m.msg for m in bags.read_messages(path, ["/scan"])]
    assert len(scans) == 60
    counts = {len(s.ranges) for s in scans}
    assert len(counts) > 3 and min(counts) >= 370 and max(counts) <= 395
    for s in scans:
        beams = math.ceil(np.float32(s.angle_max - s.angle_min) / np.float32(s.angle_increment))
        assert len(s.ranges) == len(s.intensities) == beams
        rate = 1.0 / s.scan_time
        assert 5.8 < rate < 6.2
        assert abs(len(s.ranges) - 2300 / rate) < 2  # about 2300 / rate beams
        assert (s.range_min, s.range_max, s.header.frame_id) == (0.0, 100.0, "base_scan")
        assert 0.0 < s.angle_min < 0.02 and 6.25 < s.angle_max < 6.29
    ranges = np.concatenate([np.array(s.ranges) for s in scans])
    assert 0.01 < np.isnan(ranges).mean() < 0.05
    measured = ranges[~np.isnan(ranges) & (ranges > 0)]
    assert measured.min() > 0.16 and measured.max() < 8.1
    stamps = np.array([s.header.stamp.to_nsec() for s in scans])
    assert np.diff(stamps).min() > 150 * MS and np.diff(stamps).max() < 185 * MS


def test_lds02_beams_agree_with_the_room_as_the_lab_reads_them(scenario) -> None:
    from occugrid.sim import laser  # noqa: PLC0415

    records = record_berkeley.berkeley_records(scenario, 5.0, lidar="lds02")
    start = record_berkeley.berkeley_schedule(BERKELEY_SEED, 5.0).start_ns
    errors = []
    for _, _, scan in (r for r in records if r[0] == "/scan"):
        pose = scenario.drive.sample(np.array([(scan.header.stamp.to_nsec() - start) / 1e9]))
        ox, _, _ = laser.LDS_01.offset
        origin = np.array(
            [pose.x[0] + ox * np.cos(pose.yaw[0]), pose.y[0] + ox * np.sin(pose.yaw[0])]
        )
        r = np.array(scan.ranges, dtype=float)
        angles = scan.angle_min + np.arange(len(r)) * scan.angle_increment + pose.yaw[0]
        hit = ~np.isnan(r) & (r > 0)
        errors.append(np.abs(r - laser.cast(origin, angles, scenario.world))[hit])
    errors = np.concatenate(errors)
    # noise (1 cm, 1 %) and the driver's binning (a beam up to one increment off its point)
    assert np.median(errors) < 0.03 and np.percentile(errors, 90) < 0.1


def test_lds02_recording_is_deterministic_and_prefix_stable(tmp_path, scenario) -> None:
    a = record(tmp_path, "x", scenario, "mcap", lidar="lds02", duration=2.0)
    (tmp_path / "again").mkdir()
    b = record(tmp_path / "again", "x", scenario, "mcap", lidar="lds02", duration=2.0)
    assert (a / "x.mcap").read_bytes() == (b / "x.mcap").read_bytes()
    short = [r for r in record_berkeley.berkeley_records(scenario, 2.0, lidar="lds02")]
    longer = record_berkeley.berkeley_records(scenario, 3.0, lidar="lds02")
    first = [nan_safe(r[2]) for r in short if r[0] == "/scan"]
    assert first == [nan_safe(r[2]) for r in longer if r[0] == "/scan"][: len(first)]


# -- the command and the committed bags -----------------------------------------------------------


def test_sim_berkeley_ros2_command_reports_the_lidar_and_refuses_mixed_flags(
    tmp_path, capsys
) -> None:
    out = tmp_path / "l2"
    argv = ["sim", "berkeley", "--ros", "2", "--lidar", "lds02", "--duration", "2"]
    assert cli.main([*argv, "--storage", "mcap", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out} (lab_room, seed 30, 2.0 s, drift 1, LDS-02," in printed
    assert "/scan          sensor_msgs/msg/LaserScan      12 messages" in printed
    assert (out / "l2.mcap").exists()
    assert (
        cli.main(["sim", "berkeley", "--ros", "2", "--duration", "1", "--out", str(tmp_path / "d")])
        == 0
    )
    assert (tmp_path / "d" / "d.db3").exists()  # sqlite3 unless told
    capsys.readouterr()
    for extra, error in (
        (["--lidar", "lds02"], "--lidar is for ROS 2 recordings: add --ros 2"),
        (["--storage", "mcap"], "--storage is for ROS 2 recordings: add --ros 2"),
        (["--ros", "2", "--format", "mcap"], "with --ros 2 give --storage sqlite3|mcap"),
        (["--ros", "2", "--hidden", "2"], "--hidden records ROS 1 bags"),
        (["--ros", "2", "--all", "--lidar", "lds02"], "drop --lidar"),
    ):
        assert cli.main(["sim", "berkeley", *extra, "--out", str(tmp_path / "e")]) == 2
        err = capsys.readouterr().err
        assert error in err and err.count("\n") == 1
    assert not (tmp_path / "e").exists()


COMMITTED = {"/scan": 517, "/odom": 3101, "/tf": 3101, "/tf_static": 1, "/ground_truth": 1034}


def test_committed_ros2_bags_have_the_lab_topics_counts_and_sizes() -> None:
    assert sorted(p.name for p in BAGS.iterdir()) == [
        "README.md",
        "lab_room",
        "lab_room.png",
        "lab_room_lds02_mcap",
        "lab_room_mcap",
        "lab_room_nodrift",
        "lab_room_nodrift.png",
    ]
    for name, storage, _, lidar in record_berkeley.ROS2_BAGS:
        path = BAGS / name
        with AnyReader([path]) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == COMMITTED | ({"/scan": 621} if lidar == "lds02" else {})
        (data,) = [p for p in path.iterdir() if p.name != "metadata.yaml"]
        assert data.name == f"{name}.{'db3' if storage == 'sqlite3' else 'mcap'}"
        assert sum(p.stat().st_size for p in path.iterdir()) < 7_000_000


def test_committed_lds01_ros2_bags_hold_the_ros1_bags_messages() -> None:
    for ros2, ros1 in (
        ("lab_room_mcap", "lab_room.bag"),
        ("lab_room_nodrift", "lab_room_nodrift.bag"),
    ):
        topics = ["/scan", "/tf_static", "/ground_truth"]
        a = list(bags.read_messages(ROOT / "bags" / "berkeley" / ros1, topics))
        for m in a:
            if hasattr(m.msg, "header"):
                m.msg.header.seq = 0
            for t in getattr(m.msg, "transforms", []):
                t.header.seq = 0
        assert_same_messages(a, list(bags.read_messages(BAGS / ros2, topics)))


def test_committed_lds02_bag_census() -> None:
    scans = [m.msg for m in bags.read_messages(BAGS / "lab_room_lds02_mcap", ["/scan"])]
    counts = np.array([len(s.ranges) for s in scans])
    ranges = np.concatenate([np.array(s.ranges) for s in scans])
    assert (len(scans), counts.min(), counts.max(), counts.sum()) == (621, 376, 392, len(ranges))
    assert (int(np.isnan(ranges).sum()), int((ranges == 0.0).sum())) == (6536, 327)
    assert {(s.range_min, s.range_max) for s in scans} == {(0.0, 100.0)}


def test_committed_ros2_bags_are_what_the_committed_commands_write(tmp_path) -> None:
    out = tmp_path / "lab_room_lds02_mcap"
    argv = ["sim", "berkeley", "--ros", "2", "--storage", "mcap", "--lidar", "lds02"]
    assert cli.main([*argv, "--out", str(out)]) == 0
    for name in ("lab_room_lds02_mcap.mcap", "metadata.yaml"):
        assert (out / name).read_bytes() == (BAGS / out.name / name).read_bytes()
    out = tmp_path / "lab_room"
    assert cli.main(["sim", "berkeley", "--ros", "2", "--out", str(out)]) == 0
    # an sqlite3 file's bytes name the SQLite library that wrote it: compare what it holds
    assert (out / "metadata.yaml").read_bytes() == (
        BAGS / "lab_room" / "metadata.yaml"
    ).read_bytes()
    assert_same_messages(list(bags.read_messages(out)), list(bags.read_messages(BAGS / "lab_room")))
