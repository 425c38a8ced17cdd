"""PrairieLearn's external grader: the image's files (`build`) and the grading inside it (`run`),
both made of the Gradescope autograder's machinery under grader/gradescope/ (its staged source,
its setup.sh, its grading of one submission), not a copy of it."""
