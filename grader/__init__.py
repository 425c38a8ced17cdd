"""The trusted side of occugrid: sandbox, run both sides, compare, grade, report.

The grader never imports student code and never unpickles or executes what a submission wrote.

One package per lab, each read top to bottom as a submission goes through it:

- `grader.kth` (DD2410 Mapping): `runs` (a solution on a bag, sandboxed), `compare` (the E and C
  criteria, bag by bag), `grade` (E / C / F, the reference's cached runs, the known mistakes),
  `update_hints` and `mistakes` (what a wrong map or update matches), `check` (the student's
  self-check against the shipped maps);
- `grader.berkeley` (C106A lab 6, ROS 1 and ROS 2): `scenarios` (the grader's bags and launch
  files), `runs` (a plan of runs in one sandbox), `grade` (checkpoints 1 and 2), `hints` and
  `mistakes` (the known mistakes and their maps), `check` (the self-check).

Beside them, what every lab shares: `sandbox` and `limits` (the child process and its bounds),
`capture` (reading back what a run wrote, as hostile files), `runs` (a failed run in words, the
submission's file, digests), `roles` (gating or advice), `results` and `report` (Gradescope's
results.json and the HTML page), `gradescope` (the autograder zip), `release` (the student
bundle and its leak check), and `classwork` (a whole class: its submissions, similarity, roster,
gradebooks and class page).
"""
