"""The `occugrid` command: parses the command line and hands over to `occugrid.commands`.

An `OccugridError` is printed as one line on stderr with exit status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import keyword
import sys
import warnings
from collections.abc import Sequence

from occugrid import __version__
from occugrid.errors import OccugridError

COMMANDS = (
    "run",
    "info",
    "sim",
    "maps",
    "check",
    "grade",
    "grade-all",
    "similarity",
    "export",
    "release",
    "gradescope",
    "prairielearn",
    "import",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="occugrid",
        description=(
            "Occupancy-grid mapping labs (KTH DD2410 'Mapping', Berkeley C106A TurtleBot lab) "
            "without ROS: replay bags through student code, compare with correct maps, grade."
        ),
    )
    parser.add_argument("--version", action="version", version=f"occugrid {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        module = name.replace("-", "_") + ("_" if keyword.iskeyword(name) else "")
        importlib.import_module(f"occugrid.commands.{module}").register(subparsers)
    return parser


def _format_warning(message: Warning | str, category: type[Warning], *_: object) -> str:
    # A solution's warnings (a template stub not filled in yet) read as a note, not as a
    # pointer into the kit's source.
    return f"warning: {message}\n"


def main(argv: Sequence[str] | None = None) -> int:
    warnings.formatwarning = _format_warning
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except OccugridError as exc:
        print(f"occugrid: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("occugrid: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
