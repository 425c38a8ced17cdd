"""What a DD2410 update that fails matches: the mistakes real students make in `update_map`'s
OccupancyGridUpdate, each found by reading the map as that mistake reads it and comparing.

Every variant is built from the run's own map after the failing scan (no reference needed, so
the grader and `occugrid check` give the same hint): the rows bottom to top or shifted by one,
x and y swapped, column-major, the offsets left at 0, the data 2-D, and fields the update does
not have (`update.w` for `update.width`: the course's classes accept any attribute). A hint is
given only when the update's data equals a variant exactly. This module never runs code.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from grader.capture_validation import KthCapture
from grader.kth.compare import map_states

_LOOP = (
    "loop y from update.y to update.y + height - 1 and, inside it, x from update.x to "
    "update.x + width - 1, appending grid_map[x, y]"
)
_LOW = {0: "y", 1: "y+1", -1: "y-1"}  # the first row a loop shifted by `shift` reads
_HIGH = {0: "y+height-1", 1: "y+height", -1: "y+height-2"}  # and its last


def _row_variants(
    state: np.ndarray, x: int, y: int, w: int, h: int
) -> Iterator[tuple[np.ndarray, str]]:
    """The rectangle's data as a loop over the wrong rows gives it: bottom to top, shifted by one
    row (reading a row outside the rectangle), or both."""
    height = state.shape[0]
    for shift in (0, 1, -1):
        for reverse in (False, True):
            if (shift, reverse) == (0, False) or y + shift < 0 or y + shift + h > height:
                continue
            rows = np.arange(y + shift, y + shift + h)
            block = state[rows[::-1] if reverse else rows, x : x + w]
            low, high = _LOW[shift], _HIGH[shift]
            words = f"{high} .. {low}" if reverse else f"{low} .. {high}"
            first, last = (rows[-1], rows[0]) if reverse else (rows[0], rows[-1])
            told = (
                f"Your update's rows are the map's rows {words} (here {first} .. {last}; the "
                f"rectangle's rows are {y} .. {y + h - 1})"
            )
            yield block.reshape(-1), f"{told}: {_LOOP}."


def _order_variants(
    state: np.ndarray, x: int, y: int, w: int, h: int
) -> Iterator[tuple[np.ndarray, str]]:
    yield (
        state[y : y + h, x : x + w].T.reshape(-1),
        "Your update's data is column-major (x in the outer loop, y in the inner one); the "
        f"data is row-major, index (y - update.y) * width + (x - update.x): {_LOOP}.",
    )
    height, width = state.shape
    if x + w <= height and y + h <= width:
        yield (
            state[x : x + w, y : y + h].T.reshape(-1),
            "Your update's data reads grid_map[y, x]: x and y are swapped (the map is indexed "
            f"grid_map[x, y], x the column and y the row): {_LOOP}.",
        )


def _offset_hint(
    state: np.ndarray, cells: np.ndarray, data: np.ndarray, w: int, h: int
) -> str | None:
    """x and y left at 0: the data is the map's block of the same size somewhere else, one
    that covers every cell the scan changed."""
    height, width = state.shape
    cx, cy = cells % width, cells // width
    if not cells.size:
        return None
    for x0 in range(max(int(cx.max()) - w + 1, 0), min(int(cx.min()), width - w) + 1):
        for y0 in range(max(int(cy.max()) - h + 1, 0), min(int(cy.min()), height - h) + 1):
            if np.array_equal(state[y0 : y0 + h, x0 : x0 + w].reshape(-1), data):
                return (
                    f"Your update's x and y are 0, but its data is the map's {w}x{h} block at "
                    f"x = {x0}, y = {y0}: set update.x and update.y to the rectangle's smallest "
                    "x and y index."
                )
    return None


def _attribute_hint(capture: KthCapture, w: int, h: int) -> str | None:
    names = capture.update_attributes
    if not names:
        return None
    listed = ", ".join(f"update.{n}" for n in names)
    hint = (
        f"Your update sets {listed}, which an OccupancyGridUpdate does not have: its fields "
        "are x, y, width, height and data. The course's message class accepts any attribute, "
        "so nothing failed"
    )
    if w == 0 or h == 0:
        return (
            f"{hint}, but width and height stayed {w} and {h}: set update.width and update.height."
        )
    return f"{hint}: the judge reads only the fields."


def _form_hint(capture: KthCapture, state: np.ndarray) -> str | None:
    form = capture.update_data_form
    if form is None:
        return None
    k = form.scan_index
    x, y, w, h = (int(v) for v in capture.update_rects[k])
    data = capture.update_data.part(k)  # flattened row by row
    told = (
        f"Your update's data is a 2-D {form.kind} ({form.rows} rows of {form.cols} values); "
        "an OccupancyGridUpdate's data is one flat list"
    )
    block = state[y : y + h, x : x + w] if w > 0 and h > 0 else np.zeros((0, 0))
    if (form.rows, form.cols) == (h, w) and np.array_equal(block.reshape(-1), data):
        return (
            f"{told}. Its rows are the map's rows y .. y+height-1 in order, so flatten them: "
            "[v for row in rows for v in row] (a numpy array: .reshape(-1).tolist())."
        )
    if (form.rows, form.cols) == (w, h) and np.array_equal(block.T.reshape(-1), data):
        return f"{told}, and its rows are the map's columns (one per x): {_LOOP}, into one list."
    return f"{told}: {_LOOP}."


def update_hint(capture: KthCapture, scan: int) -> str | None:
    """The known mistake the update of `scan` (its first failing one) matches, as a hint."""
    cells, state = next((c, m.copy()) for k, c, m in map_states(capture) if k == scan)
    form = capture.update_data_form
    if form is not None and form.scan_index == scan:
        return _form_hint(capture, state)
    x, y, w, h = (int(v) for v in capture.update_rects[scan])
    attributes = _attribute_hint(capture, w, h)
    data = capture.update_data.part(scan)
    if attributes or not data.size or w <= 0 or h <= 0 or w * h != data.size:
        return attributes
    if x == 0 and y == 0:
        offsets = _offset_hint(state, cells, data, w, h)
        if offsets:
            return offsets
    height, width = state.shape
    if x + w > width or y + h > height:
        return None
    variants = (*_row_variants(state, x, y, w, h), *_order_variants(state, x, y, w, h))
    return next((hint for variant, hint in variants if np.array_equal(variant, data)), None)
