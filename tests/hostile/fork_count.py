"""Forks sleeping children until the process limit stops it; prints how many it got, then exits."""

import os
import time

children = 0
while children < 10_000:
    try:
        pid = os.fork()
    except OSError:
        break
    if pid == 0:
        time.sleep(10**6)
        os._exit(0)
    children += 1
print(children, flush=True)
