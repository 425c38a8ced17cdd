"""Makes each argument's file in turn (PATH: a regular file, PATH@: a symbolic link to
/etc/passwd), printing its name, then sleeps forever."""

import os
import sys
import time

for arg in sys.argv[1:]:
    if arg.endswith("@"):
        os.symlink("/etc/passwd", arg[:-1])
    else:
        with open(arg, "w") as handle:
            handle.write("{}")
    print(os.path.basename(arg), flush=True)
time.sleep(10**6)
