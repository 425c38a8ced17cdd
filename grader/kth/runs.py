"""Run a solution on a bag in its own sandboxed process and collect what it handed back.

The sandboxed process runs `python -m occugrid.sandbox_capture` on the solution; it sees the
solution's files, the bag and the kit, read-only, and writes only to its own output folder. This
module turns the process's fate (finished, crashed, killed, over a limit, stuck in its start-up)
into an outcome a student can read; it never imports or executes the solution itself.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from grader.capture_validation import (
    CaptureError,
    KthCapture,
    Ragged,
    load_kth_capture,
    load_scan_changes,
    read_milestone,
)
from grader.runs import describe_failure
from grader.sandbox import Limits, Milestone, SandboxResult, run_sandboxed
from occugrid.assignments.kth import COURSE, KthSetup
from occugrid.sandbox_capture import CAPTURE_FILE, MILESTONE_FILES, PARTIAL_FILE

SOLUTION_DIR = "/solution"
BAG_DIR = "/bags"


@dataclass
class RunOutcome:
    """What one sandboxed run produced: a validated capture, or why there is none."""

    capture: KthCapture | None
    problem: str  # empty when the run finished and its capture is valid
    sandbox: SandboxResult
    out: Path
    # a run that failed: the map's changes of each scan that finished, validated (the replay
    # viewer shows the run up to its failure); None when it left none or they were invalid
    partial: tuple[Ragged, Ragged] | None = None

    @property
    def ok(self) -> bool:
        return self.capture is not None

    @property
    def stuck_before_callbacks(self) -> bool:
        """Whether the run gave nothing because it hung or died before the solution's first
        callback began (in its import or construction, as the run's milestone files say), or
        hung in that first callback."""
        if self.capture is not None:
            return False
        started = read_milestone(self.out, MILESTONE_FILES["started"]) is not None
        return self.sandbox.stalled is not None or not started


def kth_milestones(limits: Limits, entry: str, class_name: str) -> list[Milestone]:
    """What a DD2410 run must reach in time: its start-up, then its first callback."""
    return [
        Milestone(
            MILESTONE_FILES["started"],
            limits.startup_seconds,
            f"its start-up (importing {entry} and building {class_name}(...))",
        ),
        Milestone(
            MILESTONE_FILES["first callback"],
            limits.first_callback_seconds,
            "its first update_map call",
        ),
    ]


def partial_changes(out: Path, shape: tuple[int, int]) -> tuple[Ragged, Ragged] | None:
    """A failed run's per-scan changes (its partial.npz), validated; None when there are none
    or they fail validation (the run is then shown without a replay)."""
    path = out / PARTIAL_FILE
    if not path.is_file() or path.is_symlink():
        return None
    try:
        return load_scan_changes(path, shape)
    except CaptureError:
        return None


def run_kth_capture(
    files: dict[Path, str],
    entry: str,
    bag: Path,
    out: Path,
    *,
    class_name: str = "Mapping",
    limits: Limits | None = None,
    slot: int = 0,
    setup: KthSetup = COURSE,
) -> RunOutcome:
    """Capture `entry` (a file name among `files`' names inside the solution folder) on `bag`,
    with `setup`'s map and topics.

    `files` maps host files to their names in the sandbox's solution folder.
    """
    out.mkdir(parents=True, exist_ok=True)
    readonly = {host: f"{SOLUTION_DIR}/{name}" for host, name in files.items()}
    readonly[bag] = f"{BAG_DIR}/{bag.name}"
    argv = [
        "-m",
        "occugrid.sandbox_capture",
        "kth",
        "--solution",
        f"{SOLUTION_DIR}/{entry}",
        "--bag",
        f"{BAG_DIR}/{bag.name}",
        "--out",
        "/out",
        "--class",
        class_name,
    ]
    limits = limits or Limits()
    if setup != COURSE:
        argv += ["--setup", setup.to_json()]
    result = run_sandboxed(
        argv,
        readonly=readonly,
        writable_dir=out,
        limits=limits,
        slot=slot,
        milestones=kth_milestones(limits, entry, class_name),
    )
    problem = describe_failure(result, out)
    if problem:
        return RunOutcome(None, problem, result, out, partial_changes(out, setup.shape))
    if not (out / CAPTURE_FILE).exists():
        when = (
            "before the end of the replay"
            if read_milestone(out, MILESTONE_FILES["started"])
            else f"during its start-up (importing {entry} or building {class_name}(...))"
        )
        return RunOutcome(
            None,
            f"it exited {when} without handing back its maps "
            f"(exit status {result.returncode}): does the code call exit() or os._exit()?",
            result,
            out,
        )
    try:
        capture = load_kth_capture(out, setup.shape)
    except CaptureError as exc:
        return RunOutcome(None, f"its output could not be used: {exc}", result, out)
    return RunOutcome(capture, "", result, out)


def run_kth_bags(
    files: dict[Path, str],
    entry: str,
    bags: list[Path],
    workdir: Path,
    limits_for: Callable[[Path], Limits],
    *,
    slot: int = 0,
    setup: KthSetup = COURSE,
) -> Iterator[tuple[Path, RunOutcome]]:
    """`run_kth_capture` on each bag in turn (into `workdir/<bag name>`, with `limits_for(bag)`
    and `setup`'s map and topics).

    Once a run is `stuck_before_callbacks` (it hung or died in its import or its construction,
    or hung in its first callback), the other bags are not run: the solution would fail there
    the same way. Each still gets an outcome, saying why."""
    stopped: tuple[Path, RunOutcome] | None = None
    for bag in bags:
        if stopped is not None:
            first, outcome = stopped
            why = outcome.problem.splitlines()[0]
            reason = (
                f"not run: on {first.stem} the run stopped before its first callback "
                f"returned ({why})"
            )
            yield bag, RunOutcome(None, reason, outcome.sandbox, workdir / bag.stem)
            continue
        outcome = run_kth_capture(
            files, entry, bag, workdir / bag.stem, limits=limits_for(bag), slot=slot, setup=setup
        )
        if outcome.stuck_before_callbacks:
            stopped = bag, outcome
        yield bag, outcome
