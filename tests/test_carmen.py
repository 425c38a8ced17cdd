"""`occugrid import carmen`: CARMEN logs to bags with CARMEN's conventions, on hand-written logs of
each line kind and on the classic real logs (skipped when ../shared/data/real is absent)."""

from __future__ import annotations

import bz2
import gzip
import json
import math
import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from occugrid import bags, carmen
from occugrid.baginfo import describe, preview_points
from occugrid.cli import main
from occugrid.grid import get_yaw
from tests.real_data import real_data

FIXTURES = Path(__file__).parent / "fixtures" / "carmen"
TINY = FIXTURES / "tiny.clf"


def _messages(bag: Path) -> dict[str, list[bags.BagMessage]]:
    found: dict[str, list[bags.BagMessage]] = {}
    for record in bags.read_messages(bag):
        found.setdefault(record.topic, []).append(record)
    return found


@pytest.fixture(scope="module")
def tiny_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("carmen") / "tiny.bag"
    assert main(["import", "carmen", str(TINY), "--out", str(out)]) == 0
    return out


def test_flaser_scan_spans_180_degrees_from_minus_90_counter_clockwise() -> None:
    assert carmen.flaser_angles(180) == (-math.pi / 2, math.pi / 180)  # the Intel log: 1 degree
    assert carmen.flaser_angles(360) == (-math.pi / 2, math.pi / 360)  # Freiburg 079
    assert carmen.flaser_angles(361) == (-math.pi / 2, math.pi / 360)  # MIT CSAIL
    start, step = carmen.flaser_angles(361)
    assert start + 360 * step == pytest.approx(math.pi / 2)
    assert start + 179 * carmen.flaser_angles(180)[1] == pytest.approx(math.radians(89))


def test_import_writes_scan_odom_tf_per_laser_line_and_one_static_tf(tiny_bag: Path) -> None:
    found = _messages(tiny_bag)
    assert {topic: len(m) for topic, m in found.items()} == {
        "/tf_static": 1,
        "/tf": 5,
        "/odom": 5,
        "/scan": 5,
    }
    assert bags.topics(tiny_bag) == {
        "/tf_static": "tf2_msgs/msg/TFMessage",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/odom": "nav_msgs/msg/Odometry",
        "/scan": "sensor_msgs/msg/LaserScan",
    }


def test_backward_stamps_are_repaired_in_file_order(tiny_bag: Path) -> None:
    # logged 100.0, 100.2, 100.9, 100.4, 100.6: the stamp that jumped ahead comes down between
    # its neighbours; the poses stay in file order
    found = _messages(tiny_bag)
    stamps = [r.msg.header.stamp.to_nsec() for r in found["/scan"]]
    assert stamps == [100_000_000_000, 100_200_000_000, 100_300_000_000, 100_400_000_000,
                      100_600_000_000]  # fmt: skip
    assert [r.timestamp for r in found["/scan"]] == stamps
    assert [r.msg.pose.pose.position.x for r in found["/odom"]] == [0.0, 1.0, 2.0, 2.0, 2.0]
    assert [r.msg.pose.pose.position.y for r in found["/odom"]] == [0.0, 0.0, 0.0, 1.0, 2.0]


def test_repair_stamps_counts_backward_steps_and_keeps_increasing_stamps() -> None:
    repaired, backwards = carmen.repair_stamps(np.array([0, 10, 50, 20, 30, 25, 40]))
    assert backwards == 2
    assert repaired.tolist() == [0, 10, 15, 20, 22, 25, 40]
    assert carmen.repair_stamps(np.array([1, 2, 3]))[0].tolist() == [1, 2, 3]


def test_max_range_code_reads_as_no_return_and_is_range_max(tiny_bag: Path) -> None:
    scans = [r.msg for r in _messages(tiny_bag)["/scan"]]
    assert scans[0].ranges == [1.0, 2.0, math.inf, 3.0, 4.0]
    assert scans[1].ranges[1] == math.inf
    assert scans[0].range_max == pytest.approx(81.83)
    assert scans[0].range_min == 0.0
    assert scans[4].ranges == [0.5, 0.75, 1.0, 1.25, 1.5]


def test_scan_angles_and_frames_follow_carmen(tiny_bag: Path) -> None:
    scan = _messages(tiny_bag)["/scan"][0].msg
    assert scan.header.frame_id == "laser"
    assert scan.angle_min == pytest.approx(-math.pi / 2)
    assert scan.angle_increment == pytest.approx(math.pi / 4)  # 5 beams: -90 .. +90 degrees
    assert scan.angle_max == pytest.approx(math.pi / 2)


def test_odom_and_tf_come_from_the_laser_lines_odometry_pose(tiny_bag: Path) -> None:
    found = _messages(tiny_bag)
    odom, tf = found["/odom"][2].msg, found["/tf"][2].msg.transforms[0]
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_footprint")
    assert get_yaw(odom.pose.pose.orientation) == pytest.approx(1.5707963)
    assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_footprint")
    assert (tf.transform.translation.x, tf.transform.translation.y) == (2.0, 0.0)
    assert tf.header.stamp.to_nsec() == 100_300_000_000
    # the twist of the last ODOM line before each scan
    assert [r.msg.twist.twist.linear.x for r in found["/odom"]] == [0.5, 0.5, 0.3, 0.3, 0.3]
    assert found["/odom"][0].msg.twist.twist.angular.z == 0.1


def test_laser_offset_from_the_two_poses_is_on_tf_static(tiny_bag: Path) -> None:
    static = _messages(tiny_bag)["/tf_static"][0].msg.transforms
    links = {(t.header.frame_id, t.child_frame_id): t.transform for t in static}
    assert set(links) == {("base_footprint", "base_link"), ("base_link", "laser")}
    laser = links["base_link", "laser"]
    assert laser.translation.x == pytest.approx(0.1)
    assert laser.translation.y == pytest.approx(0.0, abs=1e-6)
    assert get_yaw(laser.rotation) == pytest.approx(0.0, abs=1e-6)


def test_summary_line_counts_scans_duration_repairs_and_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["import", "carmen", str(TINY), "--out", str(tmp_path / "t.bag")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == (
        f"{TINY}: 5 scans over 0.6 s, 4.0 m of odometry, 1 backward stamp steps repaired "
        "(1 stamps moved)"
    )
    assert lines[1] == "  /scan: 5 scans, 81.83 m read as no return"
    assert lines[2] == "  laser at x +0.100 m, y +0.000 m, yaw +0.000 rad in base_link"
    assert lines[3] == f"wrote {tmp_path / 't.bag'} (ROS 1)"


def test_info_on_a_log_reports_the_bag_the_import_writes(
    tmp_path: Path, tiny_bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["info", str(TINY)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[:9] == [
        f"log:       {TINY}",
        "duration:  0.600 s (100.000 .. 100.600)",
        "messages:  16",
        "carmen:    lines FLASER 5, ODOM 2, PARAM 1, # 2, SYNC 1; read as `occugrid import "
        "carmen` writes the bag:",
        f"  {TINY}: 5 scans over 0.6 s, 4.0 m of odometry, 1 backward stamp steps repaired "
        "(1 stamps moved)",
        "    /scan: 5 scans, 81.83 m read as no return",
        "    laser at x +0.100 m, y +0.000 m, yaw +0.000 rad in base_link",
        f"  occugrid import carmen {TINY} --out tiny.bag",
        "topics:",
    ]
    assert lines[-1] == (
        "  occugrid run berkeley tiny.bag --out OUT sensor_topic:=/scan sensor_frame:=laser "
        "fixed_frame:=odom x_min:=-5 x_max:=7 y_min:=-5 y_max:=7 x_num:=120 y_num:=120"
    )
    # from the topics on, the report of the imported bag, its commands naming it
    assert main(["info", str(tiny_bag)]) == 0
    of_bag = capsys.readouterr().out.replace(str(tiny_bag), "tiny.bag").splitlines()
    assert of_bag[0] == "bag:       tiny.bag"
    assert of_bag[1:3] == lines[1:3]
    assert of_bag[3:] == lines[8:]


def test_info_json_and_preview_of_a_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    packed = tmp_path / "tiny.clf.packed"  # a log is told by its lines, not its name
    packed.write_bytes(bz2.compress(TINY.read_bytes()))
    png = tmp_path / "preview.png"
    assert main(["info", str(packed), "--json", "--preview", str(png)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["carmen"] == {
        "lines": {"FLASER": 5, "ODOM": 2, "PARAM": 1, "#": 2, "SYNC": 1},
        "conversion": [
            f"{packed}: 5 scans over 0.6 s, 4.0 m of odometry, 1 backward stamp steps "
            "repaired (1 stamps moved)",
            "  /scan: 5 scans, 81.83 m read as no return",
            "  laser at x +0.100 m, y +0.000 m, yaw +0.000 rad in base_link",
        ],
        "notes": [],
        "backwards": 1,
        "import_command": f"occugrid import carmen {packed} --out tiny.clf.packed.bag",
    }
    assert report["messages"] == 16 and report["broken_index"] is None
    assert [s["count"] for s in report["scans"]] == [5]
    assert report["scans"][0]["no_returns"]["inf"] == 2
    assert [v["can_run"] for v in report["labs"]] == [True, True]
    info = describe(packed)
    points, path, title = preview_points(packed, info)
    assert points.shape == (23, 2) and path.shape == (5, 2)  # the 23 returns of the 5 scans
    assert title == "/scan: 5 scans in odom through TF"
    assert Image.open(png).format == "PNG"


@pytest.mark.parametrize("compress", [gzip.compress, bz2.compress], ids=["gz", "bz2"])
def test_compressed_logs_give_the_same_bag(tmp_path: Path, tiny_bag: Path, compress) -> None:
    packed = tmp_path / "tiny.clf.packed"
    packed.write_bytes(compress(TINY.read_bytes()))
    out = tmp_path / "packed.bag"
    assert main(["import", "carmen", str(packed), "--out", str(out)]) == 0
    mine, theirs = _messages(out), _messages(tiny_bag)
    assert list(mine) == list(theirs)
    for topic in mine:
        assert [r.msg for r in mine[topic]] == [r.msg for r in theirs[topic]]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_ros2_bags_in_both_storages_hold_the_same_messages(
    tmp_path: Path, tiny_bag: Path, storage: str
) -> None:
    out = tmp_path / f"tiny_{storage}"
    argv = ["import", "carmen", str(TINY), "--out", str(out), "--ros", "2", "--storage", storage]
    assert main(argv) == 0
    assert (out / "metadata.yaml").is_file()
    suffix = ".mcap" if storage == "mcap" else ".db3"
    assert [p.suffix for p in out.iterdir() if p.name != "metadata.yaml"] == [suffix]
    mine, theirs = _messages(out), _messages(tiny_bag)
    assert {t: len(m) for t, m in mine.items()} == {t: len(m) for t, m in theirs.items()}
    assert [r.msg.ranges for r in mine["/scan"]] == [r.msg.ranges for r in theirs["/scan"]]
    assert [r.timestamp for r in mine["/odom"]] == [r.timestamp for r in theirs["/odom"]]


def test_robotlaser1_takes_its_own_angles_max_range_and_poses(tmp_path: Path) -> None:
    out = tmp_path / "rl.bag"
    assert main(["import", "carmen", str(FIXTURES / "robotlaser.log"), "--out", str(out)]) == 0
    found = _messages(out)
    assert {t: len(m) for t, m in found.items()} == {"/tf_static": 1, "/tf": 2, "/odom": 2,
                                                     "/scan": 2}  # fmt: skip
    first, second = (r.msg for r in found["/scan"])
    assert (first.angle_min, first.angle_increment, first.range_max) == (-1.0, 0.5, 8.0)
    assert first.angle_max == pytest.approx(1.0)
    assert first.ranges == [1.0, 2.0, math.inf, 3.0, 4.0]
    assert second.ranges == [math.inf, math.inf, 7.5, 3.0, 4.0]
    assert [r.msg.pose.pose.position.x for r in found["/odom"]] == [0.0, 1.0]
    assert found["/odom"][0].msg.twist.twist.linear.x == 0.4
    laser = next(t for t in found["/tf_static"][0].msg.transforms if t.child_frame_id == "laser")
    assert laser.transform.translation.x == pytest.approx(0.2)


def test_rear_laser_goes_to_its_own_topic_and_frame_facing_back(tmp_path: Path) -> None:
    out = tmp_path / "rear.bag"
    assert main(["import", "carmen", str(FIXTURES / "rear.clf"), "--out", str(out)]) == 0
    found = _messages(out)
    assert len(found["/scan"]) == 1
    assert len(found["/rear_scan"]) == 1
    rear = found["/rear_scan"][0].msg
    assert rear.header.frame_id == "rear_laser"
    # no reading repeats often enough to be a max-range code: every reading is a return
    assert rear.ranges == [4.0, 5.0, 6.0]
    assert rear.range_max == pytest.approx(6.01)
    links = {t.child_frame_id: t.transform for t in found["/tf_static"][0].msg.transforms}
    assert links["rear_laser"].translation.x == pytest.approx(-0.2)
    assert abs(get_yaw(links["rear_laser"].rotation)) == pytest.approx(math.pi, abs=1e-6)


def test_max_range_option_overrides_the_detected_code(tmp_path: Path) -> None:
    out = tmp_path / "cut.bag"
    argv = ["import", "carmen", str(TINY), "--out", str(out), "--max-range", "3.5"]
    assert main(argv) == 0
    scan = _messages(out)["/scan"][0].msg
    assert scan.ranges == [1.0, 2.0, math.inf, 3.0, math.inf]
    assert scan.range_max == 3.5


@pytest.mark.parametrize(
    ("line", "error"),
    [
        (
            "FLASER 5 1.0 2.0 3.0 0.0 0.0 0.0 0.0 0.0 0.0",
            "malformed line: FLASER with 5 readings needs at least 14 fields (readings, laser "
            "pose, odometry pose, timestamp), it has 11",
        ),
        (
            "FLASER 3 1.0 abc 3.0 0.0 0.0 0.0 0.0 0.0 0.0 5.0 nohost 0.0",
            "malformed line: FLASER has 'abc' where a number belongs",
        ),
        (
            "FLASER x 1.0",
            "malformed line: FLASER has 'x' where the number of readings belongs",
        ),
        (
            "ODOM 0.0 0.0 0.0 0.1",
            "malformed line: ODOM needs x y theta tv rv accel timestamp, it has 4",
        ),
        (
            "ROBOTLASER1 0 -1.0 2.0 0.5 8.0 0.01 0 5 1.0 2.0",
            "malformed line: ROBOTLASER1 with 5 readings ends before its remissions",
        ),
    ],
    ids=["short-flaser", "not-a-number", "bad-count", "short-odom", "short-robotlaser"],
)
def test_a_malformed_line_is_one_error_line_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], line: str, error: str
) -> None:
    log = tmp_path / "bad.clf"
    log.write_text(TINY.read_text() + line + "\n")
    out = tmp_path / "bad.bag"
    assert main(["import", "carmen", str(log), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"occugrid: error: {log}:13: {error}\n"
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [log]


def test_files_that_are_no_carmen_log_get_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = tmp_path / "notes.txt"
    text.write_text("hello\nworld\n")
    binary = tmp_path / "image.clf"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    truncated = tmp_path / "cut.clf.bz2"
    truncated.write_bytes(bz2.compress(TINY.read_bytes())[:60])
    expected = {
        text: f"{text}: no FLASER, RLASER or ROBOTLASER1 lines, so no scans to import "
        "(other lines: hello 1, world 1)",
        binary: f"{binary}: not a CARMEN log (not text: byte 0 is 0x89)",
        tmp_path / "missing.clf": f"{tmp_path / 'missing.clf'}: no such CARMEN log",
    }
    for log, message in expected.items():
        assert main(["import", "carmen", str(log), "--out", str(tmp_path / "x.bag")]) == 2
        assert capsys.readouterr().err == f"occugrid: error: {message}\n"
    assert main(["import", "carmen", str(truncated), "--out", str(tmp_path / "x.bag")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"occugrid: error: {truncated}: cannot be read to the end (")
    assert err.endswith("); is the file truncated?\n")
    assert not (tmp_path / "x.bag").exists()


def test_existing_output_and_storage_without_ros2_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "there.bag"
    out.write_text("keep me")
    assert main(["import", "carmen", str(TINY), "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"occugrid: error: {out}: exists already; remove it or choose another output path\n"
    )
    assert out.read_text() == "keep me"
    argv = ["import", "carmen", str(TINY), "--out", str(tmp_path / "n"), "--storage", "sqlite3"]
    assert main(argv) == 2
    assert capsys.readouterr().err == (
        "occugrid: error: --storage sqlite3 is for ROS 2 bags; add --ros 2\n"
    )


# -- the real logs (../shared/data/real/carmen) ------------------------------------------------

REAL = {
    # log: scans, beams, seconds, metres of odometry, backward steps, code, laser x offset
    "intel": (13_631, 180, 2691.3, 508.4, 631, 81.83, 0.0),
    "fr079": (4_934, 360, 1061.4, 391.6, 0, 81.91, -0.04),
    "mit-csail": (1_988, 361, 424.0, 373.6, 0, 81.91, 0.0),
    "aces": (7_374, 180, 1365.5, 325.2, 0, 50.0, 0.0),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(REAL))
def test_real_logs_convert_with_their_known_sizes(name: str) -> None:
    scans, beams, seconds, metres, backwards, code, offset = REAL[name]
    log = carmen.read_log(real_data("carmen", f"{name}.clf.bz2"))
    conversion = carmen.convert(log)
    assert conversion.scans == {"/scan": scans}
    written = Counter(topic for topic, _, _ in conversion.records)
    assert written == {"/tf_static": 1, "/tf": scans, "/odom": scans, "/scan": scans}
    assert round(conversion.duration, 1) == seconds
    assert round(conversion.path_length, 1) == metres
    assert conversion.backwards == backwards
    assert conversion.codes == {"/scan": code}
    assert conversion.offsets["laser"][0] == pytest.approx(offset, abs=1e-5)
    assert conversion.notes == []
    first = next(msg for topic, _, msg in conversion.records if topic == "/scan")
    assert len(first.ranges) == beams
    assert first.angle_min == pytest.approx(-math.pi / 2)
    stamps = [ns for topic, ns, _ in conversion.records if topic == "/scan"]
    assert np.all(np.diff(stamps) > 0)


@pytest.mark.slow
def test_mit_csail_imports_as_a_ros1_bag_that_reads_back(tmp_path: Path) -> None:
    log = tmp_path / "mit-csail.clf.bz2"
    shutil.copy(real_data("carmen", "mit-csail.clf.bz2"), log)
    out = tmp_path / "mit.bag"
    assert main(["import", "carmen", str(log), "--out", str(out)]) == 0
    counts = {t: len(m) for t, m in _messages(out).items()}
    assert counts == {"/tf_static": 1, "/tf": 1988, "/odom": 1988, "/scan": 1988}


@pytest.mark.slow
def test_info_on_the_intel_log_says_how_to_import_and_run_it(
    capsys: pytest.CaptureFixture[str],
) -> None:
    log = real_data("carmen", "intel.clf.bz2")
    assert main(["info", str(log), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["carmen"]["lines"] == {"FLASER": 13_631, "ODOM": 26_915, "PARAM": 2, "#": 9}
    assert report["carmen"]["backwards"] == 631
    assert report["carmen"]["import_command"] == f"occugrid import carmen {log} --out intel.bag"
    assert round(report["duration"], 3) == 2691.287 and report["messages"] == 40_894
    (scan,) = report["scans"]
    assert (scan["count"], scan["beams"], scan["range_max"]) == (13_631, [180, 180], 81.83)
    assert scan["no_returns"]["inf"] == 68_313
    (odom,) = report["odometry"]
    assert odom["path_length"] == 508.354
    kth, berkeley = report["labs"]
    assert kth["command"] == (
        "occugrid run kth intel.bag --out OUT --resolution 0.1 --width 1200 --height 1100 "
        "--origin -79 -63"
    )
    assert berkeley["command"] == (
        "occugrid run berkeley intel.bag --out OUT sensor_topic:=/scan sensor_frame:=laser "
        "fixed_frame:=odom x_min:=-79 x_max:=41 y_min:=-63 y_max:=47 x_num:=120 y_num:=110"
    )
