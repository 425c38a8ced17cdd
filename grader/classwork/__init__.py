"""Work over a whole class rather than one submission: which submissions there are
(`submissions`), which share their code (`similarity`), the roster that names them and the
gradebooks an LMS imports (`roster`, `gradebook`), and the page an instructor works from
(`class_page`). The `grade-all`, `similarity` and `export` commands only parse their arguments
and call in here.

Like the rest of the grader, nothing here runs or imports student code: it reads the students'
source text (similarity) and the results.json files the grader wrote.
"""
