"""Where a class's submissions are graded: this machine's pool, a Slurm job array (submitit) or a
Dask cluster (dask.distributed), behind one seam.

Every executor grades on its workers the same way (`grade_batch`, and `grade_claimed` for a Slurm
array task, which pulls the students no task has started): it builds the lab's grader from the
command's arguments (once per worker process, reading the reference's runs from the cache the
command filled before the fan-out, in the output folder every worker shares) and grades each
student with `grade_with_retries`, which writes the student's files. The executors only hand
out work, retry a worker that died (a killed Dask worker, a cancelled or preempted Slurm task) and
mark what still cannot be graded `not_gradable`. So every executor gives the same results.json
files and the same grades.csv.

Nothing a student's code wrote crosses to the controller: a worker returns the `Outcome`s the
trusted grader made (submitit and Dask pickle them between the grader's own processes; a Slurm
task also writes them as JSON lines for the progress line).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import os
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass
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
from grader.results import read_json_object, write_json_atomically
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
    """A job array of `per_task` students per task, each task then taking over the students no
    task has started (`grade_claimed`); the students a task took and did not finish (cancelled,
    timed out, preempted, its node lost) are submitted again, `retries` times more, and then they
    are not gradable. Once every student is graded, the tasks still waiting are cancelled.

    A task is over when it left its result or is no longer in the queue (squeue), so that a lost
    task is seen on a cluster without accounting (sacct) too."""
    import submitit  # noqa: PLC0415

    _cancel_earlier_arrays(out)
    # a folder of this run's own: a restarted cluster numbers its jobs from 1 again
    executor = _slurm_executor(options, out / ".submitit" / time.strftime("%Y%m%dT%H%M%S"))
    pending = list(work)
    reported: set[str] = set()

    def report(student: str, data: dict[str, Any], outcome: Outcome | None = None) -> None:
        if student not in reported:
            reported.add(student)
            on_done(outcome or _outcome_from(student, data))

    for round_number in range(plan.retries + 1):
        for _, _, folder in pending:  # a claim left by an interrupted grade-all
            (folder / CLAIM).unlink(missing_ok=True)
        work_file = executor.folder / f"work-{round_number}.json"
        write_json_atomically([[s, str(p), str(f)] for s, p, f in pending], work_file)
        size = options.per_task
        chunks = [pending[i : i + size] for i in range(0, len(pending), size)]
        try:
            # submitit prints sbatch's complaint itself: it goes into our one line instead
            with contextlib.redirect_stderr(io.StringIO()):
                jobs = executor.map_array(
                    grade_claimed, [plan] * len(chunks), chunks, [str(work_file)] * len(chunks)
                )
        except submitit.core.utils.FailedJobError as exc:
            lines = str(exc).strip().splitlines()
            msg = (
                f"Slurm rejected the job array ({lines[-1] if lines else 'sbatch failed'}): "
                "check --slurm-partition, --slurm-time, --slurm-mem and --slurm-cpus"
            )
            raise OccugridError(msg) from None
        array_id = jobs[0].job_id.split("_")[0]
        print(f"submitted Slurm job array {array_id} ({len(jobs)} tasks)")
        home = {
            item[0]: job.job_id for job, chunk in zip(jobs, chunks, strict=True) for item in chunk
        }
        unreported = {item[0]: item for item in pending}
        try:
            with _stop_signals_raise():
                ended = _watch_round(
                    jobs, array_id, work_file=work_file, unreported=unreported, say=report
                )
        except BaseException:  # grade-all stopped (Ctrl-C, a SIGTERM): its tasks stop with it
            _cancel(array_id)
            raise
        lost: list[tuple[Work, str]] = []
        for student, item in unreported.items():
            data = read_results(item[2])
            if data is not None:  # graded, and its task ended before it could say so
                report(student, data)
                continue
            taken = read_claim(item[2]) or {}
            task = str(taken.get("task", home[student]))
            lost.append((item, ended.get(task) or f"Slurm task {task} left no results"))
        for _, _, folder in pending:
            (folder / CLAIM).unlink(missing_ok=True)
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


# in a student's folder while a Slurm round runs: JSON {task, host, pid}, the array task that
# took the student; removed when the round ends
CLAIM = ".claim"


# how long the tasks of an earlier grade-all get to leave the queue once cancelled
EARLIER_CANCEL_SECONDS = 120.0


def earlier_arrays(out: Path) -> list[str]:
    """The job arrays earlier grade-alls of `out` submitted that Slurm still holds: one killed
    where it could not cancel them (kill -9, the OOM killer, a login node lost). An array counts
    only if squeue lists its batch script in that run's own folder (`out/.submitit/<time>/`):
    a restarted cluster numbers its jobs from 1 again, and another user's job is never taken."""
    found = []
    for script in sorted((out / ".submitit").glob("*/*_submission.sh")):
        array = script.name.split("_")[0]
        done = subprocess.run(
            ["squeue", "--noheader", f"--jobs={array}", "--format=%o"],
            capture_output=True,
            text=True,
            check=False,
        )
        commands = {Path(line.strip()).parent.resolve() for line in done.stdout.splitlines()}
        if not done.returncode and script.parent.resolve() in commands:
            found.append(array)
    return found


def _cancel_earlier_arrays(out: Path) -> None:
    """Cancel what an earlier grade-all of `out` left grading, and wait until it is gone: its
    tasks would go on taking students of the new run (and, their claims cleared, grade them a
    second time at once)."""
    earlier = earlier_arrays(out)
    if not earlier:
        return
    print(
        f"cancelling Slurm job array {', '.join(earlier)}: an earlier grade-all of {out} "
        "left it grading (that grade-all was stopped before it could cancel it)"
    )
    for array in earlier:
        _cancel(array)
    deadline = time.monotonic() + EARLIER_CANCEL_SECONDS
    while any(_queued_tasks(array) for array in earlier):
        if time.monotonic() > deadline:
            msg = (
                f"Slurm job array {', '.join(earlier)} of an earlier grade-all of {out} is still "
                f"queued {EARLIER_CANCEL_SECONDS:g} s after scancel; run grade-all again once "
                "squeue no longer lists it"
            )
            raise OccugridError(msg)
        time.sleep(SLURM_POLL_SECONDS)


def slurm_task_id() -> str:
    """This array task's id as squeue shows it ("12_3")."""
    array, index = os.environ.get("SLURM_ARRAY_JOB_ID"), os.environ.get("SLURM_ARRAY_TASK_ID")
    if array and index:
        return f"{array}_{index}"
    return os.environ.get("SLURM_JOB_ID", f"pid {os.getpid()}")


def claim(folder: Path, task: str) -> bool:
    """Take a student for this task: true for the one task that creates the claim (O_EXCL, atomic
    on NFS too), false when another has it or the student is already graded.

    The claim is tried first: every task walks the whole round, and a taken student (the most,
    late in a round) then costs one failed open, not a read of its results.json."""
    folder.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(folder / CLAIM, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    with os.fdopen(fd, "w") as handle:
        json.dump({"task": task, "host": socket.gethostname(), "pid": os.getpid()}, handle)
    if read_results(folder) is not None:  # graded in a round that has ended (its claim gone)
        (folder / CLAIM).unlink(missing_ok=True)
        return False
    return True


def read_claim(folder: Path) -> dict[str, Any] | None:
    """A student's claim, None when there is none (or it is being written)."""
    return read_json_object(folder / CLAIM)


def outcomes_file(work_file: Path, task: str) -> Path:
    """Where an array task writes what each of its students came to, a JSON line each."""
    return work_file.with_name(f"{work_file.stem}.{task}.jsonl")


def grade_claimed(plan: GradingPlan, chunk: list[Work], work_file: str) -> list[Outcome]:
    """What a Slurm array task runs: its own chunk, then every student of the round (the JSON
    list in `work_file`) that no task has taken yet, each taken by `claim` first. A task that is
    ahead takes over the work of those still waiting for a CPU or slower, as the local pool's
    threads do, and a task that finds everything taken ends without building the grader. Each
    outcome goes to `outcomes_file` as it comes, for the progress line."""
    task = slurm_task_id()
    said = outcomes_file(Path(work_file), task)
    everyone = [(s, Path(p), Path(f)) for s, p, f in json.loads(Path(work_file).read_text())]
    names = [item[0] for item in everyone]
    after = names.index(chunk[-1][0]) + 1 if chunk and chunk[-1][0] in names else 0
    outcomes: list[Outcome] = []
    for student, submission, folder in [*chunk, *everyone[after:], *everyone[:after]]:
        if not claim(folder, task):
            continue
        grade = grader_for(plan)
        outcome = grade_with_retries(
            grade, plan.lab, student, submission, folder, retries=plan.retries
        )
        with open(said, "a") as handle:
            handle.write(json.dumps(asdict(outcome)) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        outcomes.append(outcome)
    return outcomes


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


@contextlib.contextmanager
def _stop_signals_raise() -> Iterator[None]:
    """A SIGTERM (kill, scancel of an sbatch'ed grade-all) or a SIGHUP (the SSH session to the
    login node closed) raises SystemExit(128 + signal) here, as Ctrl-C raises KeyboardInterrupt,
    so that the array is cancelled on the way out. A SIGHUP that is ignored (grade-all started
    under nohup, which is how to let it outlive the session) stays ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum: int, _frame: Any) -> None:
        raise SystemExit(128 + signum)

    caught = [signal.SIGTERM]
    if signal.getsignal(signal.SIGHUP) is not signal.SIG_IGN:
        caught.append(signal.SIGHUP)
    before = {number: signal.signal(number, stop) for number in caught}
    try:
        yield
    finally:
        for number, handler in before.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)


def _watch_round(
    jobs: list[Any],
    array_id: str,
    *,
    work_file: Path,
    unreported: dict[str, Work],
    say: Callable[[str, dict[str, Any], Outcome], None],
) -> dict[str, str]:
    """Poll the round's tasks until every student of `unreported` is said (and taken out of it)
    or every task is over; cancel the tasks still waiting once nothing is left for them. Returns
    why each task that ended without its result ended."""
    import submitit  # noqa: PLC0415

    def tell(outcome: Outcome) -> None:
        say(outcome.student, {}, outcome)
        unreported.pop(outcome.student, None)

    ended: dict[str, str] = {}
    waiting = dict(enumerate(jobs))
    gone: dict[int, int] = {}  # polls a task has been out of the queue without a result
    read: dict[Path, int] = {}  # how much of each task's outcomes file was read
    while unreported and waiting:
        # a student is reported as soon as its task says what grading came to
        for outcome in _new_outcomes(work_file, read):
            tell(outcome)
        live = _queued_tasks(array_id)
        for index, job in list(waiting.items()):
            finished = job.paths.result_pickle.exists()
            if not finished and job.job_id in live:
                continue
            if not finished:
                gone[index] = gone.get(index, 0) + 1
                if gone[index] < 3:  # the result file may reach this node a moment later
                    continue
            del waiting[index]
            if not finished:
                state = _task_state(job.job_id)
                ended[job.job_id] = f"Slurm task {job.job_id} ended unfinished ({state})"
                continue
            try:
                for outcome in job.result():
                    tell(outcome)
            except submitit.core.utils.UncompletedJobError as exc:
                ended[job.job_id] = f"Slurm task {job.job_id} failed ({_first_line(exc)})"
        if unreported and waiting:
            time.sleep(SLURM_POLL_SECONDS)
    for outcome in _new_outcomes(work_file, read):  # said as its task ended
        tell(outcome)
    if waiting:  # every student is graded: the tasks still waiting for a CPU have no work
        _cancel(array_id, "--state=PENDING")
    return ended


def _new_outcomes(work_file: Path, read: dict[Path, int]) -> list[Outcome]:
    """The outcomes the round's tasks wrote since the last call (whole lines only: a task may be
    writing one)."""
    found: list[Outcome] = []
    for path in sorted(work_file.parent.glob(f"{work_file.stem}.*.jsonl")):
        with contextlib.suppress(OSError), open(path, "rb") as handle:
            handle.seek(read.get(path, 0))
            chunk = handle.read()
            whole = chunk[: chunk.rfind(b"\n") + 1]
            read[path] = read.get(path, 0) + len(whole)
            for line in whole.splitlines():
                with contextlib.suppress(ValueError, TypeError):
                    found.append(Outcome(**json.loads(line)))
    return found


def _cancel(array_id: str, *only: str) -> None:
    """Cancel the array's tasks (`only`: scancel's filters, e.g. those not started)."""
    subprocess.run(["scancel", *only, array_id], capture_output=True, check=False)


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
