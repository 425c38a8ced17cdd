"""Writes argv[2] bytes to the file argv[1]; prints the error, if any, before failing with it."""

import sys

try:
    with open(sys.argv[1], "wb") as f:
        f.write(b"z" * int(sys.argv[2]))
except OSError as exc:
    print(type(exc).__name__, exc.errno, flush=True)
    raise
