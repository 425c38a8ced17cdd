"""Floods stdout and stderr with 100 MiB each."""

import sys

chunk = b"y" * (1024 * 1024)
for _ in range(100):
    sys.stdout.buffer.write(chunk)
    sys.stderr.buffer.write(chunk)
sys.stdout.flush()
sys.stderr.flush()
