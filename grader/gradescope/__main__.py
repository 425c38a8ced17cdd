"""`python -m grader.gradescope`: grade one submission inside Gradescope's container."""

from __future__ import annotations

import sys

from grader.gradescope.run import main

if __name__ == "__main__":
    sys.exit(main())
