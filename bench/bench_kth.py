"""Benchmark: the DD2410 reference vs a per-cell Python solution, side by side in one run.

    python bench/bench_kth.py [--bag bags/kth/stage_4.bag] [--repeat 3]

Prints the time each spends in its callbacks (update_map + inflate_map) on the same bag, their
ratio (the issue asks >= 30x), and the wall time of a whole `occugrid run kth` of the reference
(asked: under 1 s). A measurement, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from occugrid.assignments.kth import run_kth  # noqa: E402

REFERENCE = ROOT / "reference_solution" / "kth" / "mapping.py"
PER_CELL = ROOT / "tests" / "submissions" / "kth" / "percell_c.py"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bag", type=Path, default=ROOT / "bags" / "kth" / "stage_4.bag")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    ref_times, cell_times = [], []
    for _ in range(args.repeat):
        ref = run_kth(args.bag, REFERENCE)
        cell = run_kth(args.bag, PER_CELL)
        assert (ref.grid == cell.grid).all(), "per-cell and reference maps differ"
        ref_times.append(ref.callback_seconds)
        cell_times.append(cell.callback_seconds)
    ref_s, cell_s = statistics.median(ref_times), statistics.median(cell_times)
    print(f"bag: {args.bag.name}, {ref.scans} scans, median of {args.repeat}")
    print(f"reference callbacks: {ref_s:.3f} s")
    print(f"per-cell  callbacks: {cell_s:.3f} s")
    print(f"ratio: {cell_s / ref_s:.1f}x")

    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            cmd = ["run", "kth", str(args.bag), "--solution", str(REFERENCE), "--out", tmp]
            subprocess.run(
                [sys.executable, "-m", "occugrid", *cmd],
                check=True,
                cwd=ROOT,
                stdout=subprocess.DEVNULL,
            )
            walls.append(time.perf_counter() - t0)
    print(f"whole `occugrid run kth` with the reference: {statistics.median(walls):.3f} s wall")


if __name__ == "__main__":
    main()
