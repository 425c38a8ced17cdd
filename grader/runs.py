"""What running a submission means for every lab: why a sandboxed run gave nothing, in words for
the student; which file of a submission folder is the one the lab asks for; the digest of
files that keys the caches of reference runs; and the watch on deaths by a signal the kit did not
send, which the class grader retries (a killed run may be the machine's fault, not the student's).

Each lab runs its solutions in its own way (`grader.kth.runs`, `grader.berkeley.runs`); both
turn a sandbox's result into a student's sentence here, so a run that hung, crashed or went over
a limit reads the same in both labs.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
from collections.abc import Iterator
from pathlib import Path

from grader.capture_validation import CaptureError, read_error
from grader.sandbox import SandboxResult
from occugrid.errors import SubmissionError

# the deaths by an outside signal seen by the runs of the current grading, when one watches
_deaths: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar(
    "occugrid_outside_deaths", default=None
)


@contextlib.contextmanager
def watch_outside_deaths() -> Iterator[list[str]]:
    """Collect, for the runs described in this context (this thread), each death by a signal
    that none of the kit's own limits sent (an OOM killer, a preempted node, a `kill -9`, or the
    student's code signalling itself): `it was killed by SIGKILL` and the like, in order."""
    seen: list[str] = []
    token = _deaths.set(seen)
    try:
        yield seen
    finally:
        _deaths.reset(token)


def killed_from_outside(result: SandboxResult) -> bool:
    """Whether a signal ended the run that the kit's limits did not send or cause."""
    stopped = result.timed_out or result.stalled is not None or result.disk_exceeded
    return result.signal is not None and not (
        stopped or result.cpu_exceeded or result.file_size_exceeded
    )


def tree_digest(path: Path) -> str:
    """The SHA-256 of a file's bytes, or of every file under a folder with its relative name."""
    if path.is_file():
        return hashlib.sha256(path.read_bytes()).hexdigest()
    digest = hashlib.sha256()
    for file in sorted(p for p in path.rglob("*") if p.is_file()):
        digest.update(str(file.relative_to(path)).encode())
        digest.update(file.read_bytes())
    return digest.hexdigest()


def describe_failure(result: SandboxResult, out: Path) -> str:
    """Why a run gave no usable output, in words for the student; empty when it finished.

    A death by an outside signal is noted for `watch_outside_deaths`."""
    seen = _deaths.get()
    if seen is not None and killed_from_outside(result):
        seen.append(f"it was killed by {result.signal}")
    if result.timed_out:
        return f"it did not finish within {result.limits.wall_seconds:g} s of wall-clock time"
    if result.stalled is not None:
        what, seconds = result.stalled.what, result.stalled.seconds
        return f"{what} did not end within {seconds:g} s"
    if result.cpu_exceeded:
        return f"it used more than {result.limits.cpu_seconds:g} s of CPU time"
    try:
        error = read_error(out)
    except CaptureError as exc:
        return f"it failed and left an unreadable error report ({exc})"
    if error is not None:
        message = error["message"].strip()
        last = message.splitlines()[-1] if message else error["kind"]
        return f"it failed: {last}" + (f"\n{message}" if "\n" in message else "")
    if result.signal:
        return f"it was killed by {result.signal}"
    if result.returncode != 0:
        tail = result.stderr.decode("utf-8", "replace").strip().splitlines()[-12:]
        return f"it exited with status {result.returncode}" + (
            ":\n" + "\n".join(tail) if tail else ""
        )
    return ""


def pick_submission_file(folder: Path, name: str, candidates: list[Path]) -> Path:
    """The one `name` among `candidates` found in a submission folder, else the folder's only .py
    file; a SubmissionError when there are several or none."""
    if len(candidates) == 1:
        return candidates[0]
    if candidates:
        listed = ", ".join(str(p.relative_to(folder)) for p in candidates)
        msg = f"{folder}: several {name} files ({listed}); keep one"
        raise SubmissionError(msg)
    scripts = sorted(folder.rglob("*.py"))
    if len(scripts) == 1:
        return scripts[0]
    msg = f"{folder}: no {name} in the submission"
    raise SubmissionError(msg)
