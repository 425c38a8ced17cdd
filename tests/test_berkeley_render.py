"""Pictures of the Berkeley lab: the log-odds map (x right, y up), the cube list as RViz shows
it from above, and the GIF of the map building."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from occugrid.render import (
    RVIZ_BACKGROUND,
    AnimationFrame,
    berkeley_map_figure,
    berkeley_map_rgb,
    cube_list_rgb,
    log_odds_probability,
    save_berkeley_animation,
)


def test_map_is_drawn_x_right_y_up_in_grey_levels() -> None:
    grid = np.zeros((3, 2))  # [ii, jj]: 3 voxels along x, 2 along y
    grid[2, 0] = 50.0  # x largest, y smallest: bottom right, black
    grid[0, 1] = -50.0  # x smallest, y largest: top left, white
    rgb = berkeley_map_rgb(grid)
    assert rgb.shape == (2, 3, 3)
    assert rgb[:, :, 0].tolist() == [[255, 128, 128], [128, 128, 0]]
    assert berkeley_map_rgb(grid, 4).shape == (8, 12, 3)
    assert log_odds_probability(np.array([-1e6, 0.0, 1e6])).tolist() == [0.0, 0.5, 1.0]


def test_figure_has_the_map_at_whole_pixels_per_voxel() -> None:
    grid = np.zeros((25, 25))
    grid[0, 0] = 10.0
    figure = berkeley_map_figure(grid, (-10.0, 10.0, -10.0, 10.0), "title")
    assert figure.shape == (34 + 400 + 96, 56 + 400 + 24, 3)
    # voxel (0, 0) is the bottom-left 16 x 16 block of the map
    block = figure[34 + 400 - 16 : 34 + 400, 56 : 56 + 16]
    assert (block == 0).all()
    assert (figure[34 + 400 - 17, 56 + 5] == 128).all()


def test_cubes_are_blended_over_the_rviz_background() -> None:
    points = np.array([[0.5, 0.5, 0.0], [1.5, 0.5, 0.0]])
    colors = np.array([[1.0, 0.0, 0.0, 0.75], [0.0, 0.0, 1.0, 1.0]])
    rgb = cube_list_rgb(points, colors, (1.0, 1.0))
    h, w, _ = rgb.shape
    # 2 x 1 m of cubes and a margin of 4 % of 2 m on each side, 600 pixels wide
    assert (w, h) == (600, 323)
    red = np.round(0.75 * 255 * np.array([1, 0, 0]) + 0.25 * np.array(RVIZ_BACKGROUND))
    assert rgb[h // 2, w // 4].tolist() == red.astype(int).tolist() == [203, 12, 12]
    assert rgb[h // 2, 3 * w // 4].tolist() == [0, 0, 255]
    assert rgb[2, 2].tolist() == list(RVIZ_BACKGROUND)


def test_animation_has_one_frame_per_map(tmp_path: Path) -> None:
    frames = [
        AnimationFrame(np.full((10, 10), v), t, (0.0, 0.0, 0.5), np.array([[1.0, 1.0]]))
        for t, v in ((0.0, 0.0), (0.2, 1.0), (0.4, -1.0))
    ]
    path = save_berkeley_animation(frames, tmp_path / "m.gif", (-5.0, 5.0, -5.0, 5.0), 0.2)
    with Image.open(path) as gif:
        assert (gif.n_frames, gif.size, gif.info["duration"]) == (3, (400, 400), 200)
