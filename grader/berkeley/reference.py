"""The reference's runs for the Berkeley grader, and the known mistakes' runs made over it: each
run done once, in the sandbox as a submission's is, and cached on disk under a key of the
reference, the kit's runners and the run.

The grader never imports the reference: it runs in the sandbox and hands back captures. Nothing
here reads a correct map; `RunSource` lets the students' self-check put the shipped maps in its
place.
"""

from __future__ import annotations

import dataclasses
import hashlib
import tempfile
import threading
from pathlib import Path
from typing import Protocol

import occugrid
from grader.berkeley.hints import (
    MISTAKES,
    mistake_package,
)
from grader.berkeley.lab import lab_launch
from grader.berkeley.runs import (
    RunSpec,
    copy_run,
    run_berkeley_plan,
)
from grader.capture_validation import BerkeleyRunCapture, load_berkeley_run
from grader.runs import tree_digest
from grader.sandbox import Limits
from occugrid import paths
from occugrid import sandbox_capture as child
from occugrid.errors import SubmissionError
from occugrid.sandbox_capture import BERKELEY_ATTRIBUTES


class RunSource(Protocol):
    """Where checkpoint 2's expected maps come from: the reference's runs, or (the students'
    self-check) the shipped correct maps."""

    compared_with: str  # how the results name them: "reference", "correct map"

    def runs(self, specs: list[RunSpec], slot: int = 0) -> dict[str, BerkeleyRunCapture]: ...

    def mistake_runs(
        self, specs: list[RunSpec], slot: int = 0
    ) -> dict[str, dict[str, BerkeleyRunCapture]]:
        """The known mistakes' runs (`grader.berkeley.hints.MISTAKES`), by mistake and run name;
        a mistake or a run that is not to be had is left out (its hint is not given)."""
        ...


class BerkeleyReference:
    """The reference's runs, each done once and cached on disk under a key of the reference, the
    kit's runners and the run (bag, launch file, overrides, seed). `ros`: the lab's form the
    reference is written in (the ROS 2 reference: reference_solution/berkeley_ros2/mapping);
    `mistakes_of`: the ROS 1 reference the known mistakes subclass (default: `reference` for
    ROS 1, the kit's ROS 1 reference for ROS 2)."""

    compared_with = "reference"

    def __init__(
        self,
        reference: Path,
        cache_dir: Path | None,
        limits: Limits,
        *,
        ros: int = 1,
        mistakes_of: Path | None = None,
    ) -> None:
        self.reference = reference
        self.limits = limits
        self.ros = ros
        self.mistakes_of = mistakes_of
        self._tmp = None
        if cache_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="occugrid-berkeley-ref-")
            cache_dir = Path(self._tmp.name)
        cache_dir.mkdir(parents=True, exist_ok=True)
        self.cache_dir = cache_dir
        self._memo: dict[str, BerkeleyRunCapture] = {}
        self._lock = threading.Lock()  # grade-all's workers share one cache
        from occugrid.assignments import berkeley as runner  # noqa: PLC0415
        from occugrid.assignments import berkeley_ros2 as runner_ros2  # noqa: PLC0415

        parts = [tree_digest(reference), occugrid.__version__, str(ros)]
        parts += [tree_digest(Path(m.__file__ or "")) for m in (child, runner, runner_ros2)]
        self._salt = hashlib.sha256("\n".join(parts).encode()).hexdigest()[:12]
        self._mistakes: dict[str, BerkeleyReference] | None = None

    def mistake_runs(
        self, specs: list[RunSpec], slot: int = 0
    ) -> dict[str, dict[str, BerkeleyRunCapture]]:
        """Each known mistake's runs, made (once, cached beside the reference's) by a package
        of the mistake's class over this reference's module (in a temporary folder). The
        mistakes are ROS 1 nodes: for a ROS 2 reference they subclass the kit's ROS 1 reference
        and run the same bags and overrides with the ROS 1 lab's launch file."""
        if self.ros == 2:
            specs = [dataclasses.replace(spec, launch=lab_launch(1)) for spec in specs]
        with self._lock:
            if self._mistakes is None:
                from occugrid.assignments.berkeley import resolve_package  # noqa: PLC0415

                ros1_reference = self.mistakes_of or (
                    self.reference if self.ros == 1 else paths.reference_solution("berkeley")
                )
                module = resolve_package(ros1_reference).module
                # the packages hold copies of the reference: not in the cache, which an
                # autograder zip ships; their runs' keys depend on their bytes, not their place
                self._packages = tempfile.TemporaryDirectory(prefix="occugrid-mistakes-")
                folder = Path(self._packages.name)
                self._mistakes = {
                    name: BerkeleyReference(
                        mistake_package(module, name, folder / name), self.cache_dir, self.limits
                    )
                    for name in MISTAKES
                }
        found = {}
        for name, runs in self._mistakes.items():
            try:
                found[name] = runs.runs(specs, slot)
            except SubmissionError:
                continue  # a hint is a courtesy: a mistake that cannot run gives none
        return found

    def runs(self, specs: list[RunSpec], slot: int = 0) -> dict[str, BerkeleyRunCapture]:
        with self._lock:
            found: dict[str, BerkeleyRunCapture] = {}
            todo: list[tuple[RunSpec, Path]] = []
            for spec in specs:
                key = f"berkeley-{self._salt}-{spec.key()}"
                folder = self.cache_dir / key
                if key in self._memo:
                    found[spec.name] = self._memo[key]
                elif (folder / "complete").exists():
                    found[spec.name] = self._memo[key] = load_berkeley_run(
                        folder, BERKELEY_ATTRIBUTES
                    )
                else:
                    todo.append((spec, folder))
            if todo:
                with tempfile.TemporaryDirectory(prefix=".run-", dir=self.cache_dir) as tmp:
                    outcome = run_berkeley_plan(
                        self.reference,
                        [s for s, _ in todo],
                        Path(tmp),
                        limits=self.limits,
                        slot=slot,
                        ros=self.ros,
                    )
                    for spec, folder in todo:
                        run = outcome.runs.get(spec.name)
                        if run is None or run.failure or run.grid is None:
                            why = outcome.problems.get(spec.name) or (run.message if run else "")
                            msg = f"the reference failed on {spec.name}: {why or 'no map'}"
                            raise SubmissionError(msg)
                        copy_run(Path(tmp) / spec.name, folder)
                        found[spec.name] = self._memo[folder.name] = run
            return found
