"""The Gradescope autograder of a lab: the zip an instructor uploads (`build`), and the grading
that runs in Gradescope's container for each submission (`run`, `python -m grader.gradescope`).
"""
