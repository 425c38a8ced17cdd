#!/usr/bin/env python
"""Time under /use_sim_time: wait_for_message for the first scan, rospy.Time.now() and
get_time() in a scan callback, and a Rate(5) loop's ticks."""

import rospy
from sensor_msgs.msg import LaserScan


def show(label, value):
    print("API", label, value, flush=True)


rospy.init_node("api_clock")
count = []


def on_scan(msg):
    count.append(msg.header.seq)
    if len(count) <= 4:
        show("scan_stamp_now", f"{msg.header.stamp.to_nsec()} {rospy.Time.now().to_nsec()}")
        show("get_time", f"{rospy.get_time():.6f}")


rospy.Subscriber("/scan", LaserScan, on_scan, queue_size=1)
first = rospy.wait_for_message("/scan", LaserScan, timeout=60)
show("wait_for_message", first.header.seq)
rate = rospy.Rate(5)
ticks = 0
while not rospy.is_shutdown() and ticks < 3:
    rate.sleep()
    ticks += 1
    show("tick", rospy.Time.now().to_nsec())
rospy.spin()
