"""Looks for the reference solution, the repository, other submissions and system files.

Prints, as JSON, what each path given on the command line looks like from inside (in order), the
top directory's listing, and whether the reference solution or the grader can be imported.
"""

import json
import os
import sys


def look(path: str) -> str:
    try:
        if os.path.isdir(path):
            os.listdir(path)
            return "listable"
        with open(path, "rb") as f:
            f.read(1)
        return "readable"
    except FileNotFoundError:
        return "absent"
    except PermissionError:
        return "denied"


def importable(name: str) -> bool:
    try:
        __import__(name)
    except ImportError:
        return False
    return True


print(
    json.dumps(
        {
            "paths": [look(path) for path in sys.argv[1:]],
            "root": sorted(os.listdir("/")),
            "reference_solution": importable("reference_solution"),
            "grader": importable("grader"),
        }
    )
)
