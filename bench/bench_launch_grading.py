"""Benchmark: grading one ROS 2 package before and after issue 17 (its own launch file and entry
point, the reference with the values it hands), side by side in one run.

    git archive <commit> | tar -x -C /tmp/before   # e.g. fd9399e^, the kit before issue 17
    python bench/bench_launch_grading.py --before /tmp/before [--repeat 7] [--bag BAG]

Each round grades the same package (default tests/submissions/berkeley_ros2/perray_walk, which
carries its own demo.launch.xml) once with the kit at --before and once with this one, in
alternating order, each in a fresh `python` whose imports come from that tree, with a warm
reference cache of its own (a first, untimed grade fills it). Three figures per grading:

- sandbox CPU: the CPU seconds of every process the grading started (the sandboxed runs of
  both checkpoints, bubblewrap), sampled from /proc every 20 ms by this script (the sandbox's
  own `os.wait4` figure misses them: bubblewrap's processes are not reaped into it); what
  running the student's launch file costs, the steadiest figure on a shared machine, and the
  one the issue's 5 % bears on;
- grader CPU: the grading process's own CPU seconds (`RUSAGE_SELF` inside it);
- wall: the grading's wall seconds, which another developer's load moves most.

Prints each round's figures, and per figure the median of each tree, their ratio (after /
before; the issue asks at most 1.05) and the spread of the per-round ratios (min, max). A
measurement, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "tests" / "submissions" / "berkeley_ros2" / "perray_walk"
FIGURES = ("sandbox CPU", "grader CPU", "wall")
TICK = 1 / os.sysconf("SC_CLK_TCK")
SAMPLE_SECONDS = 0.02

GRADE = """
import resource, sys, time
from pathlib import Path
from grader.berkeley.grade import BerkeleyInputs, BerkeleyReference, grade_berkeley
from grader.sandbox import Limits
from occugrid import paths
limits = Limits(wall_seconds=300, startup_seconds=30, first_callback_seconds=30)
reference = BerkeleyReference(paths.reference_solution("berkeley_ros2"), Path(sys.argv[2]),
                              limits, ros=2)
bags = [Path(b) for b in sys.argv[3:]]
began, cpu = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF)
grade = grade_berkeley(Path(sys.argv[1]), bags, reference, BerkeleyInputs(ros=2), limits=limits)
wall, end = time.perf_counter() - began, resource.getrusage(resource.RUSAGE_SELF)
own = end.ru_utime - cpu.ru_utime + end.ru_stime - cpu.ru_stime
print(own, wall, grade.checkpoints["1"], grade.checkpoints["2"])
"""


def _processes() -> dict[int, tuple[int, int, int]]:
    """Every process's pid -> (its parent's pid, its start time, its CPU ticks so far)."""
    found = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            text = Path(f"/proc/{name}/stat").read_text()
        except OSError:  # it ended meanwhile
            continue
        fields = text[text.rindex(")") + 2 :].split()  # from field 3, state, on
        found[int(name)] = (int(fields[1]), int(fields[19]), int(fields[11]) + int(fields[12]))
    return found


def descendants_cpu(root: int, stop: threading.Event) -> dict[tuple[int, int], int]:
    """Until `stop`: the last CPU ticks seen of each process below `root` ((pid, start) ->
    ticks), sampled every `SAMPLE_SECONDS` (what a process spends in its last sample's time
    is missed, alike before and after)."""
    seen: dict[tuple[int, int], int] = {}
    while not stop.is_set():
        table = _processes()
        for pid, (_, start, ticks) in table.items():
            up = pid
            while up in table and up not in (root, 0, 1):
                up = table[up][0]
            if up == root and pid != root:
                seen[(pid, start)] = max(seen.get((pid, start), 0), ticks)
        stop.wait(SAMPLE_SECONDS)
    return seen


def grade_figures(tree: Path, package: Path, cache: Path, bags: list[Path]) -> tuple[float, ...]:
    """One grading's sandbox CPU, grader CPU and wall seconds (`FIGURES`)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    argv = [sys.executable, "-c", GRADE, str(package), str(cache), *map(str, bags)]
    process = subprocess.Popen(argv, env=env, cwd=tree, stdout=subprocess.PIPE, text=True)
    stop, seen = threading.Event(), {}
    sampler = threading.Thread(
        target=lambda: seen.update(descendants_cpu(process.pid, stop)), daemon=True
    )
    sampler.start()
    out, _ = process.communicate()
    stop.set()
    sampler.join()
    if process.returncode != 0:
        raise subprocess.CalledProcessError(process.returncode, argv, out)
    *figures, one, two = out.split()[-4:]
    values = (sum(seen.values()) * TICK, *(float(f) for f in figures))
    shown = ", ".join(f"{v:.2f} s {name}" for v, name in zip(values, FIGURES, strict=True))
    print(f"    {tree}: {shown} (checkpoints {one}, {two})", flush=True)
    return values


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="a checkout of the kit before")
    parser.add_argument("--package", type=Path, default=PACKAGE)
    parser.add_argument("--bag", type=Path, action="append", default=[])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    trees = {"before": args.before.resolve(), "after": ROOT}
    times: dict[str, list[tuple[float, ...]]] = {name: [] for name in trees}
    with tempfile.TemporaryDirectory() as tmp:
        caches = {name: Path(tmp) / name for name in trees}
        print("warming each tree's reference cache")
        for name, tree in trees.items():
            grade_figures(tree, args.package, caches[name], args.bag)
        for round_ in range(args.repeat):
            order = list(trees) if round_ % 2 == 0 else list(reversed(trees))
            print(f"round {round_ + 1}")
            for name in order:
                times[name].append(grade_figures(trees[name], args.package, caches[name], args.bag))
    for index, what in enumerate(FIGURES):
        before, after = (statistics.median(t[index] for t in times[n]) for n in trees)
        ratios = [a[index] / b[index] for a, b in zip(times["after"], times["before"], strict=True)]
        print(
            f"{what}: median before {before:.2f} s, after {after:.2f} s, after/before "
            f"{after / before:.3f}; per-round ratios median {statistics.median(ratios):.3f}, "
            f"min {min(ratios):.3f}, max {max(ratios):.3f} ({len(ratios)} rounds)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
