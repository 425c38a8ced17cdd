"""The student's self-check: a solution run on the public bags in the grader's sandbox, compared
with the shipped correct maps (PNG) by the grader's own criteria, with the hints that need no
reference.

It must never need the reference solution: a student's copy of the kit has none. The known
mistakes are named from the maps their variants make of each public bag, which `occugrid maps
kth` ships beside the correct maps (`<bag>/mistakes/<mistake>.png`: maps, never code). What
only the reference's per-scan run could tell (the first scan where the maps part) is left out;
the first scan that wrote a wrong occupied cell is not.
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grader.capture_validation import CaptureError, KthCapture, Ragged, load_scan_changes
from grader.kth.compare import (
    BagComparison,
    Criterion,
    compare_maps,
    compare_occupied,
    compare_updates,
    first_state_divergence,
    occupied_mask,
)
from grader.kth.grade import (
    MISTAKES_DIR,
    BagGrade,
    KthGrade,
    find_submission,
    hints,
    rule_contrast,
)
from grader.kth.runs import run_kth_bags
from grader.kth.viewer import has_scan_data, write_kth_viewers
from grader.report import kth_report_html
from grader.sandbox import Limits
from occugrid.assignments.kth import COURSE, KthSetup, read_pairs
from occugrid.errors import OccugridError, SubmissionError
from occugrid.grid import KTH_CELLS
from occugrid.numpy_compat import describe
from occugrid.render import kth_diff_rgb, load_kth_map, save_kth_map, save_png

CORRECT_MAP_FILES = ("e_map.png", "c_map.png", "c_inflated_map.png")
KTH_REPLAY = "replay.npz"  # the correct map's per-scan changes (`occugrid maps kth` writes it)
CHECK_IMAGES = ("map", "inflated_map", "occupied_diff", "map_diff", "inflated_diff")
_CRITERIA = ("occupied cells (E)", "map with free space (C)", "map updates (C)", "inflated map (C)")


class CorrectMapsError(OccugridError):
    """The correct maps of a bag are missing or are not maps the kit wrote."""


@dataclass(frozen=True)
class CorrectMaps:
    """What the correct maps of one bag say, as int8 maps of shape (height, width)."""

    e_map: np.ndarray  # every cell the correct solution ever set occupied, nothing else
    c_map: np.ndarray  # the final map with free space
    c_inflated_map: np.ndarray


def load_correct_maps(folder: Path, shape: tuple[int, int] = COURSE.shape) -> CorrectMaps:
    """The three correct maps in `folder` (as `occugrid maps kth` writes them) of a map of
    `shape` (height, width), validated."""
    maps = {}
    for name in CORRECT_MAP_FILES:
        path = folder / name
        if not path.is_file():
            msg = (
                f"{path}: missing; the correct maps of a bag are {', '.join(CORRECT_MAP_FILES)} "
                "in a folder named after the bag (instructors make them with `occugrid maps kth`)"
            )
            raise CorrectMapsError(msg)
        maps[name.removesuffix(".png")] = _load_map(path, shape)
    return CorrectMaps(**maps)


def _load_map(path: Path, shape: tuple[int, int]) -> np.ndarray:
    """A shipped map, checked to be a map of `shape` (height, width) and the course's cell
    colours."""
    grid = load_kth_map(path)
    if grid.shape != shape:
        msg = (
            f"{path}: {grid.shape[1]}x{grid.shape[0]} pixels, expected {shape[1]}x{shape[0]} "
            "(the map's width x height)"
        )
        raise CorrectMapsError(msg)
    if not np.isin(grid, list(KTH_CELLS)).all():
        msg = f"{path}: has colours that are not the course's cell colours"
        raise CorrectMapsError(msg)
    return grid


def correct_capture(maps: CorrectMaps, scans: int) -> KthCapture:
    """A capture standing for the correct solution as far as its maps tell: the final and inflated
    maps, and every occupied cell as if the first scan wrote it (the maps hold no per-scan data,
    so nothing that reads per-scan data may be given this capture)."""
    occupied = np.flatnonzero(maps.e_map.reshape(-1) == KTH_CELLS.occupied).astype(np.int32)
    first_scan_only = np.full(scans + 1, occupied.size, dtype=np.int64)
    first_scan_only[0] = 0
    nothing = np.zeros(scans + 1, dtype=np.int64)
    return KthCapture(
        final=maps.c_map,
        inflated=maps.c_inflated_map,
        stamps=np.zeros(scans, dtype=np.int64),
        update_rects=np.zeros((scans, 4), dtype=np.int64),
        update_data=Ragged(nothing, np.zeros(0, dtype=np.int8)),
        diffs=Ragged(nothing, np.zeros(0, dtype=np.int32)),
        diff_values=Ragged(nothing, np.zeros(0, dtype=np.int8)),
        occupied_writes=Ragged(first_scan_only, occupied),
        stats={},
    )


def with_shipped_replay(right: KthCapture, folder: Path, shape: tuple[int, int]) -> KthCapture:
    """`right` with the correct map's per-scan changes from `folder/replay.npz` (what `occugrid
    maps kth` ships for the replay viewer), validated; unchanged when the kit has none."""
    path = folder / KTH_REPLAY
    if not path.is_file():
        return right
    try:
        diffs, values = load_scan_changes(path, shape, right.scans, cell_values=True)
    except CaptureError as exc:
        msg = f"{folder}/{exc}; remake it with `occugrid maps kth`"
        raise CorrectMapsError(msg) from exc
    replayed = dataclasses.replace(right, diffs=diffs, diff_values=values)
    if not has_scan_data(replayed):
        msg = (
            f"{path}: does not rebuild {folder / 'c_map.png'}; remake both with `occugrid maps kth`"
        )
        raise CorrectMapsError(msg)
    return replayed


def first_wrong_occupied_scan(mine: KthCapture, expected: np.ndarray) -> int | None:
    """The first scan that set occupied a cell the correct solution never sets occupied."""
    wrong = ~expected.reshape(-1)
    for k in range(mine.scans):
        if wrong[mine.occupied_writes.part(k)].any():
            return k
    return None


def compare_with_correct_maps(
    mine: KthCapture, right: KthCapture, tolerance: int = 0, update_rule: str = "full"
) -> BagComparison:
    """The grader's four criteria of one bag, with `right` made by `correct_capture`."""
    occupied, missing, extra = compare_occupied(mine, right, tolerance)
    # compare_occupied's first scan reads the reference's per-scan writes, which the maps lack
    occupied = dataclasses.replace(
        occupied, first_scan=first_wrong_occupied_scan(mine, occupied_mask(right))
    )
    updates, other = compare_updates(mine, update_rule)
    return BagComparison(
        occupied=occupied,
        c_map=compare_maps(mine.final, right.final, tolerance, "cells of the final map"),
        updates=updates,
        inflated=compare_maps(
            mine.inflated, right.inflated, tolerance, "cells of the inflated map"
        ),
        missing_occupied=missing,
        extra_occupied=extra,
        update_rule=update_rule,
        updates_other_rule=other,
    )


class ShippedMistakes:
    """Stands in for the grader's ReferenceRuns when it asks for a known-mistake variant: the
    map the variant makes of the bag, as shipped in `maps_dir/<bag>/mistakes/`, as a capture
    whose maps are all that one map (the hints compare only the map of the mistake's
    criterion). A bag without it gives no such hints."""

    def __init__(self, maps_dir: Path, scans: int, shape: tuple[int, int]) -> None:
        self.maps_dir = maps_dir
        self.scans = scans
        self.shape = shape

    def capture(self, bag: Path, class_name: str = "Mapping", slot: int = 0) -> KthCapture:
        path = self.maps_dir / bag.stem / MISTAKES_DIR / f"{class_name}.png"
        if not path.is_file():
            msg = f"{path}: missing (instructors make it with `occugrid maps kth`)"
            raise SubmissionError(msg)
        grid = _load_map(path, self.shape)
        return correct_capture(CorrectMaps(grid, grid, grid), self.scans)


def check_kth(
    solution: Path,
    bags: list[Path],
    maps_dir: Path,
    *,
    tolerance: int = 0,
    limits: Limits | None = None,
    setup: KthSetup = COURSE,
    update_rule: str = "full",
) -> KthGrade:
    """Run `solution` (a mapping.py or its folder) on every bag in the sandbox, with `setup`'s
    map and topics, and grade it against the correct maps in `maps_dir/<bag name>/`."""
    entry = find_submission(solution)
    correct = {bag.stem: load_correct_maps(maps_dir / bag.stem, setup.shape) for bag in bags}
    limits = limits or Limits()
    graded: list[BagGrade] = []
    isolation, note = "", ""
    with tempfile.TemporaryDirectory(prefix="occugrid-check-") as tmp:
        runs = run_kth_bags(
            {entry: "mapping.py"}, "mapping.py", bags, Path(tmp), lambda _: limits, setup=setup
        )
        for bag, outcome in runs:
            scans = len(read_pairs(bag, setup)[0])
            isolation, note = outcome.sandbox.isolation, outcome.sandbox.isolation_note
            right = with_shipped_replay(
                correct_capture(correct[bag.stem], scans), maps_dir / bag.stem, setup.shape
            )
            result = BagGrade(bag.stem, hidden=False, right=right)
            if outcome.capture is None:
                result.problem = outcome.problem
                result.partial = outcome.partial
            elif outcome.capture.scans != scans:
                result.problem = (
                    f"it replayed {outcome.capture.scans} scans where the bag has {scans}"
                )
            else:
                result.mine = outcome.capture
                result.comparison = compare_with_correct_maps(
                    outcome.capture, right, tolerance, update_rule
                )
                if result.comparison.c_map.differing and has_scan_data(right):
                    # the grader's first scan where the maps part, from the shipped replay
                    first = first_state_divergence(outcome.capture, right)
                    c_map = dataclasses.replace(result.comparison.c_map, first_scan=first)
                    result.comparison.c_map = c_map
                shipped = ShippedMistakes(maps_dir, scans, setup.shape)
                result.hints = hints(result, bag, shipped, tolerance, 0)  # type: ignore[arg-type]
            graded.append(result)
    return KthGrade(entry, graded, tolerance, isolation, note, update_rule=update_rule)


def bag_verdict(bag: BagGrade) -> str:
    """C, E or F, as the grader's results give it per bag."""
    return "C" if bag.c_passed else "E" if bag.e_passed else "F"


def _criterion_line(name: str, criterion: Criterion) -> str:
    state = "passed" if criterion.passed else "failed"
    line = f"  {name:<25}{state}  {criterion.detail}"
    first = criterion.first_scan
    if not criterion.passed and first is not None and not criterion.detail.startswith("scan "):
        line += f" (first wrong after scan {first})"
    return line


def check_summary(grade: KthGrade) -> str:
    """What `occugrid check` prints: a verdict per bag, its criteria and hints, the grade."""
    lines = [
        f"DD2410 self-check of {grade.submission} on {len(grade.bags)} public bag(s), "
        f"tolerance {grade.tolerance} pixels, updates checked by the {grade.update_rule} rule"
    ]
    for bag in grade.bags:
        lines.append(f"{bag.bag}: {bag_verdict(bag)}")
        if bag.comparison is None:
            lines.extend(f"  {line}" for line in f"no result: {bag.problem}".splitlines())
            continue
        c = bag.comparison
        for name, criterion in zip(
            _CRITERIA, (c.occupied, c.c_map, c.updates, c.inflated), strict=True
        ):
            lines.append(_criterion_line(name, criterion))
        lines.extend(f"  hint: {hint}" for hint in [*bag.hints, *filter(None, [rule_contrast(c)])])
    lines.append(
        f"Grade on these bags: {grade.grade} (the course's grade also counts its hidden bags)"
    )
    if grade.numpy_names:
        lines.append(describe(grade.numpy_names))
    if grade.isolation_note:
        lines.append(f"Sandbox: {grade.isolation_note}")
    return "\n".join(lines)


def _occupied_grid(mask: np.ndarray) -> np.ndarray:
    return np.where(mask, KTH_CELLS.occupied, KTH_CELLS.unknown).astype(np.int8)


def write_check_files(
    grade: KthGrade,
    out: Path,
    bags: list[Path] | None = None,
    setup: KthSetup = COURSE,
    *,
    mcap: bool = False,
) -> list[Path]:
    """report.html and, per bag with a result, the solution's maps and the diff images:
    `out/<bag>/{map, inflated_map, occupied_diff, map_diff, inflated_diff}.png`; with `bags`
    (those checked on), each bag's replay viewer `out/viewers/<bag>.html` (with `mcap`, also as
    a ROS 2 bag `out/viewers/<bag>_replay/`)."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    viewers, no_viewer = ([], {})
    if bags:
        viewers, no_viewer = write_kth_viewers(grade, bags, out, setup, mcap=mcap)
    written_viewers = [out / entry["path"] for entry in viewers]
    for bag in grade.bags:
        folder = out / bag.bag
        for stale in CHECK_IMAGES:
            (folder / f"{stale}.png").unlink(missing_ok=True)
        if bag.mine is None or bag.right is None:
            continue
        mine, right = bag.mine, bag.right
        mine_occ = _occupied_grid(occupied_mask(mine))
        right_occ = _occupied_grid(occupied_mask(right))
        written += [
            save_kth_map(mine.final, folder / "map.png"),
            save_kth_map(mine.inflated, folder / "inflated_map.png"),
            save_png(kth_diff_rgb(mine_occ, right_occ), folder / "occupied_diff.png"),
            save_png(kth_diff_rgb(mine.final, right.final), folder / "map_diff.png"),
            save_png(kth_diff_rgb(mine.inflated, right.inflated), folder / "inflated_diff.png"),
        ]
    report = kth_report_html(grade, viewers, no_viewer).replace(
        "<h1>DD2410 Mapping</h1>",
        "<h1>DD2410 Mapping: self-check</h1><p>On the public bags against the shipped correct "
        "maps. The course's grade also counts hidden bags.</p>",
        1,
    )
    path = out / "report.html"
    path.write_text(report, encoding="utf-8")
    return [path, *written, *written_viewers]
