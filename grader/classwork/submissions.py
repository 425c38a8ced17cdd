"""The submissions of a class: one folder or one .py file per student, named by the student.

Lists entries only; it never opens or runs what is in them.
"""

from __future__ import annotations

from pathlib import Path

from occugrid.errors import OccugridError

# what an archive tool or a file browser leaves beside the students' entries
SKIP = {"__MACOSX", ".DS_Store"}


def students(folder: Path) -> dict[str, Path]:
    """Student name -> submission, for every folder or .py file in `folder`."""
    if not folder.is_dir():
        msg = f"{folder}: not a folder of submissions"
        raise OccugridError(msg)
    found = {}
    for entry in sorted(folder.iterdir()):
        if entry.name in SKIP or entry.name.startswith("."):
            continue
        if entry.is_dir() or entry.suffix == ".py":
            found[entry.stem if entry.is_file() else entry.name] = entry
    if not found:
        msg = f"{folder}: no submissions (expected one folder or .py file per student)"
        raise OccugridError(msg)
    return found
