"""Work over a whole class rather than one submission: which submissions there are
(`submissions`), the class handed to an executor (this machine, Slurm, Dask: `executors`,
`options`), the machines' faults told from the students' failures (`faults`), what a class folder
holds (`status`), which submissions share their code (`similarity`), the roster that names them and
the gradebooks an LMS imports (`roster`, `gradebook`), and the page an instructor works from
(`class_page`). The `grade-all`, `similarity` and `export` commands only parse their arguments and
call in here.

Like the rest of the grader, nothing here runs or imports student code: every submission is graded
by the lab's grader, whose runs go through the sandbox; this package reads the students' source
text (similarity) and the files the trusted grader wrote.
"""
