"""What robots record, replayed by the ROS1 runners: each oddity of a real recording on a small
bag that reproduces it, the map compared with the map of the same drive recorded the kit's way."""

from __future__ import annotations

import copy
import json
import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from occugrid import bags
from occugrid.assignments.berkeley import BerkeleyRun, run_berkeley
from occugrid.assignments.berkeley_ros2 import run_berkeley_ros2
from occugrid.assignments.kth import KthRun, run_kth
from occugrid.cli import main
from occugrid.errors import BagError
from occugrid.msgs import TFMessage, Time
from occugrid.recording import TfTree, scan_problem
from occugrid.sim.messages import transform
from tests import real_bags
from tests.real_bags import EPOCH, NEATO_ACCEL, REAL_DATA, SEC, drive, laser_scan, write_ros1

ROOT = Path(__file__).resolve().parents[1]
BERKELEY = ROOT / "reference_solution" / "berkeley" / "mapping"
BERKELEY_ROS2 = ROOT / "reference_solution" / "berkeley_ros2" / "mapping"
KTH = ROOT / "reference_solution" / "kth" / "mapping.py"
# every ray, the laser's frame, 0.1 m voxels over the room
ONE = {"random_downsample": "1.0", "sensor_frame": "base_scan", "x_num": "50", "y_num": "50"}
ONE |= {"x_min": "-2.5", "x_max": "2.5", "y_min": "-2.5", "y_max": "2.5"}


def berkeley(path: Path, **overrides: str) -> BerkeleyRun:
    return run_berkeley(path, BERKELEY, overrides=ONE | overrides)


def kth(path: Path) -> KthRun:
    return run_kth(path, KTH)


@pytest.fixture(scope="module")
def plain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The drive as the kit records it: /tf_static, epoch stamps, 360 beams, no-return 0.0."""
    return write_ros1(tmp_path_factory.mktemp("plain") / "plain.bag", drive())


@pytest.fixture(scope="module")
def plain_berkeley(plain: Path) -> BerkeleyRun:
    return berkeley(plain)


@pytest.fixture(scope="module")
def plain_kth(plain: Path) -> KthRun:
    return kth(plain)


def test_the_plain_drive_maps_in_both_runners(plain_berkeley, plain_kth) -> None:
    assert plain_berkeley.scans == 10 and plain_kth.scans == 10
    assert real_bags.counts(plain_berkeley.grid) == (179, 1532)
    assert int((plain_kth.grid == -2).sum()) == 1015 and int((plain_kth.grid == 0).sum()) == 24255
    assert plain_berkeley.replay.lines() == []
    assert plain_kth.replay.lines() == []


# -- item 1: what a bag holds beside what a run needs ---------------------------------------------


def test_a_custom_message_type_is_skipped_and_the_neato_bag_maps(
    tmp_path, plain_berkeley, plain_kth
) -> None:
    path = write_ros1(tmp_path / "neato.bag", neato_records())
    assert bags.topics(path)["/accel"] == NEATO_ACCEL
    out = tmp_path / "out"
    argv = ["run", "berkeley", str(path), "--solution", str(BERKELEY), "--out", str(out)]
    assert main([*argv, *(f"{k}:={v}" for k, v in ONE.items())]) == 0
    assert np.array_equal(np.load(out / "map.npy"), plain_berkeley.grid)
    stats = json.loads((out / "stats.json").read_text())
    assert stats["replay"]["skipped_topics"] == {"/accel": {"type": NEATO_ACCEL, "messages": 13}}
    log = (out / "node.log").read_text().splitlines()
    assert log[0] == (
        "[REPLAY] skipped topic /accel (neato_node/msg/Accel, 13 messages): not a type the labs use"
    )
    assert np.array_equal(kth(path).grid, plain_kth.grid)


def neato_records() -> list:
    records = drive()
    records += [("/accel", t + 5, real_bags.neato_accel(t)) for _, t, _ in records[1::10]]
    return sorted(records, key=lambda r: r[1])


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bags_of_both_storages_with_a_custom_type_map(
    tmp_path, plain_berkeley, storage
) -> None:
    path = real_bags.write_ros2(tmp_path / "neato", neato_records(), storage)
    run = berkeley(path)
    assert np.array_equal(run.grid, plain_berkeley.grid)
    assert run.replay.skipped_topics == {"/accel": (NEATO_ACCEL, 13)}


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_the_ros2_lab_maps_a_bag_with_a_custom_type_and_reports_it_in_node_log(
    tmp_path, plain_berkeley, storage
) -> None:
    path = real_bags.write_ros2(tmp_path / "neato", neato_records(), storage)
    run = run_berkeley_ros2(path, BERKELEY_ROS2, overrides=ONE)
    assert np.array_equal(run.grid, plain_berkeley.grid)
    assert run.stats()["replay"]["skipped_topics"] == {
        "/accel": {"type": NEATO_ACCEL, "messages": 13}
    }
    assert run.log_text().splitlines()[0] == (
        "[REPLAY] skipped topic /accel (neato_node/msg/Accel, 13 messages): not a type the labs use"
    )


@pytest.mark.parametrize("removed", ["all", "sensor_msgs/msg/LaserScan"])
def test_a_humble_sqlite3_bag_without_definitions_uses_the_humble_types(
    tmp_path, plain_berkeley, removed
) -> None:
    path = real_bags.write_ros2(tmp_path / "humble", neato_records())
    with sqlite3.connect(next(path.glob("*.db3"))) as db:  # Humble's bags carry none
        where = "" if removed == "all" else f" WHERE topic_type = '{removed}'"
        db.execute(f"DELETE FROM message_definitions{where}")
    run = berkeley(path)
    assert np.array_equal(run.grid, plain_berkeley.grid)
    assert run.replay.skipped_topics == {"/accel": (NEATO_ACCEL, 13)}


def test_tf_under_its_pre_hydro_name_is_read_as_tf2(tmp_path, plain_berkeley) -> None:
    path = write_ros1(tmp_path / "old.bag", real_bags.with_old_tf_name(drive()))
    assert bags.topics(path)["/tf"] == "tf2_msgs/msg/TFMessage"
    assert np.array_equal(berkeley(path).grid, plain_berkeley.grid)


def test_a_scan_whose_header_is_a_box_turtle_roslib_header(tmp_path, plain_berkeley) -> None:
    path = write_ros1(tmp_path / "2010.bag", drive(), real_bags.OLD_STORE)
    scan = next(bags.read_messages(path, ["/scan"])).msg
    assert type(scan.header).__name__ == "Header" and scan.header.frame_id == "base_scan"
    assert np.array_equal(berkeley(path).grid, plain_berkeley.grid)


def test_a_ros1_bag_of_an_older_format_says_what_to_do(tmp_path) -> None:
    old = tmp_path / "boxturtle.bag"
    old.write_bytes(b"#ROSBAG V1.2\n" + bytes(100))
    with pytest.raises(BagError) as caught:
        bags.topics(old)
    assert str(caught.value) == (
        f"{old}: a ROS1 bag of format V1.2; occugrid reads format V2.0 (ROS C Turtle and later): "
        "play it in ROS1 and record it again with `rosbag record`"
    )


def test_a_file_that_is_no_bag_is_one_line_and_exit_2(tmp_path, capsys) -> None:
    assert main(["run", "kth", str(ROOT / "README.md"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"occugrid: error: {ROOT / 'README.md'}: not a bag (a ROS1 bag is a .bag file, a ROS2 bag "
        "a folder with metadata.yaml, or its .mcap file)\n"
    )
    assert not (tmp_path / "o").exists()


def test_a_bag_without_its_index_says_rosbag_reindex(tmp_path, plain) -> None:
    data = bytearray(plain.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at : at + 8] = bytes(8)  # what a recording cut off before rosbag wrote the index has
    broken = tmp_path / "cut.bag"
    broken.write_bytes(bytes(data))
    with pytest.raises(BagError) as caught:
        bags.topics(broken)
    assert str(caught.value) == (
        f"{broken}: the bag's index is broken (Bag is not indexed, reindex before reading.); "
        f"repair it with `rosbag reindex {broken}` (ROS1; it keeps the original as .orig.bag), "
        "then run again"
    )


def test_the_real_broken_index_bag_is_read_and_says_what_a_run_lacks(capsys, tmp_path) -> None:
    bag = REAL_DATA / "broken_index" / "laser_scan_matcher_demo.bag"
    if not bag.is_file():
        pytest.skip(f"{bag} is absent (real recordings live in ../shared beside the project)")
    copy = real_bags.with_broken_index(bag, tmp_path / "demo.bag")  # broken twice over
    for broken in (bag, copy):
        assert bags.message_counts(broken) == {"/scan": 360}
        assert main(["run", "berkeley", str(broken), "--out", str(tmp_path / "o")]) == 2
        assert capsys.readouterr().err == (
            f"occugrid: error: {broken}: topic /tf is missing (the node needs it); the bag has: "
            "/scan (sensor_msgs/msg/LaserScan)\n"
        )
    assert not (tmp_path / "o").exists()


def broken_note(bag: Path, chunks: int, messages: int) -> str:
    return (
        "the bag's index is broken (its index records are inconsistent): read with the index "
        f"rebuilt from its {chunks} chunks ({messages} messages), as `rosbag reindex` does; the "
        f"file is unchanged (`rosbag reindex {bag}` repairs it)"
    )


def test_runs_read_a_bag_whose_index_is_broken_and_say_what_was_rebuilt(
    tmp_path, capsys, plain, plain_berkeley, plain_kth
) -> None:
    broken = real_bags.with_broken_index(plain, tmp_path / "broken.bag")
    note = broken_note(broken, 1, 131)
    assert bags.broken_index(broken) == note and bags.broken_index(plain) is None
    out = tmp_path / "kth"
    assert main(["run", "kth", str(broken), "--solution", str(KTH), "--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == f"replay: {note}"
    assert printed[1].startswith(f"{broken}: 10 scans (0 skipped: no /odom within 0.01 s), ")
    assert np.array_equal(np.load(out / "map.npy"), plain_kth.grid)
    assert json.loads((out / "stats.json").read_text())["replay"]["broken_index"] == note
    out = tmp_path / "berkeley"
    argv = ["run", "berkeley", str(broken), "--solution", str(BERKELEY), "--out", str(out)]
    assert main([*argv, *(f"{k}:={v}" for k, v in ONE.items())]) == 0
    assert np.array_equal(np.load(out / "map.npy"), plain_berkeley.grid)
    assert (out / "node.log").read_text().splitlines()[0] == f"[REPLAY] {note}"
    stats = json.loads((out / "stats.json").read_text())
    assert stats["scans"] == 10 and stats["replay"]["broken_index"] == note
    ros2 = run_berkeley_ros2(broken, BERKELEY_ROS2, overrides=ONE)
    assert ros2.replay.broken_index == note and ros2.scans == 10


@pytest.mark.slow
def test_grading_reads_a_kit_bag_whose_index_is_broken(tmp_path, capsys) -> None:
    broken = real_bags.with_broken_index(ROOT / "bags" / "kth" / "stage_1.bag", tmp_path / "s.bag")
    assert bags.broken_index(broken) == broken_note(broken, 3, 4195)
    out = tmp_path / "graded"
    argv = ["grade", "kth", str(KTH), "--bags", str(broken), "--out", str(out)]
    assert main(argv) == 0
    assert "grade C" in capsys.readouterr().out
    assert json.loads((out / "results.json").read_text())["extra_data"]["grade"] == "C"


# -- item 3: each oddity of a real recording ----------------------------------------------------


def edit_tf(records, edit):
    """The records with `edit(parent, child) -> (parent, child)` applied to every transform."""
    out = copy.deepcopy(records)
    for topic, _, msg in out:
        if topic in ("/tf", "/tf_static"):
            for t in msg.transforms:
                t.header.frame_id, t.child_frame_id = edit(t.header.frame_id, t.child_frame_id)
    return out


def test_fixed_links_on_tf_instead_of_tf_static(tmp_path, plain_berkeley) -> None:
    records = drive()
    static = records.pop(0)[2].transforms
    for topic, _, msg in records:
        if topic == "/tf":
            for link in copy.deepcopy(static):
                link.header.stamp = msg.transforms[0].header.stamp
                msg.transforms.append(link)
    run = berkeley(write_ros1(tmp_path / "fixed_on_tf.bag", records))
    assert np.array_equal(run.grid, plain_berkeley.grid)
    assert run.replay.tf_conflicts == [
        "fixed links sent on /tf, not /tf_static (tf2 treats them as moving): "
        "base_footprint -> base_link, base_link -> base_scan"
    ]


def test_a_first_tf_seconds_older_than_the_bag(tmp_path, plain_berkeley) -> None:
    records = drive()
    first = next(r for r in records if r[0] == "/tf")
    old = copy.deepcopy(first[2])
    old.transforms[0].header.stamp = Time(0, old.transforms[0].header.stamp.to_nsec() - 5 * SEC)
    records.insert(1, ("/tf", EPOCH, old))
    run = berkeley(write_ros1(tmp_path / "old_tf.bag", records))
    assert np.array_equal(run.grid, plain_berkeley.grid)


def test_scans_stamped_after_the_last_tf_are_counted(tmp_path) -> None:
    records = drive()
    tf_times = [t for topic, t, _ in records if topic == "/tf"]
    cut = tf_times[-20]  # the TF stops 20 odometry steps before the end: 3 scans after it
    records = [r for r in records if r[0] != "/tf" or r[1] <= cut]
    run = berkeley(write_ros1(tmp_path / "tf_stops.bag", records))
    assert run.scans == 10
    assert run.replay.scans_after_last_tf == 3
    assert run.stats()["replay"]["scans_after_last_tf"] == 3
    assert run.log_text().splitlines()[0] == (
        f"[REPLAY] 3 scans are stamped after the last /tf transform (at {cut / 1e9:.6f} s): a "
        "lookup at time 0 gives them the last pose; one at the scan's stamp would raise tf2's "
        "ExtrapolationException"
    )


@pytest.mark.parametrize(
    "mount", [(0.0, 0.0, math.pi), (0.0, 0.0, math.pi / 2), (0.12, -0.05, -math.pi / 2)]
)
def test_a_laser_mounted_rotated_or_offset_maps_through_its_frame(
    tmp_path, plain_berkeley, mount
) -> None:
    # the laser drives the same path; the base carries it rotated or offset
    run = berkeley(write_ros1(tmp_path / "mounted.bag", drive(mount=mount)))
    assert np.array_equal(run.grid, plain_berkeley.grid)


def test_a_rotated_laser_looked_up_as_base_link_gives_another_map(tmp_path, plain_berkeley):
    run = berkeley(write_ros1(tmp_path / "yaw_pi.bag", drive(mount=(0, 0, math.pi))),
                   sensor_frame="base_link")  # fmt: skip
    assert not np.array_equal(run.grid, plain_berkeley.grid)


@pytest.mark.parametrize("no_return", [math.inf, math.nan, 4.2])
def test_every_kind_of_no_return_maps_as_the_lds01s_zero(
    tmp_path, plain_berkeley, plain_kth, no_return
) -> None:
    records = copy.deepcopy(drive())
    for topic, _, msg in records:
        if topic == "/scan":
            msg.ranges = [no_return if r == 0.0 else r for r in msg.ranges]
    path = write_ros1(tmp_path / "no_return.bag", records)
    run = berkeley(path)
    assert np.array_equal(run.grid, plain_berkeley.grid)
    assert np.array_equal(kth(path).grid, plain_kth.grid)
    census = run.stats()["replay"]["no_returns"]["/scan"]
    zero = plain_berkeley.stats()["replay"]["no_returns"]["/scan"]["zero"]
    assert zero == 26
    kind = {math.inf: "inf", 4.2: "above_range_max"}.get(no_return, "nan")
    assert census[kind] == zero and census["valid"] == 3600 - zero


def test_361_beams_over_a_turn_overlap_and_map_the_last_direction_twice(tmp_path) -> None:
    def scans(beams):
        def make(stamp, sensor):
            return laser_scan(stamp, sensor, beams=beams, angle_min=-math.pi,
                              angle_increment=2 * math.pi / 360)  # fmt: skip

        return drive(scan=make)

    full = write_ros1(tmp_path / "361.bag", scans(361))
    once = write_ros1(tmp_path / "360.bag", scans(360))
    # the DD2410 cell values do not add up; the lab's log-odds do: the last beam, at +pi where
    # the first is at -pi, updates that ray's voxels a second time
    assert np.array_equal(kth(full).grid, kth(once).grid)
    assert int((berkeley(full).grid != berkeley(once).grid).sum()) == 2


def test_a_malformed_scan_is_skipped_counted_and_named(tmp_path, plain_kth) -> None:
    records = drive()
    scans = [r for r in records if r[0] == "/scan"]
    bad = scans[4][2]
    bad.ranges = bad.ranges[:10]
    path = write_ros1(tmp_path / "malformed.bag", records)
    without = write_ros1(tmp_path / "without.bag", [r for r in records if r is not scans[4]])
    run = berkeley(path)
    assert run.scans == 9
    assert np.array_equal(run.grid, berkeley(without).grid)
    stamp = bad.header.stamp.to_nsec()
    line = (
        f"skipped scan 4 on /scan (stamp {stamp / 1e9:.6f}): it has 10 ranges, but its angles "
        "(0.0000 to 6.2657 rad by 0.017453) make 360 beams"
    )
    assert run.log_text().splitlines()[0] == f"[REPLAY] {line}"
    assert run.stats()["replay"]["malformed_scans"] == 1
    mapped = kth(path)
    assert mapped.scans == 9 and mapped.replay.lines() == [line]
    assert np.array_equal(mapped.grid, kth(without).grid)


def test_frame_ids_with_a_leading_slash(tmp_path, plain_berkeley) -> None:
    records = edit_tf(drive(), lambda p, c: (f"/{p}", f"/{c}"))
    for topic, _, msg in records:
        if topic == "/scan":
            msg.header.frame_id = "/base_scan"
    run = berkeley(write_ros1(tmp_path / "slash.bag", records))
    assert np.array_equal(run.grid, plain_berkeley.grid)
    assert run.replay.tf_conflicts == [
        "frame ids with a leading '/' (/base_footprint, /base_link, /base_scan, /odom): tf2 "
        "strips it; name the frames without it"
    ]


def test_a_frame_with_two_parents_is_reported_and_the_latest_parent_used(
    tmp_path, plain_berkeley
) -> None:
    records = drive()
    stray = transform(0, EPOCH, "map", "base_footprint", translation=(3.0, 3.0, 0.0))
    records.insert(1, ("/tf", EPOCH, TFMessage(transforms=[stray])))
    run = berkeley(write_ros1(tmp_path / "two_parents.bag", records))
    assert np.array_equal(run.grid, plain_berkeley.grid)
    assert run.replay.tf_conflicts == [
        "frame base_footprint has 2 parents: map (1 transforms), odom (60 transforms); tf2 uses "
        "the parent of the transform nearest the time looked up (the latest for time 0)"
    ]


def test_stamps_that_are_not_epoch_time(tmp_path, plain_berkeley, plain_kth) -> None:
    # a robot whose clock counts from its boot: header stamps 3 s, record times epoch
    path = write_ros1(tmp_path / "boot_clock.bag", drive(stamp_offset_ns=3 * SEC - EPOCH))
    assert np.array_equal(berkeley(path).grid, plain_berkeley.grid)
    assert np.array_equal(kth(path).grid, plain_kth.grid)


def test_base_link_and_base_footprint_as_siblings(tmp_path, plain_berkeley) -> None:
    records = drive()
    records[0][2].transforms.pop(0)  # no base_footprint -> base_link: odom -> base_link instead
    for topic, _, msg in records:
        if topic == "/tf":
            base = copy.deepcopy(msg.transforms[0])
            base.child_frame_id = "base_link"
            msg.transforms.append(base)
    run = berkeley(write_ros1(tmp_path / "siblings.bag", records))
    assert np.array_equal(run.grid, plain_berkeley.grid)


def test_a_scan_whose_angle_max_is_one_step_past_its_last_beam_is_sound() -> None:
    scan = laser_scan(EPOCH, (0.0, 0.0, 0.0))
    assert scan_problem(scan) is None
    scan.angle_max = scan.angle_max + 2 * scan.angle_increment  # two beams short of its angles
    assert scan_problem(scan) == (
        "it has 360 ranges, but its angles (0.0000 to 6.3006 rad by 0.017453) make 362 beams"
    )
    scan.angle_increment = 0.0
    assert scan_problem(scan) == (
        "its angles are not usable (angle_min 0.0000, angle_max 6.3006, increment 0)"
    )
    scan.ranges = [1.0]  # one ray, as the targeted tests and the notebook send: sound
    assert scan_problem(scan) is None


def test_a_frame_on_both_tf_topics_is_a_conflict() -> None:
    records = drive()
    link = copy.deepcopy(records[0][2].transforms[1])  # base_link -> base_scan, also on /tf
    records.insert(1, ("/tf", EPOCH, TFMessage(transforms=[link])))
    tree = TfTree.of([bags.BagMessage(t, s, "", m) for t, s, m in records])
    assert tree.conflicts() == ["frames on both /tf and /tf_static: base_scan"]
