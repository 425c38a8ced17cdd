#!/usr/bin/env python
"""get_param with and without defaults; private, relative and global names; a namespace read
as a dictionary; has_param; a missing name without a default."""

import rospy
from sensor_msgs.msg import LaserScan


def show(label, value):
    print("API", label, repr(value), flush=True)


rospy.init_node("api_params")
show("private", rospy.get_param("~x/num"))
show("private_float", rospy.get_param("~x/min"))
show("private_string", rospy.get_param("~label"))
show("private_bool", rospy.get_param("~flag"))
show("private_default", rospy.get_param("~not/there", 7))
show("global", rospy.get_param("/mapper/random_downsample"))
show("relative", rospy.get_param("conformance_global"))
show("relative_default", rospy.get_param("x/num", "none"))
show("namespace", sorted(rospy.get_param("~update").items()))
show("has_private", rospy.has_param("~frames/fixed"))
show("has_missing", rospy.has_param("~frames/none"))
try:
    rospy.get_param("~not/there")
except KeyError as exc:
    show("missing", type(exc).__name__)
rospy.Subscriber("/scan", LaserScan, lambda msg: None, queue_size=1)
rospy.spin()
