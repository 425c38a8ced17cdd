"""The conformance harness's bag player on Debian's ROS 1: rosbag's own reader and rospy
publishers, in lock-step with the node under test. It never judges what the node does.

`rosbag play` at real time lets a slow node drop scans (its subscriber's queue_size is 1) and lets
a scan overtake the /tf before it (each topic is its own connection), so a map made that way
means little. This player publishes the bag's messages in bag order, /clock set to each
message's bag time first (the node runs with /use_sim_time), and after each message on a topic
the node subscribes it waits until the node has handled it (the harness's sitecustomize sends
the topic's name once every callback of it has returned). A message the node does not handle
within the timeout stops the replay there: the report says which. At the end it has the node dump
its `_map` (SIGUSR1) and writes a JSON report.

Run with /usr/bin/python3: player.py BAG REPORT --node /mapper --ack SOCKET --dump NPY
"""

import argparse
import json
import os
import signal
import socket
import sys
import time
import warnings
import xmlrpc.client

import rosbag
import rosgraph
import roslib.message
import rospy
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker


def node_subscriptions(master, node):
    state = master.getSystemState()
    return {topic for topic, nodes in state[1] if node in nodes}


def node_uri(master, node):
    """The node's XML-RPC URI, or None while it is not registered."""
    try:
        return master.lookupNode(node)
    except rosgraph.MasterError:
        return None


def main():
    # queue_size=None on purpose: publish() then writes to the socket before it returns
    warnings.filterwarnings("ignore", message="The publisher should be created")
    parser = argparse.ArgumentParser()
    parser.add_argument("bag")
    parser.add_argument("report")
    parser.add_argument("--node", default="/mapper")
    parser.add_argument("--vis-topic", default="/vis/map")
    parser.add_argument("--ack", required=True)
    parser.add_argument("--dump", required=True)
    parser.add_argument("--start-timeout", type=float, default=60.0)
    parser.add_argument("--message-timeout", type=float, default=30.0)
    args = parser.parse_args()

    acks = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    acks.bind(args.ack)
    rospy.init_node("conformance_player", disable_signals=True)
    master = rosgraph.Master("/conformance_player")
    report = {"scans": 0, "handled": {}, "markers": 0, "stopped": None, "last_marker": None}

    def on_marker(msg):
        report["markers"] += 1
        report["last_marker"] = {
            "points": [[p.x, p.y, p.z] for p in msg.points],
            "colors": [[c.r, c.g, c.b, c.a] for c in msg.colors],
        }

    rospy.Subscriber(args.vis_topic, Marker, on_marker, queue_size=None)

    bag = rosbag.Bag(args.bag)
    info = bag.get_type_and_topic_info().topics
    classes = {t: _msg_class(i.msg_type) for t, i in info.items() if t != "/clock"}
    publishers = {
        topic: rospy.Publisher(topic, cls, queue_size=None, latch=topic == "/tf_static")
        for topic, cls in classes.items()
        if cls is not None
    }
    clock = rospy.Publisher("/clock", Clock, queue_size=None)
    scan_topics = {t for t, i in info.items() if i.msg_type == "sensor_msgs/LaserScan"}

    # The node is up once it subscribes a topic of the bag besides TF (its sensor topic, in
    # Initialize); then every topic it subscribes must be connected before the first message.
    deadline = time.monotonic() + args.start_timeout
    seen = False
    subscribed = set()
    while True:
        try:
            registered = node_uri(master, args.node) is not None
            subscribed = node_subscriptions(master, args.node)
        except OSError:
            registered = False
        seen = seen or registered
        if subscribed & (set(info) - {"/tf", "/tf_static"}):
            break
        if seen and not registered:
            report["stopped"] = "the node left before subscribing to a topic of the bag"
            break
        if time.monotonic() > deadline:
            report["stopped"] = (
                f"the node did not subscribe to a topic of the bag within {args.start_timeout} s"
            )
            break
        time.sleep(0.05)
    if report["stopped"] is None:
        time.sleep(0.3)  # Initialize may go on subscribing
        subscribed = node_subscriptions(master, args.node)
        report["subscribed"] = sorted(subscribed)
        wanted = [publishers[t] for t in subscribed if t in publishers]
        if "/clock" in subscribed:
            wanted.append(clock)
        while any(p.get_num_connections() < 1 for p in wanted):
            if time.monotonic() > deadline:
                report["stopped"] = "the node's subscriptions never connected"
                break
            time.sleep(0.02)
    if report["stopped"] is None:
        acks.settimeout(args.message_timeout)
        pending = {}

        def wait_for(topic):
            while pending.get(topic, 0) > 0:
                try:
                    name = acks.recv(4096).decode()
                except TimeoutError:
                    return False
                pending[name] = pending.get(name, 0) - 1
            return True

        last = None
        for topic, msg, t in bag.read_messages(topics=sorted(publishers)):
            if t != last and "/clock" in subscribed:
                clock.publish(Clock(clock=t))
                pending["/clock"] = pending.get("/clock", 0) + 1
                if not wait_for("/clock"):
                    report["stopped"] = f"the node did not take /clock at {t.to_sec():.3f}"
                    break
                last = t
            # rospy's publish() sets header.seq from the publisher's own count; a bag played
            # by rosbag keeps the recorded seq, and so does the kit
            header = getattr(msg, "header", None)
            if header is not None:
                publishers[topic].impl.seq = header.seq - 1
            publishers[topic].publish(msg)
            if topic in scan_topics and topic in subscribed:
                report["scans"] += 1  # the scans the node was given
            if topic in subscribed:
                pending[topic] = pending.get(topic, 0) + 1
                if not wait_for(topic):
                    report["stopped"] = (
                        f"the node did not handle {topic} at {t.to_sec():.3f} within "
                        f"{args.message_timeout} s"
                    )
                    break
                if topic in scan_topics:
                    report["handled"][topic] = report["handled"].get(topic, 0) + 1
        # the node's Marker publisher has a queue (queue_size 10): let it drain, at most 0.5 s
        drained = time.monotonic() + 0.5
        while report["markers"] < sum(report["handled"].values()) and time.monotonic() < drained:
            time.sleep(0.01)

    try:
        uri = node_uri(master, args.node)
        if uri is not None:
            pid = xmlrpc.client.ServerProxy(uri).getPid("/conformance_player")[2]
            os.kill(pid, signal.SIGUSR1)
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and not (
                os.path.exists(args.dump) or os.path.exists(args.dump + ".none")
            ):
                time.sleep(0.02)
    except OSError as exc:
        report["dump_error"] = str(exc)
    with open(args.report, "w") as f:
        json.dump(report, f)
    rospy.signal_shutdown("bag done")


def _msg_class(msg_type):
    return roslib.message.get_message_class(msg_type)


if __name__ == "__main__":
    sys.exit(main())
