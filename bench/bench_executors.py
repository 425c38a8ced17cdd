"""Benchmark grade-all's executors side by side: the same class on `local --jobs 2`, a Dask
LocalCluster of 2 workers and the single-node Slurm of tests/slurm_local.py (2 CPUs, one array
task per CPU at a time), each from an empty output folder with the reference's runs cached.

    python bench/bench_executors.py [--copies 40] [--per-task 5] [--duration 3]
        [--submission tests/submissions/kth/percell_c.py] [--executors local dask slurm]

The class is COPIES copies of SUBMISSION (a C submission by default: no hint variants to run),
graded on DURATION seconds of stage 4. Prints each executor's wall time, its throughput in
submissions per minute and the ratio to local's (the issue asks each within 10 % of local), and
whether its grades.csv equals local's. Slurm needs root and Debian's slurmctld, slurmd and munge
(it is left out with the reason otherwise). Measurements, not tests: nothing here asserts.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from occugrid.cli import main as occugrid  # noqa: E402
from tests.slurm_local import local_slurm, why_not  # noqa: E402

EXECUTOR_ARGS = {
    "local": ["--executor", "local", "--jobs", "2"],
    "dask": ["--executor", "dask", "--jobs", "2"],
    "slurm": ["--executor", "slurm", "--slurm-cpus", "1"],
}


def _class(folder: Path, submission: Path, copies: int) -> Path:
    for k in range(copies):
        (folder / f"student{k:03d}").mkdir(parents=True)
        shutil.copy(submission, folder / f"student{k:03d}" / "mapping.py")
    return folder


def _grade(tmp: Path, name: str, base: list[str], extra: list[str]) -> tuple[float, str]:
    out = tmp / f"out-{name}"
    t0 = time.perf_counter()
    status = occugrid([*base, "--out", str(out), *EXECUTOR_ARGS[name], *extra])
    wall = time.perf_counter() - t0
    if status != 0:
        raise SystemExit(f"{name}: grade-all exited with {status}")
    return wall, (out / "grades.csv").read_text()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=40)
    parser.add_argument("--per-task", type=int, default=5)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument(
        "--submission", type=Path, default=ROOT / "tests/submissions/kth/percell_c.py"
    )
    parser.add_argument("--executors", nargs="+", default=list(EXECUTOR_ARGS))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        bag = tmp / "short.bag"
        occugrid(
            ["sim", "kth", "--stage", "4", "--duration", str(args.duration), "--out", str(bag)]
        )
        folder = _class(tmp / "class", args.submission, args.copies)
        cache = tmp / "cache"
        base = ["grade-all", "kth", str(folder), "--bags", str(bag), "--cache", str(cache)]
        # the reference's runs, once, outside every timing
        occugrid([*base, "--out", str(tmp / "warm"), "--only", "student000"])
        results: dict[str, tuple[float, str]] = {}
        for executor in args.executors:
            if executor == "slurm":
                reason = why_not()
                if reason:
                    print(f"slurm: left out ({reason})")
                    continue
                with local_slurm(tmp / "slurm") as env:
                    os.environ.update(env)
                    extra = ["--per-task", str(args.per_task)]
                    results[executor] = _grade(tmp, executor, base, extra)
            else:
                results[executor] = _grade(tmp, executor, base, [])
    local = results.get("local")
    print(f"\n{args.copies} copies of {args.submission.name}, {args.duration:g} s of stage 4")
    for executor, (wall, book) in results.items():
        per_minute = args.copies / wall * 60
        line = f"{executor:6s} {wall:7.1f} s  {per_minute:6.1f} submissions/min"
        if local is not None:
            line += f"  throughput {local[0] / wall:.2f} x local's"
            line += "  grades.csv same as local's" if book == local[1] else "  grades.csv DIFFERS"
        print(line)


if __name__ == "__main__":
    main()
