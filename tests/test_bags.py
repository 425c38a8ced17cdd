"""Reading and writing bags: round trips in every format, and each bad input's error."""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from occugrid import bags
from occugrid.cli import main
from occugrid.errors import BagError
from occugrid.msgs import ROS2_STORE, to_rosbags


def _summary(path: Path) -> list[tuple[str, int, object]]:
    return [(m.topic, m.timestamp, m.msg) for m in bags.read_messages(path)]


def test_ros1_round_trip(tiny_bag: Path, tiny_records: list) -> None:
    assert _summary(tiny_bag) == tiny_records
    assert bags.topics(tiny_bag) == {
        "/odom": "nav_msgs/msg/Odometry",
        "/scan": "sensor_msgs/msg/LaserScan",
    }


def test_mcap_round_trip_keeps_everything_but_header_seq(tmp_path: Path, tiny_records) -> None:
    path = bags.write_bag(tmp_path / "tiny_mcap", tiny_records, "mcap")
    assert (path / "metadata.yaml").exists()
    read = _summary(path)
    assert [(t, s) for t, s, _ in read] == [(t, s) for t, s, _ in tiny_records]
    for (_, _, got), (_, _, want) in zip(read, tiny_records, strict=True):
        want.header.seq = 0  # ROS2 headers have no seq
        assert got == want
    # a bare .mcap file reads too
    (mcap,) = path.glob("*.mcap")
    assert len(_summary(mcap)) == len(tiny_records)


def test_sqlite3_ros2_bag_reads(tmp_path: Path, tiny_records) -> None:
    path = tmp_path / "tiny_db3"
    with Writer2(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {}
        for topic, stamp, msg in tiny_records:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=ROS2_STORE)
            data = ROS2_STORE.serialize_cdr(to_rosbags(msg, ROS2_STORE), msg.__msgtype__)
            writer.write(conns[topic], stamp, data)
    assert [m.topic for m in bags.read_messages(path)] == [t for t, _, _ in tiny_records]


def test_read_only_some_topics(tiny_bag: Path) -> None:
    assert {m.topic for m in bags.read_messages(tiny_bag, ["/scan"])} == {"/scan"}
    assert list(bags.read_messages(tiny_bag, ["/nothing"])) == []


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"nope\.bag: no such bag"):
        bags.topics(tmp_path / "nope.bag")


def test_not_a_bag(tmp_path: Path) -> None:
    path = tmp_path / "notes.bag"
    path.write_text("these are my notes\n")
    with pytest.raises(
        BagError, match=r"notes\.bag: not a ROS1 bag \(a ROS1 bag starts with '#ROSBAG V2\.0'\)$"
    ):
        bags.topics(path)


def test_directory_without_metadata(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"without metadata\.yaml is not a ROS2 bag"):
        bags.topics(tmp_path)


def test_truncated_bag(tmp_path: Path, tiny_bag: Path) -> None:
    data = tiny_bag.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match=r"cut\.bag: "):
        list(bags.read_messages(cut))


def test_corrupt_bag(tmp_path: Path, tiny_bag: Path) -> None:
    data = bytearray(tiny_bag.read_bytes())
    data[4109:4117] = b"\xff" * 8  # the first chunk record, after the 13+4096-byte bag header
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(data))
    with pytest.raises(BagError, match=r"bad\.bag: "):
        list(bags.read_messages(bad))


def test_missing_topic_lists_the_topics_there(tiny_bag: Path) -> None:
    with pytest.raises(BagError) as info:
        bags.check_topics(tiny_bag, {"/tf": "tf2_msgs/msg/TFMessage"})
    assert str(info.value) == (
        f"{tiny_bag}: topic /tf is missing; the bag has: "
        "/odom (nav_msgs/msg/Odometry), /scan (sensor_msgs/msg/LaserScan)"
    )


def test_topic_of_wrong_type(tiny_bag: Path) -> None:
    with pytest.raises(BagError, match="topic /scan carries sensor_msgs/msg/LaserScan, expected"):
        bags.check_topics(tiny_bag, {"/scan": "nav_msgs/Odometry"})


def test_writer_refuses_existing_path(tiny_bag: Path) -> None:
    with pytest.raises(BagError, match="exists already"):
        bags.write_bag(tiny_bag, [])


@pytest.mark.parametrize("kind", ["missing", "not_a_bag", "no_scan"])
def test_cli_prints_one_line_and_exits_2(tmp_path: Path, capsys, kind: str, tiny_records) -> None:
    if kind == "missing":
        bag = tmp_path / "missing.bag"
    elif kind == "not_a_bag":
        bag = tmp_path / "text.bag"
        bag.write_text("hello")
    else:
        bag = bags.write_bag(
            tmp_path / "odom_only.bag", [r for r in tiny_records if r[0] == "/odom"]
        )
    status = main(["run", "kth", str(bag), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1
    assert err.startswith(f"occugrid: error: {bag}: ")
    assert "Traceback" not in err


def test_writer_makes_missing_parent_folders(tmp_path: Path, tiny_records) -> None:
    path = bags.write_bag(tmp_path / "new" / "folder" / "tiny.bag", tiny_records)
    assert len(_summary(path)) == len(tiny_records)
