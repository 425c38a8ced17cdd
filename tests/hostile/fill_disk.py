"""Writes small files into the directory given on the command line forever."""

import sys
import time

k = 0
while True:
    with open(f"{sys.argv[1]}/f{k}", "w") as f:
        f.write("x")
    k += 1
    if k % 100 == 0:
        time.sleep(0.01)
