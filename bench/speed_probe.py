"""The machine's CPU speed while a benchmark runs: a probe process times a fixed pure-Python loop
every 0.5 s by its own CPU clock (time.thread_time counts only the time it ran, not what it waited
for a core; a vCPU the host runs slower makes the loop take more CPU time). About 1 % of one core.

On the VM these benchmarks were written on the loop takes either about 3.7 or about 6.6 ms, and
the share of each moves for tens of seconds at a time, so a grading's figure is the mean of its
samples; `slowness` is that mean over the mean on the idle machine (`idle_loop_time`).
"""

from __future__ import annotations

import contextlib
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator

PROBE = """
import sys, time
while True:
    start = time.thread_time()
    sum(range(300_000))
    print(time.thread_time() - start, flush=True)
    time.sleep(0.5)
"""


@contextlib.contextmanager
def probing(samples: list[float]) -> Iterator[None]:
    """Run the probe for the block's duration; its loop times (seconds) are added to `samples`."""
    probe = subprocess.Popen(
        [sys.executable, "-c", PROBE], stdout=subprocess.PIPE, text=True, bufsize=1
    )
    try:
        yield
    finally:
        probe.terminate()
        out, _ = probe.communicate()
        samples.extend(float(line) for line in out.split())


def idle_loop_time(seconds: float = 10) -> float:
    """The probe's mean loop time on the machine as it is now (20 samples in 10 s)."""
    samples: list[float] = []
    with probing(samples):
        time.sleep(seconds)
    return statistics.mean(samples)
