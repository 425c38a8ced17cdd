"""Grade one DD2410 submission: run it and the reference on every bag, compare, explain.

E when every bag's occupied cells are right; C when, on every bag, the map with free space, every
update and the inflated map are right as well; F otherwise (design.md, "Grading rules").
The reference's captures (and those of the known-mistake variants used for hints) are cached per
bag and per reference, so a class is graded against one reference run per bag. The reference runs
and the submission's share one `KthSetup` (the map geometry, topics and laser mounting), the
reference's.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import socket
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import occugrid
from grader.capture_validation import KthCapture, Ragged, load_kth_capture
from grader.kth.compare import (
    UPDATE_RULES,
    BagComparison,
    Criterion,
    compare_kth,
    compare_maps,
    occupied_mask,
)
from grader.kth.runs import run_kth_bags, run_kth_capture
from grader.kth.update_hints import update_hint
from grader.limits import bag_limits
from grader.roles import Roles, load_roles
from grader.runs import pick_submission_file, tree_digest
from grader.sandbox import Limits
from occugrid.assignments.kth import COURSE, KthSetup
from occugrid.errors import SubmissionError
from occugrid.grid import KTH_CELLS

# the criteria of a bag's tests (their ids are CRITERION/BAG), and those E asks for
CRITERIA = ("occupied", "c_map", "updates", "inflated")
E_CRITERIA = ("occupied",)
MISTAKES_FILE = Path(__file__).with_name("mistakes.py")
MISTAKES_DIR = "mistakes"  # beside a bag's correct maps: `<class>.png`, the map each mistake makes

# Known mistakes (classes in mistakes.py, copied as kth_mistakes.py beside the reference): the
# criterion each shows on and the hint.
MISTAKES = {
    "RoundInsteadOfInt": (
        "occupied",
        "Your cells match a solution that rounds with round() where the course truncates with "
        "int(): compute a cell as int((r * cos(angle) + x - origin_x) / resolution).",
    ),
    "YawIgnored": (
        "occupied",
        "Your map matches a solution that leaves out the robot's yaw: each beam's angle is "
        "angle_min + i * angle_increment + yaw, with yaw from get_yaw(pose.pose.orientation).",
    ),
    "RangeMaxInclusive": (
        "occupied",
        "Your cells match a solution that uses readings equal to range_max: a reading of "
        "exactly range_max means no return; keep a beam only when range_min < r < range_max.",
    ),
    "Interleaved": (
        "c_map",
        "Your map matches a solution that writes free space and the occupied endpoint beam by "
        "beam: within one scan, first mark every beam's free cells, then all the endpoints.",
    ),
    "StrictInflation": (
        "inflated",
        "Your inflated map matches one made with a strict disc: a cell at distance exactly "
        "radius from an occupied cell is c-space too (distance <= radius).",
    ),
    "SquareInflation": (
        "inflated",
        "Your inflated map matches one made with a square (every cell with |dx| <= radius and "
        "|dy| <= radius): c-space is a disc, the cells with dx * dx + dy * dy <= radius * radius.",
    ),
    "DiscTooSmall": (
        "inflated",
        "Your inflated map matches a disc one cell too small (radius - 1): c-space reaches every "
        "cell with dx * dx + dy * dy <= radius * radius; check the loop bounds and the radius.",
    ),
    "DiscTooLarge": (
        "inflated",
        "Your inflated map matches a disc one cell too large (radius + 1): c-space reaches only "
        "the cells with dx * dx + dy * dy <= radius * radius; check the loop bounds and the "
        "radius.",
    ),
    "CSpaceOverOccupied": (
        "inflated",
        "Your inflated map writes c-space over occupied cells: an occupied cell stays occupied; "
        "only the other cells within the radius become c-space.",
    ),
}


@dataclass
class BagGrade:
    """The verdict of one bag, with what the report shows."""

    bag: str
    hidden: bool
    problem: str = ""  # why the submission's run gave nothing to compare
    comparison: BagComparison | None = None
    hints: list[str] = field(default_factory=list)
    mine: KthCapture | None = None
    right: KthCapture | None = None
    # a run that failed: its map's changes scan by scan until then (for the replay viewer)
    partial: tuple[Ragged, Ragged] | None = None

    @property
    def e_passed(self) -> bool:
        return self.comparison is not None and self.comparison.e_passed

    @property
    def c_passed(self) -> bool:
        return self.comparison is not None and self.comparison.c_passed


@dataclass
class KthGrade:
    """The verdict of one submission over all bags."""

    submission: Path
    bags: list[BagGrade]
    tolerance: int
    isolation: str
    isolation_note: str
    roles: Roles = field(default_factory=load_roles)
    update_rule: str = "full"  # how the updates were checked (a key of UPDATE_RULES)

    @property
    def numpy_names(self) -> list[str]:
        """The names numpy 2 removed that the submission used, resolved as numpy 1.x did."""
        names = (n for b in self.bags if b.mine is not None for n in b.mine.numpy_names)
        return list(dict.fromkeys(names))

    @property
    def grade(self) -> str:
        """C when every gating test passes, E when every gating test of the occupied cells
        does (all tests gate by default), F otherwise."""
        if self._gating_pass(CRITERIA):
            return "C"
        if self._gating_pass(E_CRITERIA):
            return "E"
        return "F"

    def _gating_pass(self, criteria: tuple[str, ...]) -> bool:
        return bool(self.bags) and all(
            bag.comparison is not None and getattr(bag.comparison, criterion).passed
            for bag in self.bags
            for criterion in criteria
            if self.roles.of("kth", f"{criterion}/{bag.bag}").gating
        )


def find_submission(path: Path) -> Path:
    """The `mapping.py` of a submission given as the file itself or a folder holding it."""
    if path.is_file():
        if path.suffix != ".py":
            msg = f"{path}: a DD2410 submission is a mapping.py file"
            raise SubmissionError(msg)
        return path
    if not path.is_dir():
        msg = f"{path}: no such submission file or folder"
        raise SubmissionError(msg)
    candidates = sorted(p for p in path.rglob("mapping.py") if "__MACOSX" not in p.parts)
    return pick_submission_file(path, "mapping.py", candidates)


class ReferenceRuns:
    """The reference's captures on each bag (and the mistake variants'), run once, cached on
    disk under a key of the reference, the variants, the kit's version and the bag's bytes."""

    def __init__(
        self, reference: Path, cache_dir: Path | None, limits: Limits, setup: KthSetup = COURSE
    ) -> None:
        self.reference = reference
        self.limits = limits
        self.setup = setup
        self._tmp = None
        if cache_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="occugrid-ref-")
            cache_dir = Path(self._tmp.name)
        self.cache_dir = cache_dir
        self._memo: dict[tuple[str, str], KthCapture] = {}
        self._lock = threading.Lock()  # grade-all's workers share one cache
        self._salt = hashlib.sha256(
            reference.read_bytes()
            + MISTAKES_FILE.read_bytes()
            + occugrid.__version__.encode()
            + setup.to_json().encode()
        ).hexdigest()[:16]

    def capture(self, bag: Path, class_name: str = "Mapping", slot: int = 0) -> KthCapture:
        with self._lock:
            return self._capture(bag, class_name, slot)

    def _capture(self, bag: Path, class_name: str, slot: int) -> KthCapture:
        key = (str(bag), class_name)
        if key in self._memo:
            return self._memo[key]
        digest = tree_digest(bag)[:16]  # a ROS2 bag is a folder
        out = self.cache_dir / f"{self._salt}-{digest}" / class_name
        if (out / "complete").exists():
            capture = load_kth_capture(out, self.setup.shape)
        else:
            capture = self._run(bag, class_name, out, slot)
        self._memo[key] = capture
        return capture

    def _run(self, bag: Path, class_name: str, out: Path, slot: int) -> KthCapture:
        # grade-all's workers on other processes or nodes may run the same variant at once:
        # each its own partial folder, and the first to finish is the one kept
        partial = out.with_name(f"{out.name}.partial-{socket.gethostname()}-{os.getpid()}")
        shutil.rmtree(partial, ignore_errors=True)
        files = {self.reference: "mapping.py", MISTAKES_FILE: "kth_mistakes.py"}
        entry = "mapping.py" if class_name in ("Mapping", "MappingE") else "kth_mistakes.py"
        outcome = run_kth_capture(
            files,
            entry,
            bag,
            partial,
            class_name=class_name,
            limits=self.limits,
            slot=slot,
            setup=self.setup,
        )
        if outcome.capture is None:
            msg = f"the reference ({class_name}) failed on {bag.name}: {outcome.problem}"
            raise SubmissionError(msg)
        (partial / "complete").write_text("")
        if (out / "complete").exists():
            shutil.rmtree(partial, ignore_errors=True)
            return load_kth_capture(out, self.setup.shape)
        shutil.rmtree(out, ignore_errors=True)
        try:
            partial.rename(out)
        except OSError:  # another worker's finished the same capture first
            shutil.rmtree(partial, ignore_errors=True)
            return load_kth_capture(out, self.setup.shape)
        return outcome.capture


def mistake_map(capture: KthCapture, criterion: str) -> np.ndarray:
    """The map a known mistake is recognized by, for the criterion it shows on: every cell it
    set occupied (occupied), its final map (c_map) or its inflated map (inflated)."""
    if criterion == "occupied":
        occupied = occupied_mask(capture)
        return np.where(occupied, KTH_CELLS.occupied, KTH_CELLS.unknown).astype(np.int8)
    return capture.final if criterion == "c_map" else capture.inflated


def mistake_maps(bag: Path, references: ReferenceRuns) -> dict[str, np.ndarray]:
    """Per known mistake (MISTAKES), its map of `bag`: what `occugrid maps kth` ships beside the
    correct maps so that `occugrid check` names the mistakes without the reference."""
    return {
        name: mistake_map(references.capture(bag, name), criterion)
        for name, (criterion, _) in MISTAKES.items()
    }


def grade_kth(
    submission: Path,
    bags: list[Path],
    references: ReferenceRuns,
    *,
    tolerance: int = 0,
    hidden: frozenset[str] = frozenset(),
    limits: Limits | None = None,
    slot: int = 0,
    workdir: Path | None = None,
    roles: Roles | None = None,
    update_rule: str = "full",
) -> KthGrade:
    """Run the submission on every bag in the sandbox and grade it against the reference, with
    the reference's setup (map geometry, topics, laser mounting), the updates by `update_rule`,
    each test in the role `roles` (default: the kit's, `grader/roles.json`) gives it.

    Each bag's time limits follow from the reference's callback CPU time on it (`bag_limits`)."""
    solution = find_submission(submission)
    limits = limits or Limits()
    results: list[BagGrade] = []
    isolation, note = "", ""
    reference = {bag: references.capture(bag, slot=slot) for bag in bags}

    def limits_for(bag: Path) -> Limits:
        cpu = reference[bag].stats.get("callback_cpu_seconds", math.inf)
        return bag_limits(limits, float(cpu))

    with tempfile.TemporaryDirectory(prefix="occugrid-grade-", dir=workdir) as tmp:
        runs = run_kth_bags(
            {solution: "mapping.py"},
            "mapping.py",
            bags,
            Path(tmp),
            limits_for,
            slot=slot,
            setup=references.setup,
        )
        for bag, outcome in runs:
            right = reference[bag]
            isolation = outcome.sandbox.isolation
            note = outcome.sandbox.isolation_note
            result = BagGrade(bag.stem, bag.stem in hidden, right=right)
            if outcome.capture is None:
                result.problem = outcome.problem
                result.partial = outcome.partial
            elif outcome.capture.scans != right.scans:
                result.problem = (
                    f"it replayed {outcome.capture.scans} scans where the bag has {right.scans}"
                )
            else:
                result.mine = outcome.capture
                result.comparison = compare_kth(outcome.capture, right, tolerance, update_rule)
                result.hints = hints(result, bag, references, tolerance, slot)
            results.append(result)
    return KthGrade(
        solution, results, tolerance, isolation, note, roles or load_roles(), update_rule
    )


def hints(
    result: BagGrade, bag: Path, references: ReferenceRuns, tolerance: int, slot: int
) -> list[str]:
    """What a student can act on: a known mistake the output matches, and plain observations."""
    comparison, mine, right = result.comparison, result.mine, result.right
    assert comparison is not None and mine is not None and right is not None
    found: list[str] = []
    failed = {
        "occupied": not comparison.occupied.passed,
        "c_map": comparison.occupied.passed and not comparison.c_map.passed,
        "inflated": comparison.c_map.passed and not comparison.inflated.passed,
    }
    for class_name, (criterion, hint) in MISTAKES.items():
        if not failed[criterion]:
            continue
        try:
            variant = references.capture(bag, class_name, slot)
        except SubmissionError:
            continue  # a hint is a courtesy: a variant that cannot run gives none
        if _explains(criterion, mine, right, variant, tolerance):
            found.append(hint)
    if not comparison.c_map.passed and not np.any(mine.final == KTH_CELLS.free):
        found.append(
            "Your map has no free space. That is all E asks; for C, mark the cells of "
            "raytrace(robot cell, endpoint cell) free for every beam of a scan, then the "
            "endpoints occupied."
        )
    failing = next(
        (u for u in (comparison.updates, comparison.updates_other_rule) if u and not u.passed),
        None,
    )
    if failing is not None and failing.first_scan is not None:
        found.extend(filter(None, [update_hint(mine, failing.first_scan)]))
    return found


def rule_contrast(comparison: BagComparison) -> str | None:
    """What a student is told when the updates pass one rule and not the other (shown with
    the updates' verdict even when it passed)."""
    graded, other = comparison.updates, comparison.updates_other_rule
    if other is None or graded.passed == other.passed:
        return None
    rule = comparison.update_rule
    other_rule = next(r for r in UPDATE_RULES if r != rule)
    passing, failing = (rule, other_rule) if graded.passed else (other_rule, rule)
    failed: Criterion = other if graded.passed else graded
    return (
        f"Your updates pass the {passing} rule ({UPDATE_RULES[passing]}) but not the {failing} "
        f"rule ({UPDATE_RULES[failing]}): {failed.detail}. This grading used the {rule} rule."
    )


def _explains(
    criterion: str, mine: KthCapture, right: KthCapture, variant: KthCapture, tolerance: int
) -> bool:
    """The variant is much closer to the submission than the reference is (10x fewer cells)."""
    if criterion == "occupied":
        a, b, c = occupied_mask(mine), occupied_mask(right), occupied_mask(variant)
        to_right, to_variant = int(np.count_nonzero(a != b)), int(np.count_nonzero(a != c))
    else:
        pick = (lambda cap: cap.final) if criterion == "c_map" else (lambda cap: cap.inflated)
        to_right = compare_maps(pick(mine), pick(right), 0, "").differing
        to_variant = compare_maps(pick(mine), pick(variant), 0, "").differing
    return to_variant <= tolerance or to_variant * 10 <= to_right
