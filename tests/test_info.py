"""`occugrid info`: the report on small bags made for each case, and on the real recordings."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from occugrid import bags
from occugrid.assignments.berkeley import run_berkeley
from occugrid.baginfo import describe, scan_points, text_lines
from occugrid.cli import main
from tests import real_bags
from tests.real_bags import EPOCH, REAL_DATA, drive, laser_scan, with_broken_index, write_ros1

ROOT = Path(__file__).resolve().parents[1]
BERKELEY = ROOT / "reference_solution" / "berkeley" / "mapping"


@pytest.fixture(scope="module")
def plain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_ros1(tmp_path_factory.mktemp("info") / "plain.bag", drive())


def test_the_report_of_a_drive(plain: Path, capsys) -> None:
    assert main(["info", str(plain)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1:9] == [
        f"duration:  2.000 s ({EPOCH / 1e9:.3f} .. {EPOCH / 1e9 + 2:.3f})",
        "messages:  131",
        "topics:",
        "  /odom            60 msgs    30.00 Hz  nav_msgs/msg/Odometry",
        "  /scan            10 msgs     5.00 Hz  sensor_msgs/msg/LaserScan",
        "  /tf              60 msgs    30.00 Hz  tf2_msgs/msg/TFMessage",
        "  /tf_static        1 msgs           -  tf2_msgs/msg/TFMessage",
        "tf tree:",
    ]
    assert lines[9] == (
        f"  odom -> base_footprint  dynamic on /tf  60 transforms, stamps {EPOCH / 1e9 + 0.033:.3f}"
        f" .. {EPOCH / 1e9 + 2:.3f}"
    )
    assert lines[10] == (
        f"  base_footprint -> base_link  static  on /tf_static  1 transforms, stamps "
        f"{EPOCH / 1e9:.3f} .. {EPOCH / 1e9:.3f}"
    )
    assert lines[12:17] == [
        "scan /scan (frame base_scan): 10 scans, 5.00 Hz",
        "  360 beams, 0.0000 .. 6.2657 rad by 0.017453 (360 degrees)",
        "  range_min 0.12 m, range_max 3.5 m",
        "  ranges: 3574 of 3600 within the limits; no-returns: 0 inf, 0 NaN, 26 0.0, 0 below "
        "range_min, 0 beyond range_max (largest 3.4879 m)",
        "odometry /odom: odom -> base_footprint, 60 messages, path 1.97 m, x -0.969..0.544, "
        "y -0.491..0.672",
    ]
    assert lines[17:] == [
        "kth: can run",
        "  10 of 10 scans have /odom within 0.01 s",
        "  the robot stays inside the DD2410 map (x -3.75..3.75, y -3.75..3.75 m of odom)",
        f"  occugrid run kth {plain} --out OUT",
        "berkeley: can run",
        "  10 of 10 scans find odom <- base_scan in TF",
        "  the grid covers the sensor's path plus its reach (3.49 m) in 0.05 m voxels",
        f"  occugrid run berkeley {plain} --out OUT sensor_topic:=/scan sensor_frame:=base_scan "
        "fixed_frame:=odom x_min:=-5 x_max:=4 y_min:=-4 y_max:=5 x_num:=180 y_num:=180",
    ]


def test_json_has_every_part(plain: Path, capsys) -> None:
    assert main(["info", str(plain), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["duration"] == 2.0
    odom = report["odometry"][0]
    assert (odom["frame_id"], odom["child_frame_id"], odom["count"]) == (
        "odom",
        "base_footprint",
        60,
    )
    assert odom["path_length"] == 1.974  # the base's arc, 59 steps of odometry
    scan = report["scans"][0]
    assert scan["first_last_overlap"] is False and scan["no_returns"]["zero"] == 26
    assert [(k["parent"], k["child"], k["static"]) for k in report["tf_links"]] == [
        ("odom", "base_footprint", False),
        ("base_footprint", "base_link", True),
        ("base_link", "base_scan", True),
    ]
    berkeley = report["labs"][1]
    assert berkeley["arguments"]["sensor_frame"] == "base_scan"


def test_the_proposed_berkeley_arguments_map_the_bag(plain: Path) -> None:
    verdict = describe(plain).labs[1]
    overrides = verdict.arguments | {"random_downsample": "1.0"}
    run = run_berkeley(plain, BERKELEY, overrides=overrides)
    assert run.grid.shape == (180, 180)
    assert real_bags.counts(run.grid) == (360, 6110)


def test_the_preview_places_a_rotated_laser_through_tf(plain: Path, tmp_path: Path) -> None:
    turned = write_ros1(tmp_path / "yaw_pi.bag", drive(mount=(0.1, 0.0, math.pi)))
    a, path_a, n_a = scan_points(list(bags.read_messages(plain)), "/scan", "odom", "base_scan")
    b, path_b, n_b = scan_points(list(bags.read_messages(turned)), "/scan", "odom", "base_scan")
    assert n_a == n_b == 10 and a.shape == (3574, 2)
    np.testing.assert_allclose(b, a, atol=1e-5)
    np.testing.assert_allclose(path_b, path_a, atol=1e-9)
    png = tmp_path / "preview.png"
    assert main(["info", str(turned), "--preview", str(png)]) == 0
    with Image.open(png) as image:
        pixels = np.asarray(image.convert("RGB"))
    assert ((pixels == (40, 40, 40)).all(axis=2)).sum() > 1000  # the endpoints, drawn dark


def test_a_rotated_laser_is_noted_for_the_dd2410_runner(tmp_path: Path) -> None:
    turned = write_ros1(tmp_path / "yaw_pi.bag", drive(mount=(0.1, 0.0, math.pi)))
    assert describe(turned).labs[0].notes[2] == (
        "TF mounts the laser (base_scan) 0.100 m from base_footprint, turned 180.0 degrees; the "
        "DD2410 runner takes the odometry pose as the laser's, as the course did"
    )


def test_a_full_turn_of_361_beams_is_an_overlap(tmp_path: Path) -> None:
    def make(stamp, sensor):
        return laser_scan(stamp, sensor, beams=361, angle_min=-math.pi,
                          angle_increment=2 * math.pi / 360)  # fmt: skip

    scan = describe(write_ros1(tmp_path / "361.bag", drive(scan=make))).scans[0]
    assert scan.beams == (361, 361) and scan.first_last_overlap
    assert scan.span_degrees == pytest.approx(361.0, abs=1e-3)


def test_conflicts_and_frames_without_a_slash(tmp_path: Path) -> None:
    records = copy.deepcopy(drive())
    for topic, _, msg in records:
        if topic in ("/tf", "/tf_static"):
            for t in msg.transforms:
                t.header.frame_id, t.child_frame_id = (
                    f"/{t.header.frame_id}",
                    f"/{t.child_frame_id}",
                )
        elif topic == "/scan":
            msg.header.frame_id = "/base_scan"
    info = describe(write_ros1(tmp_path / "slash.bag", records))
    assert info.tf_conflicts == [
        "frame ids with a leading '/' (/base_footprint, /base_link, /base_scan, /odom): tf2 "
        "strips it; name the frames without it"
    ]
    assert info.labs[1].arguments["sensor_frame"] == "base_scan"
    assert info.labs[1].arguments["fixed_frame"] == "odom"


def test_a_custom_topic_is_listed_as_skipped(tmp_path: Path) -> None:
    records = drive()
    records.insert(2, ("/accel", EPOCH + 5, real_bags.neato_accel(EPOCH)))
    info = describe(write_ros1(tmp_path / "neato.bag", records))
    accel = next(t for t in info.topics if t.topic == "/accel")
    assert (accel.msgtype, accel.count, accel.read_as) == ("neato_node/msg/Accel", 1, None)
    assert any(line.endswith("(skipped: not a type the labs use)") for line in text_lines(info))


def test_scans_alone_say_what_each_lab_lacks(tmp_path: Path) -> None:
    records = [r for r in drive() if r[0] == "/scan"]
    info = describe(write_ros1(tmp_path / "scans.bag", records))
    assert [(v.lab, v.can_run, v.notes) for v in info.labs] == [
        ("kth", False, ["needs /odom (nav_msgs/msg/Odometry); the bag has none"]),
        ("berkeley", False, ["needs /tf (the node looks its pose up in TF); the bag has none"]),
    ]


def test_a_robot_beyond_the_dd2410_map(tmp_path: Path) -> None:
    records = copy.deepcopy(drive())
    for topic, _, msg in records:
        if topic == "/odom":
            msg.pose.pose.position.x += 3.5
    far = write_ros1(tmp_path / "far.bag", records)
    kth = describe(far).labs[0]
    assert kth.notes[1] == (
        "the robot leaves the DD2410 map (x -3.75..3.75, y -3.75..3.75 m of odom) at 2 of 10 "
        "scans: its path spans x 2.583..3.965, y -0.487..0.561"
    )
    # a map of your own covering the path plus the laser's reach, at the course's 2.5 cm
    assert kth.command == (
        f"occugrid run kth {far} --out OUT "
        "--resolution 0.025 --width 360 --height 360 --origin -1 -4"
    )


def test_a_bag_whose_index_data_is_inconsistent_is_read_by_reindexing(
    plain: Path, tmp_path: Path, capsys
) -> None:
    broken = with_broken_index(plain, tmp_path / "broken.bag")
    assert main(["info", str(broken)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[3] == (
        "  ! the bag's index is broken (its index records are inconsistent): read with the index "
        "rebuilt from its 1 chunks (131 messages), as `rosbag reindex` does; the file is "
        f"unchanged (`rosbag reindex {broken}` repairs it)"
    )
    assert main(["info", str(plain)]) == 0
    assert lines[4:] == capsys.readouterr().out.replace(str(plain), str(broken)).splitlines()[3:]
    assert main(["info", str(plain), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["broken_index"] is None


def test_info_on_a_file_that_is_no_bag(capsys) -> None:
    assert main(["info", str(ROOT / "README.md")]) == 2
    assert capsys.readouterr().err.startswith(f"occugrid: error: {ROOT / 'README.md'}: not a bag")


def test_every_real_bag_gets_a_full_report_or_one_line(capsys) -> None:
    if not REAL_DATA.is_dir():
        pytest.skip(f"{REAL_DATA} is absent (real recordings live in ../shared beside the project)")
    wall = REAL_DATA / "lds01_scan_only" / "follow_wall.bag"
    assert main(["info", str(wall), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    scan = report["scans"][0]
    assert (scan["count"], scan["beams"], scan["range_max"]) == (305, [360, 360], 3.5)
    assert scan["no_returns"]["zero"] == 40576 and scan["no_returns"]["above_range_max"] == 5536
    assert scan["no_returns"]["largest_range"] == pytest.approx(4.2, abs=0.01)
    assert [v["can_run"] for v in report["labs"]] == [False, False]
    broken = REAL_DATA / "broken_index" / "laser_scan_matcher_demo.bag"
    assert main(["info", str(broken), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["broken_index"] == (
        "the bag's index is broken (its index records are inconsistent): read with the index "
        "rebuilt from its 2 chunks (360 messages), as `rosbag reindex` does; the file is "
        f"unchanged (`rosbag reindex {broken}` repairs it)"
    )
    assert report["messages"] == 360
    scan = report["scans"][0]  # a Hokuyo URG-04LX of 2010, its header a roslib/Header
    assert (scan["frame_id"], scan["beams"], scan["range_max"]) == ("/laser", [681, 681], 5.6)
    assert scan["no_returns"]["zero"] == 12699 and scan["no_returns"]["below_range_min"] == 643


def test_scans_after_the_last_tf_are_noted(tmp_path: Path) -> None:
    records = drive()
    cut = [t for topic, t, _ in records if topic == "/tf"][-20]
    records = [r for r in records if r[0] != "/tf" or r[1] <= cut]
    notes = describe(write_ros1(tmp_path / "tf_stops.bag", records)).labs[1].notes
    assert notes[:2] == [
        "10 of 10 scans find odom <- base_scan in TF",
        "3 scans are stamped after the last /tf transform: the node maps them from the last pose",
    ]
