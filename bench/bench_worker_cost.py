"""What a submission costs on a Dask worker against local's pool, in short batches taking turns.

    python bench/bench_worker_cost.py [--batches 6] [--batch 4] [--duration 5]
        [--submission tests/submissions/kth/percell_c.py] [--sandbox auto|limits]

bench_executors.py times whole gradings, two minutes each, one engine after the other; the VM this
was written on changes its own speed by up to 2x for tens of seconds at a time, more than the 10 %
an engine is allowed (and within seconds: two batches of the same work, one after the other, took
10.1 and 7.5 s). This one grades BATCH submissions two at a time, first in local's pool (two
threads of this process, sandbox slots 0 and 1, as `--executor local --jobs 2`), then on grade-all's
own 2-worker Dask LocalCluster (`--executor dask --jobs 2`), and so on BATCHES times, each
batch a few seconds long: the machine's drift weighs on both alike. Both run the grader's own
`grade_batch`; the cluster's start, the reference's load in each worker and the fan-out of a whole
class are left out (bench_executors.py has them).

Prints each batch's wall time, its slowness (bench/speed_probe.py: the CPU's speed during the batch
against the idle machine's at the start), the machine's busy CPU-seconds (/proc/stat) and, with
`--sandbox limits` (no bubblewrap: the sandboxed runs are this process's or a worker's children, so
their CPU time is counted; under bubblewrap it stays in bwrap's PID namespace), the CPU time of the
students' runs and of the grading processes themselves; then the medians, and the ratios of the raw
walls and of wall / slowness.

Measurements, not tests: nothing here asserts.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_executors import machine_cpu, make_class  # noqa: E402  # beside this file
from speed_probe import idle_loop_time, probing  # noqa: E402

from grader.classwork import executors  # noqa: E402
from grader.classwork.options import executor_options  # noqa: E402
from occugrid.cli import build_parser  # noqa: E402
from occugrid.cli import main as occugrid  # noqa: E402
from occugrid.commands.grade_all import _absolute_paths  # noqa: E402

FACTORY = "occugrid.commands.grade_all:kth_grader"


def _process_cpu() -> tuple[float, float]:
    """This process's children's CPU-seconds (the sandboxed runs it waited for) and its own."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    own = resource.getrusage(resource.RUSAGE_SELF)
    return children.ru_utime + children.ru_stime, own.ru_utime + own.ru_stime


def _warm(plan: executors.GradingPlan) -> None:
    executors.grader_for(plan)


def _grade_one(plan: executors.GradingPlan, item: executors.Work, slot: int) -> str:
    return executors.grade_batch(plan, [item], slot)[0].verdict


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, default=6)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument(
        "--submission", type=Path, default=ROOT / "tests/submissions/kth/percell_c.py"
    )
    parser.add_argument("--sandbox", choices=["auto", "limits"], default="auto")
    args = parser.parse_args()
    os.environ["OCCUGRID_SANDBOX"] = args.sandbox  # the workers inherit it

    engines = ("local", "dask")
    rows: dict[str, list[tuple[float, float, float, float, float]]] = {e: [] for e in engines}
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        bag = tmp / "short.bag"
        occugrid(
            ["sim", "kth", "--stage", "4", "--duration", str(args.duration), "--out", str(bag)]
        )
        folder = tmp / "class"
        make_class(folder, args.submission, args.batches * args.batch * len(engines))
        names = sorted(path.name for path in folder.iterdir())
        out = tmp / "out"
        command = ["grade-all", "kth", str(folder), "--bags", str(bag), "--out", str(out)]
        command += ["--cache", str(tmp / "cache"), "--executor", "dask", "--jobs", "2"]
        grade_args = _absolute_paths(build_parser().parse_args(command))
        plan = executors.GradingPlan("kth", FACTORY, grade_args, grade_args.retries)
        _warm(plan)  # the reference's runs, cached before either engine starts
        work = [(n, folder / n / "mapping.py", out / n) for n in names]
        with (
            executors._dask_client(executor_options(grade_args)) as client,  # grade-all's own
            ThreadPoolExecutor(max_workers=2) as pool,
        ):
            client.run(_warm, plan)  # each worker loads the reference's runs once, untimed
            idle_loop = idle_loop_time()

            def cpu(engine: str) -> tuple[float, float]:
                if engine == "local":
                    return _process_cpu()
                both = client.run(_process_cpu).values()
                return sum(c for c, _ in both), sum(o for _, o in both)

            for number in range(args.batches):
                for engine in engines if number % 2 == 0 else engines[::-1]:
                    batch, work = work[: args.batch], work[args.batch :]
                    (children0, own0), busy0 = cpu(engine), machine_cpu()[0]
                    samples: list[float] = []
                    with probing(samples):
                        start = time.perf_counter()
                        if engine == "local":
                            slots = [k % 2 for k in range(len(batch))]
                            verdicts = list(pool.map(_grade_one, [plan] * len(batch), batch, slots))
                        else:
                            futures = [
                                client.submit(_grade_one, plan, item, 0, pure=False)
                                for item in batch
                            ]
                            verdicts = client.gather(futures)
                        wall = time.perf_counter() - start
                        busy = machine_cpu()[0] - busy0
                        # before the probe, this process's child too, ends and is counted
                        children1, own1 = cpu(engine)
                    slowness = statistics.mean(samples) / idle_loop
                    row = (wall, busy, children1 - children0, own1 - own0, wall / slowness)
                    rows[engine].append(row)
                    print(
                        f"batch {number + 1} {engine:5s} wall {wall:5.2f} s, "
                        f"slowness {slowness:4.2f}, busy {busy:5.2f} s, "
                        f"students' runs {row[2]:5.2f} s, grading processes {row[3]:5.2f} s, "
                        f"grades {' '.join(sorted(set(verdicts)))}",
                        flush=True,
                    )
    print(
        f"\n{args.batches} batches of {args.batch} copies of {args.submission.name} per engine, "
        f"{args.duration:g} s of stage 4, sandbox {args.sandbox}, two at a time"
    )
    medians = {
        engine: [statistics.median(column) for column in zip(*rows[engine], strict=True)]
        for engine in engines
    }
    for engine in engines:
        wall, busy, children, own, steady = medians[engine]
        print(
            f"{engine:5s} median wall {wall:5.2f} s (wall / slowness {steady:5.2f} s), "
            f"busy {busy:5.2f} s, students' runs {children:5.2f} s, grading processes {own:5.2f} s"
        )
    wall_ratio = medians["local"][0] / medians["dask"][0]
    steady_ratio = medians["local"][4] / medians["dask"][4]
    busy_ratio = medians["dask"][1] / medians["local"][1]
    print(
        f"dask's throughput {wall_ratio:.2f} x local's ({steady_ratio:.2f} x by wall / slowness), "
        f"its busy CPU {busy_ratio:.2f} x local's"
    )


if __name__ == "__main__":
    main()
