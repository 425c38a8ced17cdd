#!/usr/bin/env python
"""The node's name and namespace, names resolved against it, a private topic ~in that the
launch file remaps to /scan, and on_shutdown / is_shutdown."""

import rospy
from sensor_msgs.msg import LaserScan


def show(label, value):
    print("API", label, repr(value), flush=True)


rospy.init_node("api_names")
show("name", rospy.get_name())
show("namespace", rospy.get_namespace())
show("private", rospy.resolve_name("~in"))
show("relative", rospy.resolve_name("in"))
seqs = []


def on_scan(msg):
    if not seqs:
        show("first_seq", msg.header.seq)
        show("is_shutdown", rospy.is_shutdown())
    seqs.append(msg.header.seq)


sub = rospy.Subscriber("~in", LaserScan, on_scan, queue_size=1)
show("subscribed", sub.resolved_name)
rospy.on_shutdown(lambda: show("shutdown_seqs", seqs))
rospy.spin()
