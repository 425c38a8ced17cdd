"""`python -m grader.prairielearn`: grade /grade/student inside PrairieLearn's container."""

from __future__ import annotations

import sys

from grader.prairielearn.run import main

if __name__ == "__main__":
    sys.exit(main())
