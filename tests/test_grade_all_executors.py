"""grade-all on every executor and through its faults: one small kth class (three students, two
seconds of stage 4) graded on this machine, on a Dask LocalCluster and on a single-node Slurm
started for the module, with the same results; runs killed by their process id, a Dask worker
killed, a Slurm task cancelled with scancel; resumes, regrades, --only, --status.

The engines are real (tests/slurm_local.py starts Slurm as root, skipped with the reason where it
cannot); every grading shares one reference cache, so the reference runs once for the module.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from grader.classwork.executors import check_shared, earlier_arrays
from grader.classwork.status import class_status
from occugrid.cli import main
from occugrid.errors import OccugridError
from tests.slurm_local import local_slurm, why_not

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "kth"
HOSTILE = ROOT / "tests" / "submissions" / "kth_hostile"
CLASS = {"a": "percell_c.py", "b": "e_only.py", "c": "yaw_ignored.py"}
GRADES = {"a": "C", "b": "E", "c": "F"}


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("bags") / "short.bag"
    assert main(["sim", "kth", "--stage", "4", "--duration", "2", "--out", str(bag)]) == 0
    return bag


@pytest.fixture(scope="module")
def class_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("class")
    for student, source in CLASS.items():
        (folder / student).mkdir()
        shutil.copy(KNOWN / source, folder / student / "mapping.py")
    return folder


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One reference cache for every grading of the module (the limits follow the reference's
    measured CPU time, so sharing it is also what makes the results comparable)."""
    return tmp_path_factory.mktemp("reference-cache")


@pytest.fixture(scope="module")
def grade(class_folder: Path, short_bag: Path, cache: Path) -> Callable[..., int]:
    def run(out: Path, *extra: str, folder: Path = class_folder) -> int:
        args = ["grade-all", "kth", str(folder), "--out", str(out), "--bags", str(short_bag)]
        return main([*args, "--cache", str(cache), *extra])

    return run


# occugrid as a terminal runs it, Ctrl-C and the session's hang-up included: a shell's
# background job (CI's, perhaps) ignores SIGINT, a job under nohup SIGHUP, a child inherits that,
# and Python then leaves it ignored
CLI_AS_IN_A_TERMINAL = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "signal.signal(signal.SIGHUP, signal.SIG_DFL); "
    "from occugrid.cli import main; sys.exit(main(sys.argv[1:]))"
)


@pytest.fixture(scope="module")
def grade_command(class_folder: Path, short_bag: Path, cache: Path) -> Callable[..., list[str]]:
    """`grade`'s command line, for a grade-all of its own process."""

    def command(out: Path, *extra: str, folder: Path = class_folder) -> list[str]:
        args = ["grade-all", "kth", str(folder), "--out", str(out), "--bags", str(short_bag)]
        return [sys.executable, "-c", CLI_AS_IN_A_TERMINAL, *args, "--cache", str(cache), *extra]

    return command


@pytest.fixture(scope="module")
def local_out(grade: Callable[..., int], tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("local")
    assert grade(out, "--jobs", "2") == 0
    return out


@pytest.fixture(scope="module")
def slurm(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    reason = why_not()
    if reason:
        pytest.skip(f"no local Slurm: {reason}")
    folder = tmp_path_factory.mktemp("slurm")
    try:
        cluster = local_slurm(folder)
        env = cluster.__enter__()
    except (OSError, RuntimeError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"the local Slurm did not start: {exc}")
    before = os.environ.get("SLURM_CONF")
    os.environ.update(env)
    try:
        yield
    finally:
        cluster.__exit__(None, None, None)
        if before is None:
            os.environ.pop("SLURM_CONF", None)
        else:
            os.environ["SLURM_CONF"] = before


def comparable(folder: Path) -> str:
    """A student's results.json without what may differ between two gradings of it: the time
    its callbacks took and the sandbox uid it was leased."""
    data = json.loads((folder / "results.json").read_text())
    data["extra_data"].pop("callback_seconds", None)
    return re.sub(r"uid \d+", "uid N", json.dumps(data, sort_keys=True))


def grades_of(out: Path) -> dict[str, tuple[str, str]]:
    with (out / "grades.csv").open() as handle:
        return {r["student"]: (r["grade"], r["status"]) for r in csv.DictReader(handle)}


def log_of(out: Path) -> str:
    return (out / "grade-all.log").read_text() if (out / "grade-all.log").exists() else ""


class Killer(threading.Thread):
    """Kills, by its id, each new process `find` names, `times` times at most."""

    def __init__(self, find: Callable[[], list[int]], times: int, act=None) -> None:
        super().__init__(daemon=True)
        self.find, self.times, self.killed = find, times, []
        self.act = act or (lambda pid: os.kill(pid, signal.SIGKILL))
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set() and len(self.killed) < self.times:
            for pid in self.find():
                if pid not in self.killed and len(self.killed) < self.times:
                    time.sleep(0.3)  # mid-run, not at its start
                    try:
                        self.act(pid)
                    except (OSError, subprocess.CalledProcessError):
                        continue
                    self.killed.append(pid)
            time.sleep(0.05)


def _descends_from_this_test(pid: int) -> bool:
    """Whether this test's process is an ancestor of `pid`: another grader on the same machine
    runs the same sandboxed programs, and must never be touched."""
    me = os.getpid()
    while pid > 1:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return False
        pid = int(stat.rsplit(")", 1)[1].split()[1])  # the parent's pid, after the name
        if pid == me:
            return True
    return False


def sandboxed_student_runs() -> list[int]:
    """The pids of this test's sandboxed Python processes capturing a `Mapping` (a student's
    run; the reference's are cached), not their bubblewrap parents."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or not _descends_from_this_test(int(entry.name)):
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        capture = b"occugrid.sandbox_capture" in argv and not argv[0].endswith(b"bwrap")
        if capture and b"--class" in argv and argv[argv.index(b"--class") + 1] == b"Mapping":
            pids.append(int(entry.name))
    return pids


def worker_of(folder: Path) -> Callable[[], list[int]]:
    """The pid of the process grading the student in `folder` now (its .running marker)."""

    def find() -> list[int]:
        try:
            return [int(json.loads((folder / ".running").read_text())["pid"])]
        except (OSError, ValueError, KeyError):
            return []

    return find


# -- the same class on every executor ------------------------------------------------------------


def test_local_pool_grades_the_class_with_a_status_column_and_progress(
    local_out: Path, capsys
) -> None:
    assert grades_of(local_out) == {s: (g, "graded") for s, g in GRADES.items()}
    for student in CLASS:
        data = json.loads((local_out / student / "results.json").read_text())
        assert data["extra_data"]["status"] == "graded"
        assert not list((local_out / student).glob(".try-*"))
    status = class_status(local_out)
    assert (status.graded, status.not_gradable, status.waiting) == (["a", "b", "c"], [], [])


def test_dask_local_cluster_gives_the_same_results_and_gradebook(
    grade: Callable[..., int], local_out: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "dask"
    assert grade(out, "--executor", "dask", "--jobs", "2") == 0
    assert "graded 3 of 3 (0 not gradable), 0 to go, estimated finish" in capsys.readouterr().err
    assert (out / "grades.csv").read_text() == (local_out / "grades.csv").read_text()
    for student in CLASS:
        assert comparable(out / student) == comparable(local_out / student)


def test_slurm_job_array_gives_the_same_results_and_gradebook(
    slurm: None, grade: Callable[..., int], local_out: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "slurm"
    assert grade(out, "--executor", "slurm", "--per-task", "2") == 0
    printed = capsys.readouterr()
    assert "(2 tasks)" in printed.out  # three students, two per array task
    assert "graded 3 of 3 (0 not gradable), 0 to go, estimated finish" in printed.err
    assert (out / "grades.csv").read_text() == (local_out / "grades.csv").read_text()
    for student in CLASS:
        assert comparable(out / student) == comparable(local_out / student)


@pytest.mark.skipif((os.cpu_count() or 1) > 2, reason="needs fewer CPUs than array tasks")
def test_slurm_tasks_ahead_take_over_the_students_of_those_still_waiting(
    slurm: None, grade: Callable[..., int], local_out: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "slurm"
    assert grade(out, "--executor", "slurm", "--per-task", "1") == 0
    assert "(3 tasks)" in capsys.readouterr().out
    # two CPUs: the first task done takes the third student, whose own task finds nothing left
    (work,) = out.glob(".submitit/*/work-0.json")
    said = sorted(work.parent.glob("work-0.*.jsonl"))
    graded = [
        json.loads(line)["student"] for path in said for line in path.read_text().splitlines()
    ]
    assert sorted(graded) == ["a", "b", "c"]
    assert len(said) == 2, [p.name for p in said]
    assert not list(out.glob("*/.claim"))
    assert (out / "grades.csv").read_text() == (local_out / "grades.csv").read_text()
    for student in CLASS:
        assert comparable(out / student) == comparable(local_out / student)


STOPS = {"ctrl-c": signal.SIGINT, "sigterm": signal.SIGTERM, "sighup": signal.SIGHUP}


def _start_slow_class(
    grade_command: Callable[..., list[str]], tmp_path: Path, nohup: bool = False
) -> tuple[subprocess.Popen[bytes], str]:
    """grade-all on the Slurm of a class whose one student's second scan takes minutes (within
    the run's wall limit, past its start-up limit), as in a terminal or under `nohup`, and its
    job's id once that job runs (another test's last task may still be ending)."""
    (tmp_path / "class" / "slow").mkdir(parents=True)
    source = (KNOWN / "percell_c.py").read_text() + SLOW_SECOND_SCAN
    (tmp_path / "class" / "slow" / "mapping.py").write_text(source)
    said = tmp_path / "stdout.txt"
    with said.open("w") as stdout:
        command = grade_command(
            tmp_path / "stopped", "--executor", "slurm", folder=tmp_path / "class"
        )
        if nohup:  # `nohup occugrid grade-all ...`
            command = ["nohup", sys.executable, "-m", "occugrid", *command[3:]]
        run = subprocess.Popen(
            command,
            stdout=stdout,
            stderr=subprocess.PIPE,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
    deadline = time.monotonic() + 120
    job = None
    while time.monotonic() < deadline and run.poll() is None:
        found = re.search(r"submitted Slurm job array (\d+)", said.read_text())
        job = found and found.group(1)
        if job and _queued(job, "--states=RUNNING"):
            break
        time.sleep(0.2)
    assert run.poll() is None and job, f"{said.read_text()}{run.communicate()[1]}"
    return run, job


def _array_leaves(job: str) -> list[str]:
    """What squeue still lists of the job after 40 s at most."""
    deadline = time.monotonic() + 40
    while _queued(job) and time.monotonic() < deadline:
        time.sleep(0.5)
    return _queued(job)


@pytest.mark.parametrize("stop", list(STOPS.values()), ids=list(STOPS))
def test_grade_all_stopped_cancels_its_slurm_tasks(
    slurm: None, grade_command: Callable[..., list[str]], tmp_path: Path, stop: int
) -> None:
    # without the cancel, the slow student's task would outlive the test
    run, job = _start_slow_class(grade_command, tmp_path)
    run.send_signal(stop)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 128 + stop, err
    # the array goes with it: nothing keeps grading (or waits to) for a run nobody watches
    assert _array_leaves(job) == []


def test_grade_all_under_nohup_outlives_a_sighup(
    slurm: None, grade_command: Callable[..., list[str]], tmp_path: Path
) -> None:
    # `nohup occugrid grade-all ...`, as the guide says to start a class that outlives the
    # session: SIGHUP ignored, which grade-all keeps
    run, job = _start_slow_class(grade_command, tmp_path, nohup=True)
    run.send_signal(signal.SIGHUP)
    time.sleep(3)
    assert run.poll() is None
    assert _queued(job, "--states=RUNNING")
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 143, err
    assert _array_leaves(job) == []


def test_grade_all_killed_leaves_its_array_to_the_next_one_to_cancel(
    slurm: None, grade_command: Callable[..., list[str]], tmp_path: Path
) -> None:
    # kill -9 of grade-all (or the OOM killer, a lost login node): nothing cancels its array
    run, job = _start_slow_class(grade_command, tmp_path)
    run.kill()
    run.communicate()
    time.sleep(2)
    assert _queued(job, "--states=RUNNING")  # its one task grades on
    assert earlier_arrays(tmp_path / "stopped") == [job]
    # a job of the same number is another folder's only if its batch script is there
    other = tmp_path / "other" / ".submitit" / "20260101T000000"
    other.mkdir(parents=True)
    (other / f"{job}_submission.sh").write_text("#!/bin/sh\n")
    assert earlier_arrays(tmp_path / "other") == []
    # the student resubmits, and grade-all is run again on the same folder
    shutil.copy(KNOWN / "percell_c.py", tmp_path / "class" / "slow" / "mapping.py")
    again = subprocess.run(
        grade_command(tmp_path / "stopped", "--executor", "slurm", folder=tmp_path / "class"),
        capture_output=True,
        text=True,
        timeout=400,
        check=False,
    )
    assert again.returncode == 0, again.stderr
    assert f"cancelling Slurm job array {job}: an earlier grade-all of" in again.stdout
    assert _queued(job) == []
    assert grades_of(tmp_path / "stopped") == {"slow": ("C", "graded")}
    assert not list((tmp_path / "stopped").glob("*/.claim"))


SLOW_SECOND_SCAN = """
import time as _time

_calls = []
_update_map = Mapping.update_map


def _slow_update_map(self, grid_map, pose, scan):
    _calls.append(1)
    if len(_calls) == 2:
        _time.sleep(600)
    return _update_map(self, grid_map, pose, scan)


Mapping.update_map = _slow_update_map
"""


def _queued(job: str, *states: str) -> list[str]:
    """The job's tasks squeue lists (pending, running, ending; `states` to choose)."""
    done = subprocess.run(
        ["squeue", "--noheader", "--array", f"--jobs={job}", "--format=%i", *states],
        capture_output=True,
        text=True,
        check=False,
    )
    return done.stdout.split()  # a job Slurm no longer knows: an error, and nothing listed


# -- faults -------------------------------------------------------------------------------------


def test_a_run_killed_from_outside_once_is_retried_and_keeps_its_grade(
    grade: Callable[..., int], local_out: Path, tmp_path: Path
) -> None:
    killer = Killer(sandboxed_student_runs, times=1)
    killer.start()
    try:
        assert grade(tmp_path, "--only", "a") == 0
    finally:
        killer.stop.set()
    assert len(killer.killed) == 1
    assert comparable(tmp_path / "a") == comparable(local_out / "a")  # C, not F
    assert "a: graded: try 1: it was killed by SIGKILL; try 2: graded (C)" in log_of(tmp_path)


def test_a_submission_that_kills_itself_on_every_try_gets_its_own_verdict(
    grade: Callable[..., int], tmp_path: Path
) -> None:
    folder = tmp_path / "class"
    (folder / "hammer").mkdir(parents=True)
    shutil.copy(HOSTILE / "kills_itself.py", folder / "hammer" / "mapping.py")
    out = tmp_path / "out"
    assert grade(out, "--retries", "1", folder=folder) == 0
    assert grades_of(out) == {"hammer": ("F", "graded")}
    data = json.loads((out / "hammer" / "results.json").read_text())
    assert data["extra_data"]["status"] == "graded"
    assert all("it was killed by SIGKILL" in t["output"] for t in data["tests"])
    assert "the same on all 2 tries: the submission's own verdict" in log_of(out)


def test_a_dask_worker_killed_once_is_the_machines_and_killed_on_every_try_not_gradable(
    grade: Callable[..., int], local_out: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "out"
    once = Killer(worker_of(out / "a"), times=1)
    always = Killer(worker_of(out / "b"), times=2)
    for killer in (once, always):
        killer.start()
    try:
        args = ("--executor", "dask", "--jobs", "2", "--retries", "1", "--only", "a", "b")
        assert grade(out, *args) == 0
    finally:
        once.stop.set()
        always.stop.set()
    assert (len(once.killed), len(always.killed)) == (1, 2)
    assert comparable(out / "a") == comparable(local_out / "a")
    assert grades_of(out) == {"a": ("C", "graded"), "b": ("", "not_gradable")}
    data = json.loads((out / "b" / "results.json").read_text())
    assert data["extra_data"]["status"] == "not_gradable"
    assert "its worker died on every try (KilledWorker" in data["extra_data"]["status_reason"]
    assert "grade" not in data["extra_data"]
    capsys.readouterr()
    assert main(["grade-all", "--status", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    # c is in the class, never asked for (--only): waiting
    assert lines[0] == ("not running: 3 students; 1 graded, 1 not gradable, 0 running, 1 waiting")
    assert lines[1].startswith("  not gradable: b: its worker died on every try")

    # the machine is fixed: regrade what it could not grade, the not_gradable kept in history
    assert grade(out, "--regrade", "not_gradable", "--only", "a", "b") == 0
    assert grades_of(out) == {"a": ("C", "graded"), "b": ("E", "graded")}
    assert comparable(out / "b") == comparable(local_out / "b")
    (kept,) = (out / "b" / "history").iterdir()
    assert json.loads((kept / "results.json").read_text()) == data
    assert re.search(r"regrade \(not_gradable\): b, earlier grade in .*history", log_of(out))


def _cancel(task_of: Callable[[], list[str]]) -> Callable[[int], None]:
    def act(_: int) -> None:
        for task in task_of():
            subprocess.run(["scancel", task], check=True, capture_output=True)

    return act


def _running_tasks() -> list[str]:
    done = subprocess.run(
        ["squeue", "--noheader", "--array", "--states=RUNNING", "--format=%i"],
        capture_output=True,
        text=True,
        check=False,
    )
    return done.stdout.split()


def test_a_cancelled_slurm_task_is_submitted_again_and_then_not_gradable(
    slurm: None, grade: Callable[..., int], local_out: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "once"
    killer = Killer(worker_of(out / "a"), times=1, act=_cancel(_running_tasks))
    killer.start()
    try:
        assert grade(out, "--executor", "slurm", "--only", "a") == 0
    finally:
        killer.stop.set()
    assert len(killer.killed) == 1
    # scancel's SIGTERM kills the sandboxed run at once; the worker, which submitit lets finish,
    # tries again: that try ends before Slurm's SIGKILL (KillWait later) or the task is
    # submitted again. Either way the grade is the submission's, the fault recorded once.
    in_task = "a: graded: try 1: it was killed by SIGTERM; try 2: graded (C)" in log_of(out)
    resubmitted = "resubmitting 1 students whose Slurm tasks did not finish"
    assert in_task != (resubmitted in capsys.readouterr().out)
    assert comparable(out / "a") == comparable(local_out / "a")

    out = tmp_path / "no-retries"
    killer = Killer(worker_of(out / "a"), times=1, act=_cancel(_running_tasks))
    killer.start()
    try:
        assert grade(out, "--executor", "slurm", "--only", "a", "--retries", "0") == 0
    finally:
        killer.stop.set()
    assert grades_of(out) == {"a": ("", "not_gradable")}
    reason = json.loads((out / "a" / "results.json").read_text())["extra_data"]["status_reason"]
    # scancel's SIGTERM reaches the sandboxed run and the worker: the worker, which outlives it
    # (submitit lets a task end its work), finds the death with no retry left; or Slurm's
    # SIGKILL after KillWait ends the worker first, and the controller finds the task cancelled
    pattern = (
        r"1 try failed \(try 1: it was killed by SIGTERM\)"
        r"|Slurm task \d+_0 ended unfinished \(CANCELLED.*\), on all 1 tries"
    )
    assert re.fullmatch(pattern, reason)


def test_slurm_rejecting_the_partition_is_one_line_before_any_grading(
    slurm: None, grade: Callable[..., int], tmp_path: Path, capsys
) -> None:
    assert grade(tmp_path, "--executor", "slurm", "--slurm-partition", "nosuch") == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("occugrid: error: Slurm rejected the job array (")
    assert "check --slurm-partition" in err and "\n" not in err
    assert not (tmp_path / "a" / "results.json").exists()


# -- resume, regrade, --only, --status ------------------------------------------------------------


def test_a_resumed_class_redoes_only_the_missing_and_the_half_written(
    grade: Callable[..., int], local_out: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "out"
    shutil.copytree(local_out, out)
    whole = (out / "a" / "results.json").stat().st_mtime_ns
    text = (out / "b" / "results.json").read_text()
    (out / "b" / "results.json").write_text(text[: len(text) // 2])  # a writer cut off
    (out / "c" / "results.json").unlink()
    (out / "c" / ".try-1").mkdir()  # what a killed grade-all left
    assert grade(out) == 0
    assert "1 of 3 students already graded; grading the other 2" in capsys.readouterr().out
    assert (out / "a" / "results.json").stat().st_mtime_ns == whole
    assert (out / "grades.csv").read_text() == (local_out / "grades.csv").read_text()
    assert comparable(out / "b") == comparable(local_out / "b")
    assert not (out / "c" / ".try-1").exists()


def test_regrade_failed_regrades_only_the_f_and_keeps_it_in_history(
    grade: Callable[..., int], local_out: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "out"
    shutil.copytree(local_out, out)
    before = (out / "c" / "results.json").read_text()
    stamps = {s: (out / s / "results.json").stat().st_mtime_ns for s in ("a", "b")}
    assert grade(out, "--regrade", "failed") == 0
    assert "regrading 1 students" in capsys.readouterr().out
    assert {s: (out / s / "results.json").stat().st_mtime_ns for s in ("a", "b")} == stamps
    (kept,) = (out / "c" / "history").iterdir()
    assert (kept / "results.json").read_text() == before
    assert (kept / "report.html").exists()
    assert "regrade (failed): c, earlier grade in" in log_of(out)
    assert grades_of(out) == grades_of(local_out)


def test_only_an_unknown_student_is_one_line_naming_them(
    grade: Callable[..., int], tmp_path: Path, capsys
) -> None:
    assert grade(tmp_path, "--only", "a", "zed") == 2
    err = capsys.readouterr().err
    assert err.startswith("occugrid: error: --only: no submission named zed in ")
    assert err.count("\n") == 1


def test_status_of_an_interrupted_class_says_waiting_not_running(tmp_path: Path, capsys) -> None:
    state = {"students": ["a", "b"], "host": os.uname().nodename, "pid": 2**22 + 7}
    (tmp_path / ".grade-all.json").write_text(json.dumps({**state, "finished": None}))
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / ".running").write_text("{}")  # its worker died with the grade-all
    assert main(["grade-all", "--status", str(tmp_path)]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "not running: 2 students; 0 graded, 0 not gradable, 0 running, 2 waiting"
    ]


def test_status_of_a_folder_that_is_no_class_is_one_line(tmp_path: Path, capsys) -> None:
    assert main(["grade-all", "--status", str(tmp_path)]) == 2
    assert "not a grade-all folder" in capsys.readouterr().err


# -- bad input, before any work ------------------------------------------------------------------


def test_an_output_folder_not_shared_with_the_slurm_nodes_is_refused() -> None:
    with pytest.raises(OccugridError, match=r"/scratch/out is on a ext4 filesystem of this mac"):
        check_shared(Path("/scratch/out"), "ext4", {"node1", "node2"}, "login1")
    check_shared(Path("/home/out"), "nfs4", {"node1", "node2"}, "login1")
    check_shared(Path("/tmp/out"), "ext4", {"vm"}, "vm.example.org")  # a one-node cluster


def test_a_missing_instructor_extra_is_one_line(
    class_folder: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    args = ["grade-all", "kth", str(class_folder), "--out", str(tmp_path), "--executor", "dask"]
    assert main(args) == 2
    assert capsys.readouterr().err == (
        "occugrid: error: --executor dask needs distributed, in the instructor extra: "
        "pip install 'occugrid[instructor]'\n"
    )


def test_an_unreachable_dask_scheduler_is_one_line(
    class_folder: Path, tmp_path: Path, capsys
) -> None:
    args = ["grade-all", "kth", str(class_folder), "--out", str(tmp_path)]
    assert main([*args, "--executor", "dask", "--dask-scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("occugrid: error: --dask-scheduler tcp://127.0.0.1:9: no scheduler ")
    assert err.count("\n") == 1
    assert not (tmp_path / ".reference-cache").exists()  # nothing ran


def _worker_settings() -> tuple:
    import dask  # noqa: PLC0415

    get = dask.config.get
    return (
        get("distributed.worker.profile.enabled"),
        get("distributed.admin.tick.interval"),
        get("distributed.admin.system-monitor.interval"),
        get("distributed.worker.memory.monitor-interval"),
        get("distributed.scheduler.allowed-failures"),
    )


def test_the_local_clusters_workers_run_without_the_dashboards_samplers() -> None:
    # a default worker samples its stacks every 10 ms and its event loop every 20 ms: an idle
    # 2-worker cluster burnt 17 % of a core so (LOCAL_CLUSTER_CONFIG)
    import dask  # noqa: PLC0415

    from grader.classwork.executors import _dask_client  # noqa: PLC0415
    from grader.classwork.options import ExecutorOptions  # noqa: PLC0415

    with _dask_client(ExecutorOptions(name="dask", jobs=2)) as client:
        settings = client.run(_worker_settings)
    assert len(settings) == 2
    assert set(settings.values()) == {(False, "500ms", "5s", "2s", 0)}
    # the grader's own process is left as it was
    assert dask.config.get("distributed.worker.profile.enabled") is True


@pytest.mark.skipif(shutil.which("sinfo") is None, reason="Slurm's clients are not installed")
@pytest.mark.skipif(Path("/etc/slurm/slurm.conf").exists(), reason="this machine has a Slurm")
def test_a_slurm_that_does_not_answer_is_one_line(
    class_folder: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    # no configuration at all fails at once (a SLURM_CONF naming a missing file takes ~60 s)
    monkeypatch.delenv("SLURM_CONF", raising=False)
    args = ["grade-all", "kth", str(class_folder), "--out", str(tmp_path / "out")]
    assert main([*args, "--executor", "slurm"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("occugrid: error: --executor slurm: sinfo failed (")
    assert err.endswith("): is slurmctld reachable?\n") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()  # nothing graded, nothing written


# -- a Berkeley class on every executor ----------------------------------------------------------

BERKELEY = ROOT / "tests" / "submissions" / "berkeley"
# student -> its checkpoints on three seconds of the lab room
BERKELEY_CHECKPOINTS = {
    "reference": {"1": True, "2": True},
    "pose_ignored": {"1": True, "2": False},
    "template": {"1": False, "2": False},
}


@pytest.fixture(scope="module")
def berkeley_graded(
    tmp_path_factory: pytest.TempPathFactory,
) -> Callable[..., Path]:
    """The reference's package, the template as shipped and bug_pose_ignored.py graded with
    `grade-all berkeley` on three seconds of the lab room, one reference cache for all."""
    bag = tmp_path_factory.mktemp("berkeley-bags") / "lab_short.bag"
    assert main(["sim", "berkeley", "--duration", "3", "--out", str(bag)]) == 0
    folder = tmp_path_factory.mktemp("berkeley-class")
    shutil.copytree(ROOT / "reference_solution" / "berkeley" / "mapping", folder / "reference")
    shutil.copytree(ROOT / "student_template" / "berkeley" / "mapping", folder / "template")
    shutil.copy(BERKELEY / "bug_pose_ignored.py", folder / "pose_ignored.py")
    cache = tmp_path_factory.mktemp("berkeley-cache")
    done: dict[tuple[str, ...], Path] = {}

    def run(*extra: str) -> Path:
        if extra not in done:
            out = tmp_path_factory.mktemp("berkeley-out")
            args = ["grade-all", "berkeley", str(folder), "--out", str(out), "--bags", str(bag)]
            assert main([*args, "--cache", str(cache), *extra]) == 0
            done[extra] = out
        return done[extra]

    return run


def test_berkeley_local_pool_gives_each_submission_its_checkpoints(
    berkeley_graded: Callable[..., Path],
) -> None:
    out = berkeley_graded("--executor", "local", "--jobs", "2")
    for student, checkpoints in BERKELEY_CHECKPOINTS.items():
        data = json.loads((out / student / "results.json").read_text())
        assert data["extra_data"]["status"] == "graded"
        assert data["extra_data"]["checkpoints"] == checkpoints
    with (out / "grades.csv").open() as handle:
        book = {
            r["student"]: (r["checkpoint_1"], r["checkpoint_2"], r["status"])
            for r in csv.DictReader(handle)
        }
    yes = {True: "yes", False: "no"}
    assert book == {
        s: (yes[c["1"]], yes[c["2"]], "graded") for s, c in BERKELEY_CHECKPOINTS.items()
    }


def test_berkeley_on_dask_gives_the_same_results_and_gradebook(
    berkeley_graded: Callable[..., Path],
) -> None:
    local = berkeley_graded("--executor", "local", "--jobs", "2")
    out = berkeley_graded("--executor", "dask", "--jobs", "2")
    assert (out / "grades.csv").read_text() == (local / "grades.csv").read_text()
    for student in BERKELEY_CHECKPOINTS:
        assert comparable(out / student) == comparable(local / student)


def test_berkeley_on_slurm_gives_the_same_results_and_gradebook(
    slurm: None, berkeley_graded: Callable[..., Path]
) -> None:
    local = berkeley_graded("--executor", "local", "--jobs", "2")
    out = berkeley_graded("--executor", "slurm")
    assert (out / "grades.csv").read_text() == (local / "grades.csv").read_text()
    for student in BERKELEY_CHECKPOINTS:
        assert comparable(out / student) == comparable(local / student)
