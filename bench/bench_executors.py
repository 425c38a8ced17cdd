"""Benchmark grade-all's executors side by side: the same class on `local --jobs 2`, a Dask
LocalCluster of 2 workers and the single-node Slurm of tests/slurm_local.py (2 CPUs, one array
task per CPU at a time), each from an empty output folder with the reference's runs cached.

    python bench/bench_executors.py [--copies 40] [--per-task 10] [--duration 10] [--rounds 3]
        [--submission tests/submissions/kth/percell_c.py] [--executors local dask slurm]

The class is COPIES copies of SUBMISSION (a C submission by default: no hint variants to run),
graded on DURATION seconds of stage 4 (5 s: a median 2.75 worker-seconds a submission alone on
the machine, 3.4 with both cores busy; 10 s about twice that; at 3 s a submission costs 1.3 s and
an engine's fixed start, its workers' imports and the reference's load in each, weighs more than
in any real class).

The engines take turns, ROUNDS times, each round starting with the next engine (local, dask,
slurm; dask, slurm, local; slurm, local, dask; ...), so that a machine whose load or speed
changes during the run weighs on each alike; each engine's figure is its median round.

Prints each executor's wall time per round, its median, throughput in submissions per minute and
the ratio to local's (the issue asks each within 10 % of local), and whether every round's
grades.csv equals local's; and the machine's busy and idle CPU-seconds during each
grading (/proc/stat): idle is what the engine left unused of the cores (its start, its polls,
the last students' tail), busy moves with the VM's own speed as much as with the engine. Slurm
needs root and Debian's slurmctld, slurmd and munge (it is left out with the reason otherwise).

The VM this was written on changes its own speed by up to 2x for tens of seconds at a time (the
same student's grading alone on the machine: 2.4 s, then 5.6 s a minute later), which moves a
2-minute round by more than the 10 % asked of an engine. So bench/speed_probe.py samples the CPU's
speed all through each grading; each round prints its `slowness` (1: the idle machine's speed at
the start) and the summary adds each engine's median of wall / slowness beside the raw median, and
each engine's wall at equal machine speed (a least-squares fit of every grading's wall on its
slowness, one slope for all and one intercept per engine). The probe costs about 1 % of one core,
the same in every engine's round. `bench/bench_worker_cost.py` compares Dask's and local's
per-submission cost in batches a few seconds long instead, taking turns.

Measurements, not tests: nothing here asserts.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from speed_probe import idle_loop_time, probing  # noqa: E402  # beside this file

from occugrid.cli import main as occugrid  # noqa: E402
from tests.slurm_local import local_slurm, why_not  # noqa: E402

EXECUTOR_ARGS = {
    "local": ["--executor", "local", "--jobs", "2"],
    "dask": ["--executor", "dask", "--jobs", "2"],
    "slurm": ["--executor", "slurm", "--slurm-cpus", "1"],
}


def make_class(folder: Path, submission: Path, copies: int) -> Path:
    """A class of `copies` students (student000, ...) handing in the same `submission`."""
    for k in range(copies):
        (folder / f"student{k:03d}").mkdir(parents=True)
        shutil.copy(submission, folder / f"student{k:03d}" / "mapping.py")
    return folder


def machine_cpu() -> tuple[float, float]:
    """The machine's busy and idle CPU-seconds so far, over every core (/proc/stat)."""
    with open("/proc/stat") as handle:
        ticks = [int(t) for t in handle.readline().split()[1:]]
    hz = os.sysconf("SC_CLK_TCK")
    idle = ticks[3] + ticks[4]  # idle, iowait
    return (sum(ticks[:8]) - idle) / hz, idle / hz


def _grade(
    tmp: Path, name: str, base: list[str], extra: list[str], round_number: int
) -> tuple[float, str, float, float, float]:
    """A grading's wall time, grades.csv, the busy and idle CPU-seconds of the machine during it
    (idle: what the engine left unused of the cores) and the probe's mean loop time."""
    out = tmp / f"out-{name}-{round_number}"
    samples: list[float] = []
    with probing(samples):
        busy0, idle0 = machine_cpu()
        t0 = time.perf_counter()
        status = occugrid([*base, "--out", str(out), *EXECUTOR_ARGS[name], *extra])
        wall = time.perf_counter() - t0
        busy1, idle1 = machine_cpu()
    if status != 0:
        raise SystemExit(f"{name}: grade-all exited with {status}")
    book = (out / "grades.csv").read_text()
    return wall, book, busy1 - busy0, idle1 - idle0, statistics.mean(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=40)
    parser.add_argument("--per-task", type=int, default=10)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument(
        "--submission", type=Path, default=ROOT / "tests/submissions/kth/percell_c.py"
    )
    parser.add_argument("--executors", nargs="+", default=list(EXECUTOR_ARGS))
    args = parser.parse_args()
    walls: dict[str, list[float]] = {name: [] for name in args.executors}
    books: dict[str, list[str]] = {name: [] for name in args.executors}
    busy: dict[str, list[float]] = {name: [] for name in args.executors}
    idle: dict[str, list[float]] = {name: [] for name in args.executors}
    slowness: dict[str, list[float]] = {name: [] for name in args.executors}
    with tempfile.TemporaryDirectory() as name, contextlib.ExitStack() as stack:
        tmp = Path(name)
        bag = tmp / "short.bag"
        occugrid(
            ["sim", "kth", "--stage", "4", "--duration", str(args.duration), "--out", str(bag)]
        )
        folder = make_class(tmp / "class", args.submission, args.copies)
        cache = tmp / "cache"
        base = ["grade-all", "kth", str(folder), "--bags", str(bag), "--cache", str(cache)]
        # the reference's runs, once, outside every timing
        occugrid([*base, "--out", str(tmp / "warm"), "--only", "student000"])
        if "slurm" in walls:
            reason = why_not()
            if reason:
                print(f"slurm: left out ({reason})")
                del walls["slurm"]
            else:  # one cluster for every round: its start is not the grading's
                os.environ.update(stack.enter_context(local_slurm(tmp / "slurm")))
        engines = list(walls)
        idle_loop = idle_loop_time()
        print(f"speed probe: {idle_loop * 1000:.2f} ms a loop on the idle machine")
        for round_number in range(args.rounds):
            # each round starts with the next engine: none always follows the same one
            turn = round_number % len(engines)
            for executor in engines[turn:] + engines[:turn]:
                times = walls[executor]
                extra = ["--per-task", str(args.per_task)] if executor == "slurm" else []
                wall, book, used, unused, loop = _grade(tmp, executor, base, extra, round_number)
                slowness[executor].append(loop / idle_loop)
                times.append(wall)
                books[executor].append(book)
                busy[executor].append(used)
                idle[executor].append(unused)
                print(
                    f"round {round_number + 1}: {executor} {wall:.1f} s, "
                    f"CPU busy {used:.1f} s, idle {unused:.1f} s, "
                    f"slowness {loop / idle_loop:.2f}"
                )
    median = {executor: statistics.median(times) for executor, times in walls.items()}
    print(
        f"\n{args.copies} copies of {args.submission.name}, {args.duration:g} s of stage 4, "
        f"{args.rounds} rounds taking turns, Slurm --per-task {args.per_task}"
    )
    # a round's wall time at the idle machine's speed
    steady = {
        executor: statistics.median(t / k for t, k in zip(times, slowness[executor], strict=True))
        for executor, times in walls.items()
    }
    local = median.get("local")
    for executor, wall in median.items():
        rounds = ", ".join(f"{t:.1f}" for t in walls[executor])
        per_minute = args.copies / wall * 60
        line = f"{executor:6s} median {wall:6.1f} s ({rounds})  {per_minute:6.1f} submissions/min"
        if local is not None:
            same = all(book == books["local"][0] for book in books[executor])
            line += f"  throughput {local / wall:.2f} x local's"
            line += "  grades.csv same as local's" if same else "  grades.csv DIFFERS"
        print(line)
        print(
            f"{'':6s} median CPU busy {statistics.median(busy[executor]):.1f} s, "
            f"idle {statistics.median(idle[executor]):.1f} s "
            f"(idle per round: {', '.join(f'{t:.1f}' for t in idle[executor])})"
        )
        line = (
            f"{'':6s} slowness per round {', '.join(f'{k:.2f}' for k in slowness[executor])}; "
            f"median of wall / slowness {steady[executor]:.1f} s"
        )
        if local is not None:
            line += f", throughput {steady['local'] / steady[executor]:.2f} x local's"
        print(line)
    if local is not None and len(walls) > 1:
        at_speed = _at_equal_speed(walls, slowness)
        print(
            "at equal machine speed (every grading's wall against its slowness, least squares "
            "with one slope and one intercept per engine, at the runs' mean slowness): "
            + ", ".join(
                f"{executor} {wall:.1f} s ({at_speed['local'] / wall:.2f} x local's)"
                for executor, wall in at_speed.items()
            )
        )


def _at_equal_speed(
    walls: dict[str, list[float]], slowness: dict[str, list[float]]
) -> dict[str, float]:
    """Each engine's wall time at the mean slowness of every grading of the run, from the fit
    wall = slope * slowness + intercept[engine] (the machine's drift is the same for all, the
    engine shifts it)."""
    import numpy as np  # noqa: PLC0415

    engines = list(walls)
    rows, targets = [], []
    for number, engine in enumerate(engines):
        for wall, k in zip(walls[engine], slowness[engine], strict=True):
            rows.append([k, *(float(number == other) for other in range(len(engines)))])
            targets.append(wall)
    fit, *_ = np.linalg.lstsq(np.array(rows), np.array(targets), rcond=None)
    mean = float(np.mean([k for engine in engines for k in slowness[engine]]))
    return {engine: float(fit[0] * mean + fit[1 + n]) for n, engine in enumerate(engines)}


if __name__ == "__main__":
    main()
