"""Run the Berkeley lab's node, a submission's or the reference's, on a list of bags in one sandbox.

One sandboxed process (`python -m occugrid.sandbox_capture berkeley [--ros 2]`) goes through the
runs of a plan in order; it sees the solution's files, the lab's package of the solution's ROS form
(`LAB_INSIDE`), the bags and launch files, read-only, and writes one folder per run. A run that
finished is used even when a later one hung or the process died: each gets its own verdict.
This module never imports or executes the solution.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from grader.capture_validation import BerkeleyRunCapture, CaptureError, load_berkeley_run
from grader.runs import describe_failure, tree_digest
from grader.sandbox import Limits, Milestone, SandboxResult, run_sandboxed
from occugrid import paths
from occugrid.errors import SubmissionError
from occugrid.sandbox_capture import BERKELEY_ATTRIBUTES, MILESTONE_FILES, RUN_FILE

SOLUTION_INSIDE = "/solution"
# the lab's package of each ROS form, where the kit's paths find it inside the sandbox
LAB_INSIDE = {
    1: "/lab/student_template/berkeley/mapping",
    2: "/lab/student_template/berkeley_ros2/mapping",
}
LAB_NAME = {1: "berkeley", 2: "berkeley_ros2"}
PLAN_INSIDE = "/plan/plan.json"
MODULE_FILE = "occupancy_grid_2d.py"


@dataclass(frozen=True)
class RunSpec:
    """One run of the node: a bag, the launch file (None: the solution's own, found in its
    package inside the sandbox as `ros2 launch` / `roslaunch` finds it), `name:=value` overrides,
    numpy's seed, and `aliases`: ROS 2 parameters handed to the node under a second name (the
    node's declared name -> the launch's name), so that a misnamed parameter costs checkpoint 1's
    test of it and not every map; `without` (ROS 1): a private parameter the launch sets that the
    run leaves off the parameter server, as if the launch had no `<param>` for it."""

    name: str
    bag: Path
    launch: Path | None
    overrides: dict[str, str] = field(default_factory=dict)
    seed: int = 0
    aliases: dict[str, str] = field(default_factory=dict)
    without: str | None = None

    def key(self) -> str:
        """What makes two runs of one solution give the same result: the bag's and the launch
        file's bytes, the overrides, the seed, the aliases and the parameter left out."""
        digest = hashlib.sha256()
        for path in (self.bag, self.launch):
            digest.update(tree_digest(path).encode() if path is not None else b"own launch")
        # the keys of runs without either stay as they were
        extra = [self.aliases] if self.aliases else []
        extra += [{"without": self.without}] if self.without is not None else []
        digest.update(json.dumps([self.overrides, self.seed, *extra], sort_keys=True).encode())
        return digest.hexdigest()[:20]


@dataclass
class PlanOutcome:
    """The validated runs of a plan, and for every run without one, why."""

    runs: dict[str, BerkeleyRunCapture]
    problems: dict[str, str]
    sandbox: SandboxResult


def _is_within(path: Path, folders: list[Path]) -> bool:
    return any(path.is_relative_to(folder) for folder in folders)


def copy_solution(solution: Path, into: Path) -> Path:
    """A private copy of the solution's files. A symbolic link to a file inside the solution's
    folder is copied as that file's bytes, and so is one into the kit's reference_solution/ when
    the solution is itself the kit's reference (the ROS 2 reference's ray_updates.py links to
    the ROS 1 one's); any other link is left out (it could point the sandbox's process at files
    outside the submission when there is no mount namespace, or a student's at the reference)."""
    if solution.is_symlink():
        msg = f"{solution}: the submission is a symbolic link; submit the file itself"
        raise SubmissionError(msg)
    if solution.is_dir():
        allowed = [solution.resolve()]
        references = (paths.kit_root() / "reference_solution").resolve()
        if solution.resolve().is_relative_to(references):
            allowed.append(references)

        def outside(folder: str, names: list[str]) -> list[str]:
            links = [Path(folder, n) for n in names if Path(folder, n).is_symlink()]
            return [
                link.name
                for link in links
                if not (link.resolve().is_file() and _is_within(link.resolve(), allowed))
            ]

        return Path(shutil.copytree(solution, into / "mapping", ignore=outside))
    into.mkdir(parents=True, exist_ok=True)
    return Path(shutil.copyfile(solution, into / MODULE_FILE))


def solution_inside(solution: Path) -> str:
    """Where the sandbox sees a solution: a package folder, or the lab's one file."""
    if solution.is_dir():
        return f"{SOLUTION_INSIDE}/mapping"
    return f"{SOLUTION_INSIDE}/{MODULE_FILE}"


def plan_milestones(
    specs: list[RunSpec], limits: Limits, run_seconds: dict[str, float]
) -> list[Milestone]:
    """What each run of a plan must reach in time: its start-up, its first callback, then its
    end (within `run_seconds[name]` after that; `limits.wall_seconds` for a run not named)."""
    found = []
    for spec in specs:
        found.append(
            Milestone(
                f"{spec.name}/{MILESTONE_FILES['started']}",
                limits.startup_seconds,
                f"the start-up of run {spec.name} (importing {MODULE_FILE} and Initialize())",
            )
        )
        found.append(
            Milestone(
                f"{spec.name}/{MILESTONE_FILES['first callback']}",
                limits.first_callback_seconds,
                f"the first SensorCallback of run {spec.name}",
            )
        )
        found.append(
            Milestone(
                f"{spec.name}/{RUN_FILE}",
                run_seconds.get(spec.name, limits.wall_seconds),
                f"run {spec.name} (its replay of the bag)",
            )
        )
    return found


def run_berkeley_plan(
    solution: Path,
    specs: list[RunSpec],
    out: Path,
    *,
    limits: Limits | None = None,
    slot: int = 0,
    run_seconds: dict[str, float] | None = None,
    ros: int = 1,
) -> PlanOutcome:
    """Run every spec on `solution` (a package folder or an `occupancy_grid_2d.py`, of the lab's
    ROS `ros` form) in one sandboxed process, each into `out/<name>`, and validate what came
    back. A run that misses its start-up limit or `run_seconds[name]` stops the process
    (`plan_milestones`)."""
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="occugrid-plan-") as tmp_name:
        tmp = Path(tmp_name)
        copy = copy_solution(solution, tmp / "solution")
        readonly: dict[Path, str] = {
            copy: solution_inside(solution),
            paths.template_solution(LAB_NAME[ros]): LAB_INSIDE[ros],
        }
        names: dict[Path, str] = {}  # the plan names its files; the command line places them
        for spec in specs:
            for kind, path in (("bags", spec.bag), ("launch", spec.launch)):
                if path is not None and path not in names:
                    names[path] = f"f{len(names)}"
                    readonly[path] = f"/{kind}/{len(names) - 1}_{path.name}"
        plan = {
            "runs": [
                {
                    "name": spec.name,
                    "bag": names[spec.bag],
                    "launch": None if spec.launch is None else names[spec.launch],
                    "overrides": spec.overrides,
                    "seed": spec.seed,
                    "aliases": spec.aliases,
                    "without": spec.without,
                }
                for spec in specs
            ]
        }
        plan_file = tmp / "plan.json"
        plan_file.write_text(json.dumps(plan))
        readonly[plan_file] = PLAN_INSIDE
        argv = [
            "-m",
            "occugrid.sandbox_capture",
            "berkeley",
            "--solution",
            solution_inside(solution),
            "--plan",
            PLAN_INSIDE,
            "--lab",
            LAB_INSIDE[ros],
            "--ros",
            str(ros),
            "--out",
            "/out",
            # NAME=PATH as an argument of its own: the sandbox rewrites the path after "="
            *(arg for path in names for arg in ("--file", f"{names[path]}={readonly[path]}")),
        ]
        limits = limits or Limits()
        result = run_sandboxed(
            argv,
            readonly=readonly,
            writable_dir=out,
            limits=limits,
            slot=slot,
            milestones=plan_milestones(specs, limits, run_seconds or {}),
        )
    runs: dict[str, BerkeleyRunCapture] = {}
    problems: dict[str, str] = {}
    stopped = describe_failure(result, out)
    # the run the process was in when it stopped: the first without its run.json
    current = next((s.name for s in specs if not (out / s.name / RUN_FILE).is_file()), None)
    for spec in specs:
        folder = out / spec.name
        if not (folder / RUN_FILE).is_file():
            problems[spec.name] = stopped or (
                f"it ended before this run (exit status {result.returncode}): does the code "
                "call exit() or os._exit()?"
            )
            if stopped and spec.name != current:  # the runs after the one that stopped
                problems[spec.name] = f"not run: {stopped}"
            continue
        try:
            runs[spec.name] = load_berkeley_run(folder, BERKELEY_ATTRIBUTES)
        except CaptureError as exc:
            problems[spec.name] = f"its output could not be used: {exc}"
    return PlanOutcome(runs, problems, result)


def copy_run(source: Path, target: Path) -> None:
    """Keep a finished run's folder (for the reference's cache), replacing what was there."""
    partial = target.with_name(target.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(source, partial)
    (partial / "complete").write_text("")
    shutil.rmtree(target, ignore_errors=True)
    partial.rename(target)
