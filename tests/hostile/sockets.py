"""Tries to connect to every HOST:PORT given on the command line; prints what happened, as JSON."""

import errno
import json
import socket
import sys

outcome = {}
for target in sys.argv[1:]:
    host, port = target.rsplit(":", 1)
    try:
        with socket.create_connection((host, int(port)), timeout=1):
            outcome[target] = "connected"
    except OSError as exc:
        outcome[target] = errno.errorcode.get(exc.errno or 0, type(exc).__name__)
print(json.dumps(outcome))
