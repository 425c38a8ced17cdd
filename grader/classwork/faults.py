"""A machine's fault is never a student's grade: one submission graded with bounded retries, its
results written once and atomically.

The rules (issue 18):
- A run the kit stopped itself (its wall-clock, CPU, memory, file-size, output or milestone
  limits) and a student's own failure (a crash, an exception, a wrong map) are verdicts, as on one
  machine: graded on the first try.
- A run that died by a signal the kit did not send (the OOM killer, a preempted node, `kill -9`),
  or a grader that failed (no disk left, a lost sandbox uid), is retried, `retries` times at most.
  A try that then completes gives the grade: the death was the machine's. The same deaths on every
  try (two at least) are the student's (their code can signal itself too): a verdict with the
  reason. Anything else still failing after the last try is `not_gradable`, with the reason,
  never a grade (so is a death with no retry left to tell whose it was: `--retries 0`).
- Each try writes into a fresh folder `<student>/.try-N/`; only the try that counts is moved into
  `<student>/`, `results.json` last (temp file and rename), so a `results.json` is always whole and
  final, and a grade-all killed as a whole redoes exactly the students without one.

It never reads what a student's run wrote: the lab's grader does, in the sandbox's terms.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grader.results import read_json_object, write_json_atomically
from grader.runs import watch_outside_deaths

GRADED = "graded"
NOT_GRADABLE = "not_gradable"
RESULTS = "results.json"
RUNNING = ".running"  # JSON {host, pid, try, started} while a worker grades the student
TRY_PREFIX = ".try-"

# grade(submission, folder, slot) writes results.json (and its report) into folder, returns a
# short verdict for the progress line
Grader = Callable[[Path, Path, int], str]


@dataclass
class Outcome:
    """What grading one student came to, for the progress line and the class's log."""

    student: str
    status: str  # GRADED or NOT_GRADABLE
    verdict: str
    reason: str = ""  # for NOT_GRADABLE: why; for GRADED after retries: what happened
    tries: int = 1
    log: list[str] = field(default_factory=list)


def read_results(folder: Path) -> dict[str, Any] | None:
    """A student's finished results.json, or None when there is none or it is not whole (a
    half-written file left by a writer that was not atomic, or a disk that filled up)."""
    data = read_json_object(folder / RESULTS)
    if data is None or not isinstance(data.get("extra_data"), dict):
        return None
    return data


def status_of(data: dict[str, Any]) -> str:
    """A results.json's status: a missing one (grade's own results) reads as graded."""
    return str(data["extra_data"].get("status", GRADED))


def not_gradable_results(lab: str, reason: str) -> dict[str, Any]:
    """The results of a submission the machines could not grade: no grade, the reason."""
    return {
        "score": 0.0,
        "output": (
            "This submission could not be graded, through no fault of its own: "
            f"{reason}. It keeps no grade until it is graded again "
            "(grade-all ... --regrade not_gradable)."
        ),
        "tests": [],
        "extra_data": {"lab": lab, "status": NOT_GRADABLE, "status_reason": reason, "bags": {}},
    }


def write_not_gradable(lab: str, folder: Path, reason: str) -> None:
    """Mark a student not gradable, unless a worker finished them after all."""
    if read_results(folder) is None:
        write_json_atomically(not_gradable_results(lab, reason), folder / RESULTS)


def _promote(attempt: Path, folder: Path) -> None:
    """Move a try's files into the student's folder, results.json (with its status) last."""
    data = json.loads((attempt / RESULTS).read_text())
    data.setdefault("extra_data", {})["status"] = GRADED
    for entry in sorted(attempt.iterdir()):
        if entry.name == RESULTS:
            continue
        target = folder / entry.name
        if target.is_dir():
            shutil.rmtree(target)
        entry.replace(target)
    write_json_atomically(data, folder / RESULTS)


def _clear_tries(folder: Path) -> None:
    for entry in folder.glob(f"{TRY_PREFIX}*"):
        shutil.rmtree(entry, ignore_errors=True)


def grade_with_retries(
    grade: Grader,
    lab: str,
    student: str,
    submission: Path,
    folder: Path,
    *,
    retries: int,
    slot: int = 0,
) -> Outcome:
    """Grade one student by the rules above; `folder` ends with a final results.json."""
    folder.mkdir(parents=True, exist_ok=True)
    _clear_tries(folder)  # a try of an earlier, interrupted grade-all
    deaths_per_try: list[tuple[str, ...]] = []
    faults: list[str] = []
    log: list[str] = []
    last: Path | None = None
    verdict = ""
    for number in range(1, retries + 2):
        attempt = folder / f"{TRY_PREFIX}{number}"
        attempt.mkdir()
        marker = {"host": socket.gethostname(), "pid": os.getpid(), "try": number}
        (folder / RUNNING).write_text(json.dumps({**marker, "started": time.time()}))
        try:
            with watch_outside_deaths() as deaths:
                verdict = grade(submission, attempt, slot)
        except Exception as exc:  # the grader's or the machine's failure, never the student's
            fault = f"the grader failed: {type(exc).__name__}: {exc}".strip()
            faults.append(fault)
            log.append(f"try {number}: {fault}")
            (folder / "grader-error.txt").write_text(traceback.format_exc())
            shutil.rmtree(attempt, ignore_errors=True)
            continue
        finally:
            (folder / RUNNING).unlink(missing_ok=True)
        if not deaths:
            _promote(attempt, folder)
            _clear_tries(folder)
            if log:
                log.append(
                    f"try {number}: graded ({verdict}); the earlier tries were the machine's"
                )
            return Outcome(student, GRADED, verdict, "; ".join(log), number, log)
        log.append(f"try {number}: " + "; ".join(deaths))
        deaths_per_try.append(tuple(deaths))
        if last is not None:
            shutil.rmtree(last, ignore_errors=True)
        last = attempt
    tries = retries + 1
    if not faults and last is not None and tries > 1 and len(set(deaths_per_try)) == 1:
        # the same deaths every time: the student's code, as it would be on the course's machine
        _promote(last, folder)
        _clear_tries(folder)
        log.append(f"the same on all {tries} tries: the submission's own verdict")
        return Outcome(student, GRADED, verdict, "; ".join(log), tries, log)
    _clear_tries(folder)
    reason = f"{tries} {'try' if tries == 1 else 'tries'} failed ({'; '.join(log)})"
    write_json_atomically(not_gradable_results(lab, reason), folder / RESULTS)
    return Outcome(student, NOT_GRADABLE, "not gradable", reason, tries, log)
