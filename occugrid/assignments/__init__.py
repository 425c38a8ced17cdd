"""One module per lab: how to load a submission, drive it with a bag, and what to capture.

Assignment modules run solutions; they never grade.
"""
