"""DD2410 comparisons of a submission's capture with the reference's, bag by bag.

The rules (design.md, facts/kth-dd2410.md):
- E: the cells the submission set occupied (over all scans) are the reference's;
- C: the final map with free space, every update (inside the map, covering every cell its scan
  changed, carrying the map's values after the scan) and the inflated map are right.
  Updates are checked by one of two rules (`UPDATE_RULES`): "full" (the default, what the
  template asks: the data is the map inside the rectangle, row-major) or "geometry" (only x, y,
  width, height, the data's length and covering every changed cell, for a course whose judge
  checks no more, as its hint "check if the x, y, width, height and array length seem
  reasonable" reads).
Each criterion counts differing pixels against a tolerance (default 0, as the course graded) and,
where it helps, names the first scan where the submission goes wrong.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from grader.capture_validation import KthCapture, Ragged
from occugrid.grid import KTH_CELLS


@dataclass(frozen=True)
class Criterion:
    """One checked property of one bag."""

    passed: bool
    differing: int  # pixels (or, for updates, 0/1)
    detail: str
    first_scan: int | None = None


@dataclass
class BagComparison:
    """Every criterion of one bag, plus the masks the report draws."""

    occupied: Criterion
    c_map: Criterion
    updates: Criterion
    inflated: Criterion
    missing_occupied: np.ndarray = field(repr=False)  # (height, width) bool
    extra_occupied: np.ndarray = field(repr=False)
    update_rule: str = "full"  # the rule `updates` was graded by
    updates_other_rule: Criterion | None = None  # the same updates by the other rule

    @property
    def e_passed(self) -> bool:
        return self.occupied.passed

    @property
    def c_passed(self) -> bool:
        return (
            self.occupied.passed
            and self.c_map.passed
            and self.updates.passed
            and (self.inflated.passed)
        )


def occupied_mask(capture: KthCapture) -> np.ndarray:
    """Every cell the run set occupied in some scan (seen through the map's writes, plus the
    final map's occupied cells for a solution that bypassed the map's API)."""
    height, width = capture.shape
    mask = np.zeros(height * width, dtype=bool)
    mask[capture.occupied_writes.flat] = True
    mask |= capture.final.reshape(-1) == KTH_CELLS.occupied
    return mask.reshape(height, width)


def _first_divergence(sub: list[np.ndarray], ref: list[np.ndarray], size: int) -> int | None:
    """First scan after which the cumulative sets of cells (occupied writes) differ."""
    in_sub = np.zeros(size, dtype=bool)
    in_ref = np.zeros(size, dtype=bool)
    mismatched = 0
    for k, (a, b) in enumerate(zip(sub, ref, strict=True)):
        touched = np.union1d(a, b)
        before = int(np.count_nonzero(in_sub[touched] != in_ref[touched]))
        in_sub[a] = True
        in_ref[b] = True
        mismatched += int(np.count_nonzero(in_sub[touched] != in_ref[touched])) - before
        if mismatched:
            return k
    return None


def first_state_divergence(sub: KthCapture, ref: KthCapture) -> int | None:
    """First scan after which the maps (as the scans' changes rebuild them) differ."""
    return first_changes_divergence(
        (sub.diffs, sub.diff_values), (ref.diffs, ref.diff_values), sub.final.size
    )


def first_changes_divergence(
    sub: tuple[Ragged, Ragged], ref: tuple[Ragged, Ragged], size: int
) -> int | None:
    """First scan after which two maps of `size` cells, each given as its per-scan changed
    cells and their values, differ (over the scans both have: a crashed run has fewer)."""
    a = np.full(size, KTH_CELLS.unknown, dtype=np.int8)
    b = a.copy()
    (sub_cells, sub_values), (ref_cells, ref_values) = sub, ref
    mismatched = 0
    for k in range(min(len(sub_cells), len(ref_cells))):
        touched = np.union1d(sub_cells.part(k), ref_cells.part(k))
        before = int(np.count_nonzero(a[touched] != b[touched]))
        a[sub_cells.part(k)] = sub_values.part(k)
        b[ref_cells.part(k)] = ref_values.part(k)
        mismatched += int(np.count_nonzero(a[touched] != b[touched])) - before
        if mismatched:
            return k
    return None


def compare_occupied(sub: KthCapture, ref: KthCapture, tolerance: int) -> tuple[Criterion, ...]:
    """E: the submission's occupied cells against the reference's."""
    mine, right = occupied_mask(sub), occupied_mask(ref)
    missing, extra = right & ~mine, mine & ~right
    differing = int(missing.sum() + extra.sum())
    passed = differing <= tolerance
    first = None
    if differing:
        first = _first_divergence(
            [sub.occupied_writes.part(k) for k in range(sub.scans)],
            [ref.occupied_writes.part(k) for k in range(ref.scans)],
            sub.final.size,
        )
    detail = (
        f"{int(right.sum())} occupied cells expected; {int(missing.sum())} missing, "
        f"{int(extra.sum())} extra"
    )
    return Criterion(passed, differing, detail, first), missing, extra


def compare_maps(mine: np.ndarray, right: np.ndarray, tolerance: int, what: str) -> Criterion:
    differing = int(np.count_nonzero(mine != right))
    return Criterion(
        differing <= tolerance, differing, f"{differing} of {right.size} {what} differ"
    )


UPDATE_RULES = {
    "full": "the data is the map inside the rectangle, row-major, after all of the scan's writes",
    "geometry": "only x, y, width, height and the data's length are checked, and that the "
    "rectangle covers every cell the scan changed",
}


def map_states(capture: KthCapture) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """Scan by scan: the index, the cells the scan changed (flat) and the map after it, shape
    (height, width) (one array, updated in place: copy what you keep)."""
    height, width = capture.shape
    state = np.full(height * width, KTH_CELLS.unknown, dtype=np.int8)
    for k in range(capture.scans):
        cells = capture.diffs.part(k)
        state[cells] = capture.diff_values.part(k)
        yield k, cells, state.reshape(height, width)


def update_verdicts(capture: KthCapture, rule: str = "full") -> np.ndarray:
    """Per scan, whether its update is right by `rule` (what the viewer marks on each scan)."""
    right = np.zeros(capture.scans, dtype=bool)
    for k, cells, state in map_states(capture):
        right[k] = not _update_problem(capture, k, cells, state, rule)
    return right


def check_updates(capture: KthCapture, rule: str = "full") -> Criterion:
    """C: after every scan, the update is a correct update of the map as it then is, by `rule`
    (a key of UPDATE_RULES)."""
    for k, cells, state in map_states(capture):
        problem = _update_problem(capture, k, cells, state, rule)
        if problem:
            return Criterion(False, 1, f"scan {k}: {problem}", k)
    return Criterion(True, 0, f"all {capture.scans} updates correct")


def _update_problem(
    capture: KthCapture, k: int, cells: np.ndarray, state: np.ndarray, rule: str
) -> str:
    height, width = state.shape
    x, y, w, h = (int(v) for v in capture.update_rects[k])
    data = capture.update_data.part(k)
    form = capture.update_data_form
    if form is not None and form.scan_index == k:
        return (
            f"the update's data is a 2-D {form.kind} of {form.rows} rows of {form.cols} values "
            "(an OccupancyGridUpdate's data is one flat list of cell values)"
        )
    if data.size == 0:
        return (
            f"the update has no data though the scan changed {cells.size} cells"
            if (cells.size)
            else ""
        )
    if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > width or y + h > height:
        return (
            f"the update rectangle (x={x}, y={y}, width={w}, height={h}) does not lie inside "
            f"the {width}x{height} map"
        )
    if w * h != data.size:
        return f"the update has {data.size} values for a {w}x{h} rectangle ({w * h} cells)"
    cx, cy = cells % width, cells // width
    outside = np.flatnonzero((cx < x) | (cx >= x + w) | (cy < y) | (cy >= y + h))
    if outside.size:
        i = outside[0]
        return (
            f"the update rectangle (x={x}, y={y}, width={w}, height={h}) misses cell "
            f"({cx[i]}, {cy[i]}), which the scan changed ({outside.size} such cells)"
        )
    if rule == "geometry":
        return ""
    block = state[y : y + h, x : x + w].reshape(-1)
    wrong = np.flatnonzero(block != data)
    if wrong.size:
        i = wrong[0]
        return (
            f"the update says {int(data[i])} at cell ({x + i % w}, {y + i // w}) but the map "
            f"holds {int(block[i])} after the scan ({wrong.size} such cells; was the data read "
            "before all of the scan's writes, or in column-major order?)"
        )
    return ""


def compare_updates(capture: KthCapture, rule: str) -> tuple[Criterion, Criterion]:
    """The updates by `rule`, and by the other rule (what a student is told when the two
    verdicts differ)."""
    other = next(r for r in UPDATE_RULES if r != rule)
    return check_updates(capture, rule), check_updates(capture, other)


def compare_kth(
    sub: KthCapture, ref: KthCapture, tolerance: int = 0, update_rule: str = "full"
) -> BagComparison:
    """Every criterion of one bag, the updates by `update_rule`."""
    occupied, missing, extra = compare_occupied(sub, ref, tolerance)
    c_map = compare_maps(sub.final, ref.final, tolerance, "cells of the final map")
    if c_map.differing:
        c_map = Criterion(
            c_map.passed, c_map.differing, c_map.detail, first_state_divergence(sub, ref)
        )
    updates, other = compare_updates(sub, update_rule)
    return BagComparison(
        occupied=occupied,
        c_map=c_map,
        updates=updates,
        inflated=compare_maps(sub.inflated, ref.inflated, tolerance, "cells of the inflated map"),
        missing_occupied=missing,
        extra_occupied=extra,
        update_rule=update_rule,
        updates_other_rule=other,
    )
