"""Grading Berkeley C106A lab 6 (the occupancy grid node), in its ROS 1 and ROS 2 forms.

Read in this order: `scenarios` (the grader's own bags, launch files and overrides), `runs` (a
plan of runs of one node in one sandbox, read back), `grade` (checkpoint 1, the parameters;
checkpoint 2, the map), `hints` and `mistakes` (the known mistakes, run as solutions, and the
hints their maps give), `check` (`occugrid check berkeley`: the same tests against the shipped
correct maps).
"""
