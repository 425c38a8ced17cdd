#!/usr/bin/env python
"""rospy's log calls in a scan callback: loginfo_once, logwarn_throttle (1 s of sim time) and a
plain logerr with arguments."""

import rospy
from sensor_msgs.msg import LaserScan


def on_scan(msg):
    rospy.loginfo_once("first scan %d", msg.header.seq)
    rospy.logwarn_throttle(1.0, f"scan {msg.header.seq}")
    if msg.header.seq % 4 == 0:
        rospy.logerr("seq %d of %s", msg.header.seq, msg.header.frame_id)


rospy.init_node("api_logging")
rospy.Subscriber("/scan", LaserScan, on_scan, queue_size=1)
rospy.spin()
