"""Class-level grading: a whole class's submissions handed to an executor (this machine, Slurm,
Dask), the faults of the machines told from the students' failures, what a class folder holds.

It never runs student code itself: every submission is graded by the lab's grader, whose runs go
through the sandbox, and nothing crosses from a student's run into these modules but the files
the trusted grader wrote.
"""
