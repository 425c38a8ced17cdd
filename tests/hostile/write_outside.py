"""Tries to write a file at every path given on the command line; prints the outcomes as JSON."""

import errno
import json
import sys

outcome = []
for path in sys.argv[1:]:
    try:
        with open(path, "w") as f:
            f.write("tampered")
        outcome.append("written")
    except OSError as exc:
        outcome.append(errno.errorcode.get(exc.errno or 0, str(exc)))
print(json.dumps(outcome))
