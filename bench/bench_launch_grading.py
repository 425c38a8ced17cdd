"""Benchmark: grading one ROS 2 package before and after issue 17 (its own launch file and entry
point, the reference with the values it hands), side by side in one run.

    git worktree add /tmp/before <commit>   # or: git archive <commit> | tar -x -C /tmp/before
    python bench/bench_launch_grading.py --before /tmp/before [--repeat 3] [--bag BAG]

Each round grades the same package (default tests/submissions/berkeley_ros2/perray_walk, which
carries its own demo.launch.xml) once with the kit at --before and once with this one, in
alternating order, each in a fresh `python` whose imports come from that tree, with a warm
reference cache of its own (a first, untimed grade fills it). Prints each round's wall and CPU
seconds (the grading process's own), the medians and their ratios (the issue asks
at most 1.05). A measurement, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "tests" / "submissions" / "berkeley_ros2" / "perray_walk"

GRADE = """
import sys, time
from pathlib import Path
from grader.berkeley.grade import BerkeleyInputs, BerkeleyReference, grade_berkeley
from grader.sandbox import Limits
from occugrid import paths
limits = Limits(wall_seconds=300, startup_seconds=30, first_callback_seconds=30)
reference = BerkeleyReference(paths.reference_solution("berkeley_ros2"), Path(sys.argv[2]),
                              limits, ros=2)
bags = [Path(b) for b in sys.argv[3:]]
began = time.perf_counter()
grade = grade_berkeley(Path(sys.argv[1]), bags, reference, BerkeleyInputs(ros=2), limits=limits)
print(time.perf_counter() - began, grade.checkpoints["1"], grade.checkpoints["2"])
"""


def grade_seconds(tree: Path, package: Path, cache: Path, bags: list[Path]) -> tuple[float, float]:
    """The wall seconds of one grading, and the CPU seconds of the grading process itself (what
    RUSAGE_CHILDREN counts of it: the sandboxes it starts are not reaped into it)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    argv = [sys.executable, "-c", GRADE, str(package), str(cache), *map(str, bags)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(argv, env=env, cwd=tree, capture_output=True, text=True, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    seconds, one, two = done.stdout.split()[-3:]
    print(f"    {tree}: {float(seconds):.2f} s wall, {cpu:.2f} s CPU (checkpoints {one}, {two})")
    return float(seconds), cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="a checkout of the kit before")
    parser.add_argument("--package", type=Path, default=PACKAGE)
    parser.add_argument("--bag", type=Path, action="append", default=[])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    trees = {"before": args.before.resolve(), "after": ROOT}
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
    with tempfile.TemporaryDirectory() as tmp:
        caches = {name: Path(tmp) / name for name in trees}
        print("warming each tree's reference cache")
        for name, tree in trees.items():
            grade_seconds(tree, args.package, caches[name], args.bag)
        for round_ in range(args.repeat):
            order = list(trees) if round_ % 2 == 0 else list(reversed(trees))
            print(f"round {round_ + 1}")
            for name in order:
                times[name].append(grade_seconds(trees[name], args.package, caches[name], args.bag))
    for index, what in ((0, "wall"), (1, "CPU")):
        before, after = (statistics.median(t[index] for t in times[n]) for n in trees)
        ratios = [a[index] / b[index] for a, b in zip(times["after"], times["before"], strict=True)]
        print(
            f"{what}: median before {before:.2f} s, after {after:.2f} s, after/before "
            f"{after / before:.3f} (per round: {', '.join(f'{r:.3f}' for r in ratios)})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
