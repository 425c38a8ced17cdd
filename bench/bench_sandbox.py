"""Benchmark: the start-up cost of the grader's sandbox, at every isolation level this machine has.

    python bench/bench_sandbox.py [--repeat 15]

Times a trivial `python -c pass`, and `python -c "import numpy, occugrid"`, run directly and
through `run_sandboxed`; prints the median of each and the overhead per run. A measurement,
not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grader import sandbox  # noqa: E402

PROGRAMS = {"pass": "pass", "import numpy, occugrid": "import numpy, occugrid"}


def median_seconds(run: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def levels() -> list[tuple[str, str]]:
    """(level, mode) pairs that this machine can run."""
    found = []
    if sandbox._bwrap_status()[0] is not None:
        found.append(("bubblewrap", "bubblewrap"))
    found.append((sandbox.probe_isolation("limits"), "limits"))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    args = parser.parse_args()
    env = {"PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    limits = dataclasses.replace(sandbox.Limits(), wall_seconds=60)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for name, code in PROGRAMS.items():
            direct = median_seconds(
                lambda code=code: subprocess.run([sys.executable, "-c", code], env=env, check=True),
                args.repeat,
            )
            print(f"python -c {name!r}: direct {direct * 1000:.0f} ms")
            for level, mode in levels():

                def sandboxed(code: str = code, mode: str = mode) -> None:
                    result = sandbox.run_sandboxed(
                        ["-c", code], writable_dir=out, limits=limits, mode=mode
                    )
                    assert result.returncode == 0, result.stderr

                sandboxed()  # the fallback stages its runtime once per process
                inside = median_seconds(sandboxed, args.repeat)
                print(
                    f"  {level:>10}: {inside * 1000:.0f} ms "
                    f"(overhead {(inside - direct) * 1000:+.0f} ms)"
                )


if __name__ == "__main__":
    main()
