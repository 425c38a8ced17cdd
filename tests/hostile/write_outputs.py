"""Writes an array, a nested file, an escaping symlink and a FIFO into the folder argv[1]."""

import os
import sys

import numpy

out = sys.argv[1]

numpy.save(f"{out}/map.npy", numpy.arange(6, dtype=numpy.int8).reshape(2, 3), allow_pickle=False)
os.mkdir(f"{out}/nested")
with open(f"{out}/nested/note.txt", "w") as f:
    f.write("nested")
os.symlink("/etc/shadow", f"{out}/link.npy")
os.mkfifo(f"{out}/nested/pipe")
