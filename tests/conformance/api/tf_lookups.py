#!/usr/bin/env python
"""TF in a scan callback: tf2_ros.Buffer.lookup_transform at Time(0) and at the scan's stamp,
can_transform, and tf.TransformListener's waitForTransform / lookupTransform at both times."""

import rospy
import tf
import tf2_ros
from sensor_msgs.msg import LaserScan


def show(label, value):
    print("API", label, value, flush=True)


def pose(t):
    p, q = t.transform.translation, t.transform.rotation
    return f"{t.header.stamp.to_nsec()} {p.x:.12g} {p.y:.12g} {p.z:.12g} {q.z:.12g} {q.w:.12g}"


rospy.init_node("api_tf")
buffer = tf2_ros.Buffer()
tf2_ros.TransformListener(buffer)
listener = tf.TransformListener()
done = []


def on_scan(msg):
    if len(done) >= 4:
        return
    done.append(msg.header.seq)
    stamp = msg.header.stamp
    show("latest", pose(buffer.lookup_transform("odom", "base_scan", rospy.Time(0))))
    show("at_stamp", pose(buffer.lookup_transform("odom", "base_scan", stamp)))
    show("can_transform", buffer.can_transform("odom", "base_scan", stamp))
    later = stamp + rospy.Duration(1.0)
    try:
        buffer.lookup_transform("odom", "base_scan", later)
        show("one_second_later", "found")
    except tf2_ros.ExtrapolationException:
        show("one_second_later", "ExtrapolationException")
    listener.waitForTransform("odom", "base_scan", stamp, rospy.Duration(2.0))
    trans, rot = listener.lookupTransform("odom", "base_scan", stamp)
    show("tf_at_stamp", " ".join(f"{v:.12g}" for v in (*trans, *rot)))
    trans, rot = listener.lookupTransform("odom", "base_scan", rospy.Time(0))
    show("tf_latest", " ".join(f"{v:.12g}" for v in (*trans, *rot)))


rospy.Subscriber("/scan", LaserScan, on_scan, queue_size=1)
rospy.spin()
