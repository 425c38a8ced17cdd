"""Where a class's submissions are graded: this machine's pool, a Slurm job array (submitit) or a
Dask cluster (dask.distributed), behind one seam.

Every executor runs the same function on its workers, `grade_batch`: it builds the lab's grader
from the command's arguments (once per worker process, reading the reference's runs from the
cache the command filled before the fan-out, in the output folder every worker shares) and grades
each student with `grade_with_retries`, which writes the student's files. The executors only hand
out work, retry a worker that died (a killed Dask worker, a cancelled or preempted Slurm task) and
mark what still cannot be graded `not_gradable`. So every executor gives the same results.json
files and the same grades.csv.

Nothing a student's code wrote crosses to the controller: a worker returns the `Outcome`s the
trusted grader made (submitit and Dask pickle them between the grader's own processes).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import os
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grader.classwork.faults import (
    NOT_GRADABLE,
    RUNNING,
    Grader,
    Outcome,
    grade_with_retries,
    read_results,
    write_not_gradable,
)
from grader.classwork.options import ExecutorOptions
from occugrid.errors import OccugridError

INSTRUCTOR_EXTRA = "pip install 'occugrid[instructor]'"
# filesystems every node of a cluster sees the same (a local disk or tmpfs is each node's own)
SHARED_FILESYSTEMS = frozenset(
    {
        "nfs",
        "nfs4",
        "lustre",
        "gpfs",
        "beegfs",
        "cifs",
        "smb3",
        "ceph",
        "fuse.ceph",
        "glusterfs",
        "fuse.glusterfs",
        "panfs",
        "wekafs",
        "fuse.sshfs",
    }
)
SLURM_POLL_SECONDS = 2.0


@dataclass(frozen=True)
class GradingPlan:
    """How a worker builds the lab's grader: `factory` ("module:function") called with the
    command's arguments gives a `Grader`; `retries` tries more after a machine's fault."""

    lab: str
    factory: str
    args: argparse.Namespace
    retries: int

    def key(self) -> str:
        return f"{self.factory}:{sorted((k, repr(v)) for k, v in vars(self.args).items())}"


# (student, submission, the student's folder)
Work = tuple[str, Path, Path]
OnDone = Callable[[Outcome], None]

_graders: dict[str, Grader] = {}
_graders_lock = threading.Lock()


def grader_for(plan: GradingPlan) -> Grader:
    """The plan's grader, built once per process (the reference's runs load once per worker)."""
    key = plan.key()
    with _graders_lock:
        if key not in _graders:
            module, function = plan.factory.split(":")
            _graders[key] = getattr(importlib.import_module(module), function)(plan.args)
        return _graders[key]


def grade_batch(plan: GradingPlan, batch: list[Work], slot: int = 0) -> list[Outcome]:
    """What every executor runs on a worker: grade each student of `batch` in turn."""
    grade = grader_for(plan)
    return [
        grade_with_retries(
            grade, plan.lab, student, submission, folder, retries=plan.retries, slot=slot
        )
        for student, submission, folder in batch
    ]


def run_class(
    plan: GradingPlan, work: list[Work], options: ExecutorOptions, on_done: OnDone, out: Path
) -> None:
    """Grade `work` on the chosen executor; `on_done` hears of each student as they finish."""
    if options.name == "slurm":
        _run_slurm(plan, work, options, on_done, out)
    elif options.name == "dask":
        _run_dask(plan, work, options, on_done)
    else:
        _run_local(plan, work, options.jobs, on_done)


def check_executor(options: ExecutorOptions, folders: list[Path]) -> None:
    """What can be checked before any work is submitted: the extra is installed, the cluster
    answers, the folders are shared with its nodes."""
    if options.name == "slurm":
        _require("submitit", "slurm")
        if subprocess.run(["which", "sbatch"], capture_output=True, check=False).returncode:
            msg = "--executor slurm: sbatch is not on PATH (run grade-all on a Slurm login node)"
            raise OccugridError(msg)
        nodes = slurm_nodes()
        for folder in folders:
            check_shared(folder, mount_type(folder), nodes, socket.gethostname())
    elif options.name == "dask":
        _require("distributed", "dask")
        if options.dask_scheduler:
            with _dask_client(options):
                pass


def _require(module: str, executor: str) -> None:
    try:
        importlib.import_module(module)
    except ImportError:
        msg = f"--executor {executor} needs {module}, in the instructor extra: {INSTRUCTOR_EXTRA}"
        raise OccugridError(msg) from None


# -- local --------------------------------------------------------------------------------------


def _run_local(plan: GradingPlan, work: list[Work], jobs: int, on_done: OnDone) -> None:
    """Today's pool: `jobs` threads of this process, each with its own sandbox slot."""
    slots = list(range(jobs))
    lock = threading.Lock()

    def one(item: Work) -> Outcome:
        with lock:
            slot = slots.pop()
        try:
            return grade_batch(plan, [item], slot)[0]
        finally:
            with lock:
                slots.append(slot)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(one, item): item for item in work}
        for future in as_completed(futures):
            on_done(future.result())


# -- dask ---------------------------------------------------------------------------------------


# The LocalCluster's settings (its workers get them from the nanny). The first death of a worker
# fails its task at once (KilledWorker): the retries are counted here, per student, only for the
# tries that had started (not for a task that was only waiting on the worker that died). The rest
# quiet what a worker does besides its task: by default each samples its threads' stacks every
# 10 ms (the profile a dashboard shows), checks its event loop every 20 ms and polls its memory
# every 100 ms and the host every 500 ms; an idle 2-worker cluster burnt 16.6 and 18.1 % of a
# core so (psutil over its processes, 10 s), 2.1 % with these. A grading task is seconds long,
# its limits are the sandbox's: none of those samples is needed.
LOCAL_CLUSTER_CONFIG = {
    "distributed.scheduler.allowed-failures": 0,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "2s",
}


@contextlib.contextmanager
def _dask_client(options: ExecutorOptions) -> Iterator[Any]:
    import dask  # noqa: PLC0415  # the instructor extra
    from distributed import Client, LocalCluster  # noqa: PLC0415

    if options.dask_scheduler:
        try:
            client = Client(options.dask_scheduler, timeout=5)
        except OSError as exc:
            msg = (
                f"--dask-scheduler {options.dask_scheduler}: no scheduler answers there "
                f"({exc}); start one (dask scheduler) or check the address"
            )
            raise OccugridError(msg) from None
        with client:
            yield client
        return
    with (
        dask.config.set(LOCAL_CLUSTER_CONFIG),
        LocalCluster(
            n_workers=options.jobs,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            host="127.0.0.1",
        ) as cluster,
        Client(cluster) as client,
    ):
        client.wait_for_workers(options.jobs)  # else the first worker up takes every task
        yield client


# a task lost this many times before it even started is given up (a cluster that cannot run it)
UNSTARTED_LIMIT = 5


def _run_dask(plan: GradingPlan, work: list[Work], options: ExecutorOptions, on_done: OnDone):
    from distributed import as_completed as dask_completed  # noqa: PLC0415

    with _dask_client(options) as client:
        tries = {student: 0 for student, _, _ in work}
        unstarted = dict.fromkeys(tries, 0)
        futures: dict[Any, Work] = {}

        def submit(item: Work) -> Any:
            student = item[0]
            key = f"grade-{student}-{tries[student]}-{unstarted[student]}"
            future = client.submit(grade_batch, plan, [item], key=key, pure=False)
            futures[future] = item
            return future

        pending = dask_completed([submit(item) for item in work])
        for future in pending:
            item = futures.pop(future)
            student, _, folder = item
            try:
                outcome = future.result()[0]
            except Exception as exc:  # its worker died (KilledWorker) or was lost
                started = (folder / RUNNING).exists()  # the try the dead worker left behind
                (folder / RUNNING).unlink(missing_ok=True)
                tries[student] += started
                unstarted[student] += not started
                if tries[student] <= plan.retries and unstarted[student] < UNSTARTED_LIMIT:
                    pending.add(submit(item))
                    continue
                what = "died on every try" if type(exc).__name__ == "KilledWorker" else "failed"
                reason = f"its worker {what} ({type(exc).__name__}: {_first_line(exc)})"
                write_not_gradable(plan.lab, folder, reason)
                outcome = Outcome(student, NOT_GRADABLE, "not gradable", reason, tries[student])
            on_done(outcome)


# -- slurm --------------------------------------------------------------------------------------


def slurm_nodes() -> set[str]:
    """The short host names of the cluster's nodes (sinfo)."""
    done = subprocess.run(
        ["sinfo", "--noheader", "--format=%n"], capture_output=True, text=True, check=False
    )
    if done.returncode:
        lines = done.stderr.strip().splitlines() or [f"exit status {done.returncode}"]
        msg = f"--executor slurm: sinfo failed ({lines[-1]}): is slurmctld reachable?"
        raise OccugridError(msg)
    return {line.strip().split(".")[0] for line in done.stdout.splitlines() if line.strip()}


def mount_type(path: Path) -> str:
    """The filesystem type of the mount that holds `path` (/proc/mounts), else "unknown"."""
    target = os.path.realpath(path)
    best, kind = "", "unknown"
    with contextlib.suppress(OSError), open("/proc/mounts") as mounts:
        for line in mounts:
            fields = line.split()
            if len(fields) < 3:
                continue
            point = fields[1].replace("\\040", " ")
            inside = target == point or target.startswith(point.rstrip("/") + "/")
            if inside and len(point) >= len(best):
                best, kind = point, fields[2]
    return kind


def check_shared(folder: Path, fs_type: str, nodes: set[str], host: str) -> None:
    """A folder the workers read or write must be one they see: on a shared filesystem, or on
    a cluster whose only node is this machine."""
    if fs_type in SHARED_FILESYSTEMS or nodes <= {host.split(".", maxsplit=1)[0]}:
        return
    listed = ", ".join(sorted(nodes)) or "none"
    msg = (
        f"{folder} is on a {fs_type} filesystem of this machine, which the Slurm nodes "
        f"({listed}) do not share: put it on a shared filesystem (NFS, Lustre, GPFS, BeeGFS...) "
        "and run again"
    )
    raise OccugridError(msg)


def _slurm_executor(options: ExecutorOptions, folder: Path) -> Any:
    import submitit  # noqa: PLC0415  # the instructor extra

    executor = submitit.AutoExecutor(folder=folder, cluster="slurm")
    parameters: dict[str, Any] = {
        "timeout_min": options.slurm_time,
        "cpus_per_task": options.slurm_cpus,
        "slurm_job_name": "occugrid-grade",
    }
    if options.slurm_partition:
        parameters["slurm_partition"] = options.slurm_partition
    if options.slurm_mem:
        parameters["slurm_mem"] = options.slurm_mem
    executor.update_parameters(**parameters)
    return executor


def _run_slurm(
    plan: GradingPlan, work: list[Work], options: ExecutorOptions, on_done: OnDone, out: Path
) -> None:
    """A job array of `per_task` students per task; a task that did not finish (cancelled,
    timed out, preempted, its node lost) has its unfinished students submitted again, `retries`
    times more, and then they are not gradable.

    A task is over when it left its result or is no longer in the queue (squeue), so that a lost
    task is seen on a cluster without accounting (sacct) too."""
    import submitit  # noqa: PLC0415

    # a folder of this run's own: a restarted cluster numbers its jobs from 1 again
    executor = _slurm_executor(options, out / ".submitit" / time.strftime("%Y%m%dT%H%M%S"))
    pending = list(work)
    reported: set[str] = set()

    def report(student: str, data: dict[str, Any], outcome: Outcome | None = None) -> None:
        if student not in reported:
            reported.add(student)
            on_done(outcome or _outcome_from(student, data))

    for round_number in range(plan.retries + 1):
        size = options.per_task
        chunks = [pending[i : i + size] for i in range(0, len(pending), size)]
        try:
            # submitit prints sbatch's complaint itself: it goes into our one line instead
            with contextlib.redirect_stderr(io.StringIO()):
                jobs = executor.map_array(grade_batch, [plan] * len(chunks), chunks)
        except submitit.core.utils.FailedJobError as exc:
            lines = str(exc).strip().splitlines()
            msg = (
                f"Slurm rejected the job array ({lines[-1] if lines else 'sbatch failed'}): "
                "check --slurm-partition, --slurm-time, --slurm-mem and --slurm-cpus"
            )
            raise OccugridError(msg) from None
        array_id = jobs[0].job_id.split("_")[0]
        print(f"submitted Slurm job array {array_id} ({len(jobs)} tasks)")
        lost: list[tuple[Work, str]] = []
        waiting = dict(enumerate(zip(jobs, chunks, strict=True)))
        gone: dict[int, int] = {}  # polls a task has been out of the queue without a result
        while waiting:
            # a task's students are reported when it ends, with what each try came to
            live = _queued_tasks(array_id)
            for index, (job, chunk) in list(waiting.items()):
                finished = job.paths.result_pickle.exists()
                if not finished and job.job_id in live:
                    continue
                if not finished:
                    gone[index] = gone.get(index, 0) + 1
                    if gone[index] < 3:  # the result file may reach this node a moment later
                        continue
                del waiting[index]
                outcomes: dict[str, Outcome] = {}
                why = f"Slurm task {job.job_id} left no results"
                if finished:
                    try:
                        outcomes = {o.student: o for o in job.result()}
                    except submitit.core.utils.UncompletedJobError as exc:
                        why = f"Slurm task {job.job_id} failed ({_first_line(exc)})"
                else:
                    why = f"Slurm task {job.job_id} ended unfinished ({_task_state(job.job_id)})"
                for item in chunk:
                    data = read_results(item[2])
                    if data is None:
                        lost.append((item, why))
                    else:
                        report(item[0], data, outcomes.get(item[0]))
            if waiting:
                time.sleep(SLURM_POLL_SECONDS)
        if not lost:
            return
        if round_number < plan.retries:
            print(f"resubmitting {len(lost)} students whose Slurm tasks did not finish")
            pending = [item for item, _ in lost]
            continue
        for (student, _, folder), why in lost:
            reason = f"{why}, on all {plan.retries + 1} tries"
            write_not_gradable(plan.lab, folder, reason)
            on_done(Outcome(student, NOT_GRADABLE, "not gradable", reason, plan.retries + 1))


def _queued_tasks(array_id: str) -> set[str]:
    """The array's tasks still pending, running or completing ("12_3"), by squeue."""
    done = subprocess.run(
        ["squeue", "--noheader", "--array", f"--jobs={array_id}", "--format=%i"],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode:  # a job no longer known (purged after MinJobAge): nothing queued
        return set()
    return {line.strip() for line in done.stdout.splitlines() if line.strip()}


def _task_state(task_id: str) -> str:
    """How Slurm says a task ended ("CANCELLED", "TIMEOUT", "PREEMPTED", "NODE_FAIL"...)."""
    done = subprocess.run(
        ["scontrol", "--oneliner", "show", "job", task_id],
        capture_output=True,
        text=True,
        check=False,
    )
    fields = dict(f.split("=", 1) for f in done.stdout.split() if "=" in f)
    state = fields.get("JobState", "its state is no longer known")
    reason = fields.get("Reason", "None")
    return state if reason in ("None", "") else f"{state}, {reason}"


def _outcome_from(student: str, data: dict[str, Any]) -> Outcome:
    extra = data["extra_data"]
    status = str(extra.get("status", "graded"))
    if status == NOT_GRADABLE:
        return Outcome(student, status, "not gradable", str(extra.get("status_reason", "")))
    if "grade" in extra:
        verdict = str(extra["grade"])
    else:
        marks = extra.get("checkpoints", {})
        verdict = ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in sorted(marks.items()))
    return Outcome(student, status, verdict)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
