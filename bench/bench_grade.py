"""Benchmark the DD2410 grader: its overhead over a submission's own work, and batch speed-up.

    python bench/bench_grade.py overhead [--submission tests/submissions/kth/percell_c.py]
    python bench/bench_grade.py batch [--copies 40] [--submission tests/submissions/kth/e_only.py]
    python bench/bench_grade.py stuck

`overhead` grades one submission on the four shipped stages with the reference's runs cached
beforehand, and prints the grading's wall time over the submission's own callback time (the
issue asks <= 1.3 for a per-cell Python C submission). `batch` grades COPIES copies of a
submission with `grade-all --jobs 1` and `--jobs 2` (each from scratch, the reference cached) and
prints the speed-up (asked: >= 1.7x). `stuck` grades the hostile submissions that never
return from update_map, sleep at import and allocate without bound on the four stages, the
reference cached, and prints each grading's wall time (asked: under a minute for a hung one).
Measurements, not tests: nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from occugrid.cli import main as occugrid  # noqa: E402

BAGS = sorted((ROOT / "bags" / "kth").glob("*.bag"))


def _warm_cache(cache: Path, out: Path) -> None:
    """Run the reference once on every bag, so timings exclude it."""
    e_only = ROOT / "tests" / "submissions" / "kth" / "e_only.py"
    bags = [a for bag in BAGS for a in ("--bags", str(bag))]
    occugrid(["grade", "kth", str(e_only), "--out", str(out), "--cache", str(cache), *bags])


def overhead(submission: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        _warm_cache(cache, Path(tmp) / "warm")
        bags = [a for bag in BAGS for a in ("--bags", str(bag))]
        out = Path(tmp) / "out"
        t0 = time.perf_counter()
        occugrid(["grade", "kth", str(submission), "--out", str(out), "--cache", str(cache), *bags])
        wall = time.perf_counter() - t0
        results = json.loads((out / "results.json").read_text())
    callbacks = results["extra_data"].get("callback_seconds")
    print(f"{submission.name} on {len(BAGS)} stages: grade {results['extra_data']['grade']}")
    print(f"grading wall time: {wall:.2f} s")
    if callbacks:
        print(f"the submission's own callback time: {callbacks:.2f} s")
        print(f"ratio: {wall / callbacks:.2f}")


def stuck() -> None:
    hostile = ROOT / "tests" / "submissions" / "kth_hostile"
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        _warm_cache(cache, Path(tmp) / "warm")
        bags = [a for bag in BAGS for a in ("--bags", str(bag))]
        for name in ("never_returns", "sleeps_at_import", "allocates"):
            out = Path(tmp) / name
            t0 = time.perf_counter()
            submission = str(hostile / f"{name}.py")
            occugrid(["grade", "kth", submission, "--out", str(out), "--cache", str(cache), *bags])
            wall = time.perf_counter() - t0
            results = json.loads((out / "results.json").read_text())
            first = results["tests"][0]["output"].splitlines()[0]
            print(f"{name}: grade {results['extra_data']['grade']} in {wall:.1f} s ({first})")


def batch(submission: Path, copies: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        _warm_cache(cache, Path(tmp) / "warm")
        folder = Path(tmp) / "class"
        for k in range(copies):
            (folder / f"student_{k:03d}").mkdir(parents=True)
            shutil.copy(submission, folder / f"student_{k:03d}" / "mapping.py")
        times = {}
        for jobs in (1, 2):
            out = Path(tmp) / f"out_{jobs}"
            t0 = time.perf_counter()
            occugrid(
                [
                    "grade-all",
                    "kth",
                    str(folder),
                    "--out",
                    str(out),
                    "--cache",
                    str(cache),
                    "--jobs",
                    str(jobs),
                ]
            )
            times[jobs] = time.perf_counter() - t0
            print(f"--jobs {jobs}: {times[jobs]:.1f} s for {copies} students")
    print(f"speed-up of --jobs 2 over --jobs 1: {times[1] / times[2]:.2f}x")


def cli() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    o = sub.add_parser("overhead")
    o.add_argument(
        "--submission", type=Path, default=ROOT / "tests" / "submissions" / "kth" / "percell_c.py"
    )
    b = sub.add_parser("batch")
    b.add_argument(
        "--submission", type=Path, default=ROOT / "tests" / "submissions" / "kth" / "e_only.py"
    )
    b.add_argument("--copies", type=int, default=40)
    sub.add_parser("stuck")
    args = parser.parse_args()
    if args.what == "overhead":
        overhead(args.submission)
    elif args.what == "stuck":
        stuck()
    else:
        batch(args.submission, args.copies)


if __name__ == "__main__":
    cli()
