"""The DD2410 palette: one pixel per cell, the course's colours, rows flipped so +y is up."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from occugrid.render import kth_rgb, load_kth_map, load_png, save_kth_map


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
