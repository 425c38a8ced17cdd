"""Which of the kit's optional extras a command needs, said in one line when it is missing.

The student's install (`pip install -e .`) is kept small: what only instructors run (the class
page's charts with matplotlib, code similarity with copydetect) is in the `instructor` extra. This
module only looks packages up; it never installs anything.
"""

from __future__ import annotations

import importlib.util

from occugrid.errors import MissingExtraError

INSTRUCTOR = "instructor"


def require_extra(module: str, needed_for: str, extra: str = INSTRUCTOR) -> None:
    """Raise MissingExtraError, one line naming the pip command, when `module` is missing."""
    if importlib.util.find_spec(module) is None:
        msg = (
            f"{needed_for} needs {module}, from the kit's `{extra}` extra: install it with "
            f"pip install -e '.[{extra}]' in the kit's folder"
        )
        raise MissingExtraError(msg)
