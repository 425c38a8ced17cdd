"""`python -m occugrid` is the `occugrid` command."""

from __future__ import annotations

import sys

from occugrid.cli import main

sys.exit(main())
