"""Leaves with os._exit(0) half way, skipping every cleanup."""

import os
import sys

sys.stdout.write("before exit\n")
sys.stdout.flush()
os._exit(0)
print("never printed")
