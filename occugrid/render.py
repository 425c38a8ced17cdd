"""PNG images of maps: the DD2410 palette and diff images (Pillow; one pixel per cell, +y up).

Rendering never decides anything: it only turns arrays into pictures people would rather look at.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image

# The course's colours for its four cell values; anything else is blue so a stray value shows.
KTH_PALETTE: dict[int, tuple[int, int, int]] = {
    -1: (128, 128, 128),  # unknown
    0: (255, 255, 255),  # free
    -128: (255, 0, 0),  # c-space (the course wrote int8(128))
    -2: (255, 255, 0),  # occupied (the course wrote int8(254))
}
KTH_OTHER = (0, 0, 255)


def kth_rgb(grid: np.ndarray) -> np.ndarray:
    """The RGB image (height, width, 3) of an int8 KTH map of shape (height, width), +y up."""
    grid = np.asarray(grid)
    if grid.ndim != 2:
        msg = f"a map must be 2-D (height, width), got shape {grid.shape}"
        raise ValueError(msg)
    rgb = np.empty((*grid.shape, 3), dtype=np.uint8)
    rgb[:] = KTH_OTHER
    for value, colour in KTH_PALETTE.items():
        rgb[grid == value] = colour
    return rgb[::-1]


def kth_from_rgb(rgb: np.ndarray) -> np.ndarray:
    """The int8 map (height, width) an image made by `kth_rgb` shows; other colours give 127."""
    rgb = np.asarray(rgb)[::-1]
    grid = np.full(rgb.shape[:2], 127, dtype=np.int8)
    for value, colour in KTH_PALETTE.items():
        grid[np.all(rgb == colour, axis=-1)] = value
    return grid


def save_png(rgb: np.ndarray, path: str | Path) -> Path:
    """Write an RGB uint8 array as PNG and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(rgb), mode="RGB").save(path, optimize=False)
    return path


def load_png(path: str | Path) -> np.ndarray:
    """An RGB uint8 array of a PNG file."""
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


def save_kth_map(grid: np.ndarray, path: str | Path) -> Path:
    """Write a KTH map as the course's PNG."""
    return save_png(kth_rgb(grid), path)


def load_kth_map(path: str | Path) -> np.ndarray:
    """Read a PNG written by `save_kth_map` back into the int8 map."""
    return kth_from_rgb(load_png(path))


# Diff images: where a submission's map and the correct map disagree, on a faded correct map.
DIFF_MISSING = (230, 0, 230)  # occupied in the correct map, not in the submission's
DIFF_EXTRA = (0, 170, 255)  # occupied in the submission's map, not in the correct one
DIFF_OTHER = (255, 140, 0)  # any other disagreement (free vs unknown, c-space, ...)


def kth_diff_rgb(mine: np.ndarray, right: np.ndarray, occupied: int = -2) -> np.ndarray:
    """An RGB image (+y up) of `right` faded to light tones, with the cells where `mine` differs
    drawn in DIFF_MISSING / DIFF_EXTRA / DIFF_OTHER."""
    mine, right = np.asarray(mine), np.asarray(right)
    rgb = (kth_rgb(right).astype(np.uint16) + 2 * 235) // 3  # flipped already
    flip = slice(None, None, -1)
    missing = ((right == occupied) & (mine != occupied))[flip]
    extra = ((mine == occupied) & (right != occupied))[flip]
    other = (mine != right)[flip] & ~missing & ~extra
    rgb = rgb.astype(np.uint8)
    rgb[other] = DIFF_OTHER
    rgb[missing] = DIFF_MISSING
    rgb[extra] = DIFF_EXTRA
    return rgb


def png_bytes(rgb: np.ndarray, scale: int = 1) -> bytes:
    """PNG file contents of an RGB image, each pixel drawn as a scale x scale block."""
    image = Image.fromarray(np.ascontiguousarray(rgb), mode="RGB")
    if scale > 1:
        image = image.resize((image.width * scale, image.height * scale), Image.NEAREST)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()
