"""grade-all's options for a class: the executor and its settings, retries, regrades; parsed
and checked here, light to import (every `occugrid --help` builds the parser).

It never grades: grader.classwork.executors does, with what this module checked.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from occugrid.errors import OccugridError

EXECUTORS = ("local", "slurm", "dask")
REGRADE_CHOICES = ("all", "failed", "not_gradable")


@dataclass
class ExecutorOptions:
    """The command line's choice of executor and its settings."""

    name: str = "local"
    jobs: int = 1
    per_task: int = 1
    slurm_partition: str | None = None
    slurm_time: int = 60
    slurm_mem: str | None = None
    slurm_cpus: int = 1
    dask_scheduler: str | None = None


def add_class_arguments(parser: argparse.ArgumentParser) -> None:
    """grade-all's --only and --regrade, --executor and its settings, --retries."""
    parser.add_argument(
        "--only",
        nargs="+",
        metavar="NAME",
        help="grade only these students (their earlier grades, if any, go to "
        "DIR/<student>/history/ and are graded again)",
    )
    parser.add_argument(
        "--regrade",
        choices=REGRADE_CHOICES,
        help="grade again the finished students that are: all, failed (F, or a checkpoint "
        "missed), not_gradable; the grades replaced go to DIR/<student>/history/<time>/, "
        "what was regraded to DIR/grade-all.log",
    )
    group = parser.add_argument_group(
        "executors", "where the submissions are graded (slurm and dask need the instructor extra)"
    )
    group.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local: this machine, --jobs at a time (default); slurm: a Slurm job array "
        "through submitit (DIR must be on a filesystem the nodes share); dask: a "
        "dask.distributed cluster (--dask-scheduler, or a local one of --jobs workers)",
    )
    group.add_argument(
        "--retries",
        type=int,
        default=2,
        help="tries more for a submission whose run was killed from outside or whose worker "
        "died, before it is marked not gradable (default 2)",
    )
    group.add_argument(
        "--per-task",
        type=int,
        default=1,
        metavar="K",
        help="slurm: submissions graded by one array task, one after another; a task done "
        "with its own takes over those no task has started (default 1; a class of 5,000 with "
        "K=5 stays under Slurm's default MaxArraySize of 1001)",
    )
    group.add_argument("--slurm-partition", help="slurm: the partition (default: the cluster's)")
    group.add_argument(
        "--slurm-time",
        type=int,
        default=60,
        metavar="MINUTES",
        help="slurm: the time limit of one array task (default 60)",
    )
    group.add_argument("--slurm-mem", metavar="SIZE", help="slurm: memory per task, e.g. 4G")
    group.add_argument("--slurm-cpus", type=int, default=1, help="slurm: CPUs per task (default 1)")
    group.add_argument(
        "--dask-scheduler",
        metavar="ADDRESS",
        help="dask: the scheduler's address (tcp://host:8786); default: a LocalCluster of "
        "--jobs workers on this machine",
    )


def executor_options(args: argparse.Namespace) -> ExecutorOptions:
    """The options, checked: a bad value is an error before any work starts."""
    for flag, value in (("--jobs", args.jobs), ("--per-task", args.per_task)):
        if value < 1:
            msg = f"{flag} must be at least 1"
            raise OccugridError(msg)
    if args.retries < 0:
        msg = "--retries must be 0 or more"
        raise OccugridError(msg)
    if args.slurm_time < 1 or args.slurm_cpus < 1:
        msg = "--slurm-time and --slurm-cpus must be at least 1"
        raise OccugridError(msg)
    return ExecutorOptions(
        name=args.executor,
        jobs=args.jobs,
        per_task=args.per_task,
        slurm_partition=args.slurm_partition,
        slurm_time=args.slurm_time,
        slurm_mem=args.slurm_mem,
        slurm_cpus=args.slurm_cpus,
        dask_scheduler=args.dask_scheduler,
    )
