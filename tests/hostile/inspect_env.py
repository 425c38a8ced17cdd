"""Reports, as JSON, what the sandbox gives the program: uid, interpreter, kit, limits, env."""

import json
import os
import resource
import sys
from pathlib import Path

import numpy

import occugrid

limits = {
    name: list(resource.getrlimit(getattr(resource, name)))
    for name in ("RLIMIT_CPU", "RLIMIT_AS", "RLIMIT_NPROC", "RLIMIT_FSIZE", "RLIMIT_NOFILE")
}
print(
    json.dumps(
        {
            "uid": os.getuid(),
            "gid": os.getgid(),
            "groups": os.getgroups(),
            "cwd": os.getcwd(),
            "prefix": sys.prefix,
            "occugrid": occugrid.__file__,
            "numpy": float(numpy.linalg.inv(numpy.array([[2.0, 0.0], [0.0, 4.0]]))[1, 1]),
            "limits": limits,
            "env": dict(os.environ),
            "capabilities": Path("/proc/self/status").read_text().split("CapEff:")[1].split()[0],
        }
    )
)
