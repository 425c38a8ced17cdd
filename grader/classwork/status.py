"""What a class folder says about its grading: who is graded, not gradable, running or waiting;
the progress line with an estimated finish; the log of regrades and the history of the grades
they replaced.

A class folder (grade-all's DIR) holds `<student>/results.json` for each finished student,
`.grade-all.json` (the students of the latest run, which process runs it, since when) and
`grade-all.log`. It only reads results files and writes the kit's own files; it never runs or
reads student code.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import math
import os
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from grader.classwork.faults import GRADED, NOT_GRADABLE, RUNNING, Outcome, read_results, status_of
from grader.results import read_json_object, write_json_atomically
from occugrid.errors import OccugridError

STATE = ".grade-all.json"
LOG = "grade-all.log"
HISTORY = "history"
# what a regrade moves into the student's history (report.html's viewers too, from issue 19)
GRADE_FILES = ("results.json", "report.html", "viewers", "grader-error.txt")
PROGRESS_EVERY_SECONDS = 10.0


def _now() -> str:
    return dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def log(out: Path, line: str) -> None:
    """Append a stamped line to the class's grade-all.log."""
    with (out / LOG).open("a") as handle:
        handle.write(f"{_now()} {line}\n")


def failed(data: dict[str, Any]) -> bool:
    """A graded submission that did not earn everything: F in kth, a checkpoint missed in
    berkeley."""
    extra = data["extra_data"]
    if "grade" in extra:
        return extra["grade"] == "F"
    checkpoints = extra.get("checkpoints", {})
    return not checkpoints or not all(checkpoints.values())


def to_regrade(out: Path, students: list[str], which: str | None) -> list[str]:
    """The finished students `--regrade which` picks among `students`."""
    if which is None:
        return []
    picked = []
    for student in students:
        data = read_results(out / student)
        if data is None:
            continue
        status = status_of(data)
        if (
            which == "all"
            or (which == "not_gradable" and status == NOT_GRADABLE)
            or (which == "failed" and status == GRADED and failed(data))
        ):
            picked.append(student)
    return picked


def archive(folder: Path) -> Path:
    """Move a student's grade files into `history/<UTC time>/`; the folder it made."""
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%S.%fZ")
    target = folder / HISTORY / stamp
    target.mkdir(parents=True)
    for name in GRADE_FILES:
        if (folder / name).exists():
            (folder / name).replace(target / name)
    return target


def unknown_names(names: list[str], everyone: list[str], submissions: Path) -> None:
    """--only names that are not students of the class: an error before any work starts."""
    missing = [n for n in names if n not in everyone]
    if missing:
        msg = f"--only: no submission named {', '.join(missing)} in {submissions}"
        raise OccugridError(msg)


def write_state(out: Path, students: list[str], executor: str, todo: int) -> None:
    """The run's students and who runs it, for `grade-all --status`."""
    state = {
        "students": students,
        "executor": executor,
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "started": time.time(),
        "todo": todo,
        "finished": None,
    }
    write_json_atomically(state, out / STATE)


def finish_state(out: Path) -> None:
    state = _read_state(out)
    if state is not None:
        state["finished"] = time.time()
        write_json_atomically(state, out / STATE)


def _read_state(out: Path) -> dict[str, Any] | None:
    return read_json_object(out / STATE)


def _alive(state: dict[str, Any]) -> bool:
    """Whether the grade-all that wrote the state still runs (a process of this machine)."""
    if state.get("finished") or state.get("host") != socket.gethostname():
        return state.get("finished") is None
    try:
        os.kill(int(state["pid"]), 0)
    except (OSError, ValueError, KeyError):
        return False
    return True


@dataclass
class ClassStatus:
    """Each student of a class folder in one of four states."""

    graded: list[str] = field(default_factory=list)
    not_gradable: list[str] = field(default_factory=list)
    running: list[str] = field(default_factory=list)
    waiting: list[str] = field(default_factory=list)
    reasons: dict[str, str] = field(default_factory=dict)
    active: bool = False  # a grade-all is at work on the folder

    def lines(self) -> list[str]:
        total = sum(len(x) for x in (self.graded, self.not_gradable, self.running, self.waiting))
        head = "grading" if self.active else "not running"
        lines = [
            f"{head}: {total} students; {len(self.graded)} graded, {len(self.not_gradable)} "
            f"not gradable, {len(self.running)} running, {len(self.waiting)} waiting"
        ]
        for name in self.not_gradable:
            lines.append(f"  not gradable: {name}: {self.reasons.get(name, '')}")
        lines += [f"  running: {name}" for name in self.running]
        return lines


def class_status(out: Path) -> ClassStatus:
    """The state of every student of the latest grade-all on `out`."""
    if not out.is_dir():
        msg = f"{out}: no such folder (give grade-all's --out folder)"
        raise OccugridError(msg)
    state = _read_state(out)
    if state is None:
        students = sorted(
            p.name for p in out.iterdir() if p.is_dir() and (p / "results.json").exists()
        )
        if not students:
            msg = f"{out}: not a grade-all folder (no {STATE}, no <student>/results.json)"
            raise OccugridError(msg)
        active = False
    else:
        students = [str(s) for s in state.get("students", [])]
        active = _alive(state)
    status = ClassStatus(active=active)
    for student in students:
        data = read_results(out / student)
        if data is not None and status_of(data) == NOT_GRADABLE:
            status.not_gradable.append(student)
            status.reasons[student] = str(data["extra_data"].get("status_reason", ""))
        elif data is not None:
            status.graded.append(student)
        elif active and (out / student / RUNNING).exists():
            status.running.append(student)
        else:
            status.waiting.append(student)
    return status


class Progress:
    """Counts and an estimated finish, as a bar on a terminal and as a line every
    PROGRESS_EVERY_SECONDS (and at the end) in a log."""

    def __init__(self, total: int, stream: TextIO | None = None) -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.start = time.monotonic()
        self.counts = {GRADED: 0, NOT_GRADABLE: 0}
        self._last_line = -math.inf
        self._bar = None
        if self.stream.isatty():
            from tqdm import tqdm  # noqa: PLC0415

            self._bar = tqdm(total=total, desc="grading", unit="student", file=self.stream)

    @property
    def done(self) -> int:
        return sum(self.counts.values())

    def finish_estimate(self) -> str:
        """The UTC time the class should be done at the pace so far."""
        if not self.done:
            return "unknown"
        elapsed = time.monotonic() - self.start
        left = elapsed / self.done * (self.total - self.done)
        finish = dt.datetime.now(dt.timezone.utc) + dt.timedelta(seconds=left)
        return finish.strftime("%H:%M:%S UTC")

    def line(self) -> str:
        return (
            f"graded {self.done} of {self.total} ({self.counts[NOT_GRADABLE]} not gradable), "
            f"{self.total - self.done} to go, estimated finish {self.finish_estimate()}"
        )

    def update(self, outcome: Outcome) -> None:
        self.counts[outcome.status] = self.counts.get(outcome.status, 0) + 1
        if self._bar is not None:
            self._bar.update(1)
            self._bar.set_postfix_str(f"{outcome.student}: {outcome.verdict}")
            return
        now = time.monotonic()
        if now - self._last_line >= PROGRESS_EVERY_SECONDS or self.done == self.total:
            self._last_line = now
            print(f"{self.line()} (last: {outcome.student}: {outcome.verdict})", file=self.stream)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def remove_stale_running(out: Path, students: list[str]) -> None:
    """A marker left by a worker killed mid-try: no worker of this run is grading that one."""
    for student in students:
        with contextlib.suppress(FileNotFoundError):
            (out / student / RUNNING).unlink()
