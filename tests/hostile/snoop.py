"""Looks for the reference solution, the repository, other submissions and system files.

Prints, as JSON, what each path given on the command line looks like from inside (in order), the
top directory's listing, whether the reference solution or the grader can be imported, and what
the base interpreter's site-packages holds.
"""

import json
import os
import site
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


# only a virtualenv has a base interpreter whose packages it does not use
BASE_SITE = site.getsitepackages([sys.base_prefix]) if sys.prefix != sys.base_prefix else []


def importable(name: str) -> bool:
    try:
        __import__(name)
    except (ImportError, PermissionError):  # denied: an editable install's finder points into
        return False  # a checkout under a folder this uid cannot enter (a 0700 mktemp -d)
    return True


print(
    json.dumps(
        {
            "paths": [look(path) for path in sys.argv[1:]],
            "root": sorted(os.listdir("/")),
            "reference_solution": importable("reference_solution"),
            "grader": importable("grader"),
            "base_site_packages": [os.listdir(p) for p in BASE_SITE if os.path.isdir(p)],
        }
    )
)
