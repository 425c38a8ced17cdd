"""The DD2410 palette: one pixel per cell, the course's colours, rows flipped so +y is up."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from occugrid.render import (
    DIFF_EXTRA,
    DIFF_MISSING,
    DIFF_OTHER,
    kth_diff_rgb,
    kth_rgb,
    load_kth_map,
    load_png,
    png_bytes,
    save_kth_map,
)


def test_course_colours_and_flip() -> None:
    grid = np.array([[-1, 0, -128], [-2, 5, -1]], dtype=np.int8)  # row 0 is y = 0
    rgb = kth_rgb(grid)
    assert rgb.shape == (2, 3, 3)
    # image row 0 is the top: y = 1
    assert rgb[0].tolist() == [[255, 255, 0], [0, 0, 255], [128, 128, 128]]
    assert rgb[1].tolist() == [[128, 128, 128], [255, 255, 255], [255, 0, 0]]


def test_png_round_trip(tmp_path: Path) -> None:
    grid = np.full((4, 6), -1, dtype=np.int8)
    grid[1, 2], grid[3, 5], grid[0, 0] = -2, 0, -128
    path = save_kth_map(grid, tmp_path / "m.png")
    assert load_png(path).shape == (4, 6, 3)
    assert np.array_equal(load_kth_map(path), grid)


def test_diff_image_marks_missing_extra_and_other_cells() -> None:
    right = np.array([[-2, -2, 0], [-1, 0, -1]], dtype=np.int8)
    mine = np.array([[-2, 0, 0], [-2, -1, -1]], dtype=np.int8)
    rgb = kth_diff_rgb(mine, right)
    # image row 0 is y = 1: cell (0, 1) extra, (1, 1) other; row 1 is y = 0: (1, 0) missing
    assert rgb[0, 0].tolist() == list(DIFF_EXTRA)
    assert rgb[0, 1].tolist() == list(DIFF_OTHER)
    assert rgb[1, 1].tolist() == list(DIFF_MISSING)
    assert rgb[1, 0].tolist() == [(255 + 470) // 3, (255 + 470) // 3, (0 + 470) // 3]
    assert png_bytes(rgb, scale=3)[:8] == b"\x89PNG\r\n\x1a\n"
