"""Writes the start of a ROS 1 bag with rosbag itself: every message up to and including the
N-th on a scan topic, byte for byte. Run with /usr/bin/python3: crop.py IN OUT N [TOPIC]."""

import sys

import rosbag


def main():
    source, target, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
    scan_topic = sys.argv[4] if len(sys.argv) > 4 else "/scan"
    scans = 0
    with rosbag.Bag(source) as bag, rosbag.Bag(target, "w") as out:
        for topic, raw, t, header in bag.read_messages(raw=True, return_connection_header=True):
            out.write(topic, raw, t, raw=True, connection_header=header)
            scans += topic == scan_topic
            if scans >= count:
                break
    return 0


if __name__ == "__main__":
    sys.exit(main())
