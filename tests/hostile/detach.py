"""Leaves a detached daemon behind (double fork and setsid), then exits normally.

The daemon writes daemon.pid into the folder argv[1] once it runs; the program waits for that.
"""

import os
import sys
import time

if os.fork() == 0:
    os.setsid()
    if os.fork() == 0:
        with open(f"{sys.argv[1]}/daemon.pid.tmp", "w") as f:
            f.write(str(os.getpid()))
        os.rename(f"{sys.argv[1]}/daemon.pid.tmp", f"{sys.argv[1]}/daemon.pid")
        time.sleep(10**6)
    os._exit(0)
while not os.path.exists(f"{sys.argv[1]}/daemon.pid"):
    time.sleep(0.01)
print("left a daemon behind")
