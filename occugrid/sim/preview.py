"""A picture of a world with the robots' trajectories, to check a simulation by eye (Pillow).

The picture covers the DD2410 course map ([-3.75, 3.75] m squared) with +y up; walls black,
round obstacles grey, the mapping robot's path blue, the other robot's red, optional points (laser
endpoints) green. It is a visual aid only: correct maps are drawn elsewhere.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from occugrid.sim import geometry
from occugrid.sim.worlds import World

_COLOURS = ((40, 90, 220), (220, 40, 40), (200, 120, 0), (120, 0, 160))


def world_preview(
    world: World,
    tracks: Sequence[np.ndarray] = (),
    points: np.ndarray | None = None,
    *,
    extent: float = 3.75,
    px_per_m: float = 100.0,
) -> Image.Image:
    """The world as an RGB image; `tracks` are (T, 2) paths, `points` (P, 2) dots."""
    size = round(2 * extent * px_per_m)

    def px(xy: np.ndarray) -> list[tuple[float, float]]:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return [((x + extent) * px_per_m, (extent - y) * px_per_m) for x, y in xy]

    image = Image.new("RGB", (size, size), (235, 235, 235))
    draw = ImageDraw.Draw(image)
    xmin, ymin, xmax, ymax = world.interior
    draw.rectangle([*px([xmin, ymax])[0], *px([xmax, ymin])[0]], fill=(255, 255, 255))
    for start, end, thickness in world.walls:
        corners = geometry.box_segments(start, end, thickness)[:, 0]
        draw.polygon(px(corners), fill=(0, 0, 0))
    for x, y, r in world.circles:
        (left, top), (right, bottom) = px([[x - r, y + r], [x + r, y - r]])
        draw.ellipse([left, top, right, bottom], fill=(110, 110, 110))
    if points is not None:
        for x, y in px(points):
            draw.point((x, y), fill=(0, 160, 0))
    for i, track in enumerate(tracks):
        colour = _COLOURS[i % len(_COLOURS)]
        draw.line(px(track), fill=colour, width=2)
        (x, y) = px(track[0])[0]
        draw.ellipse([x - 5, y - 5, x + 5, y + 5], outline=colour, width=2)
    return image


def save_preview(
    path: str | Path,
    world: World,
    tracks: Sequence[np.ndarray] = (),
    points: np.ndarray | None = None,
) -> Path:
    """Write `world_preview(world, tracks, points)` as a PNG."""
    path = Path(path)
    world_preview(world, tracks, points).save(path, format="PNG")
    return path
