"""The trusted side of occugrid: sandbox, run both sides, compare, grade, report.

The grader never imports student code and never unpickles or executes what a submission wrote.
"""
