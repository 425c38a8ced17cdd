"""Images of maps (Pillow, +y up): the DD2410 palette and diff images; the Berkeley log-odds map,
its cube-list marker as RViz shows it, and a GIF of the map building.

Rendering never decides anything: it only turns arrays into pictures people would rather look at.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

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


# -- Berkeley lab: log-odds maps, the node's cube-list marker, the map building over time --------

UNKNOWN_GRAY = 128
RVIZ_BACKGROUND = (48, 48, 48)  # RViz's default background colour
RVIZ_GRID = (160, 160, 164)  # RViz's default grid colour, drawn at half opacity
ROBOT_COLOUR = (230, 40, 40)
SCAN_COLOUR = (0, 200, 255)
MAP_PIXELS = 400  # a map is drawn about this wide at least (whole pixels per voxel)


def log_odds_probability(log_odds: np.ndarray) -> np.ndarray:
    """P(occupied) of log-odds values: 1 / (1 + exp(-l))."""
    with np.errstate(over="ignore"):  # exp(-l) = inf for l << 0 gives p = 0, as it should
        return 1.0 / (1.0 + np.exp(-np.asarray(log_odds, dtype=np.float64)))


def berkeley_map_rgb(log_odds: np.ndarray, pixels_per_cell: int = 1) -> np.ndarray:
    """The RGB image of a log-odds map indexed [ii, jj] (x, y): x to the right, y up, grey levels
    from white (free, p = 0) through mid grey (unknown) to black (occupied, p = 1)."""
    grid = np.asarray(log_odds, dtype=np.float64)
    if grid.ndim != 2:
        msg = f"a map must be 2-D (x_num, y_num), got shape {grid.shape}"
        raise ValueError(msg)
    gray = np.round(255.0 * (1.0 - log_odds_probability(grid))).astype(np.uint8)
    image = gray.T[::-1]  # rows are y, top row is the largest y
    if pixels_per_cell > 1:
        image = np.repeat(np.repeat(image, pixels_per_cell, axis=0), pixels_per_cell, axis=1)
    return np.repeat(image[:, :, None], 3, axis=2)


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def _ticks(low: float, high: float, count: int = 5) -> list[float]:
    """Round tick values inside [low, high], about `count` of them."""
    span = high - low
    if span <= 0:
        return [low]
    raw = span / count
    step = min(
        (m * 10.0**e for e in range(-3, 5) for m in (1, 2, 5) if m * 10.0**e >= raw),
        default=raw,
    )
    first = np.ceil(low / step - 1e-9) * step
    return [round(v, 6) for v in np.arange(first, high + step * 1e-6, step)]


def _pixels_per_cell(shape: tuple[int, int]) -> int:
    return max(1, -(-MAP_PIXELS // max(shape)))


def berkeley_map_figure(
    log_odds: np.ndarray, bounds: tuple[float, float, float, float], title: str = ""
) -> np.ndarray:
    """The map (see `berkeley_map_rgb`) with metre ticks along x and y, a title and a colour
    bar of P(occupied): the picture `occugrid run berkeley` writes as map.png."""
    grid = np.asarray(log_odds, dtype=np.float64)
    scale = _pixels_per_cell(grid.shape)
    body = Image.fromarray(berkeley_map_rgb(grid, scale), mode="RGB")
    left, top, right, bottom = 56, 34, 24, 96
    canvas = Image.new("RGB", (left + body.width + right, top + body.height + bottom), "white")
    canvas.paste(body, (left, top))
    draw = ImageDraw.Draw(canvas)
    small, label = _font(12), _font(14)
    draw.rectangle((left - 1, top - 1, left + body.width, top + body.height), outline="black")
    x_min, x_max, y_min, y_max = bounds
    for x in _ticks(x_min, x_max):
        px = left + (x - x_min) / (x_max - x_min) * body.width
        y0 = top + body.height
        draw.line((px, y0, px, y0 + 5), fill="black")
        draw.text((px, y0 + 7), f"{x:g}", fill="black", font=small, anchor="mt")
    for y in _ticks(y_min, y_max):
        py = top + (y_max - y) / (y_max - y_min) * body.height
        draw.line((left - 6, py, left - 1, py), fill="black")
        draw.text((left - 8, py), f"{y:g}", fill="black", font=small, anchor="rm")
    draw.text((left + body.width / 2, top + body.height + 22), "x [m]", "black", label, "mt")
    draw.text((8, top + body.height / 2), "y\n[m]", fill="black", font=label, anchor="lm")
    if title:
        draw.text((left, 10), title, fill="black", font=label)
    # the colour bar: P(occupied) from 0 (free) to 1 (occupied)
    bar_top, bar_height = top + body.height + 48, 14
    width = body.width
    shades = np.round(255.0 * (1.0 - np.linspace(0.0, 1.0, width))).astype(np.uint8)
    bar = np.repeat(np.repeat(shades[None, :, None], bar_height, axis=0), 3, axis=2)
    canvas.paste(Image.fromarray(bar, mode="RGB"), (left, bar_top))
    draw.rectangle((left - 1, bar_top - 1, left + width, bar_top + bar_height), outline="black")
    for p, name in ((0.0, "0 free"), (0.5, "0.5 unknown"), (1.0, "1 occupied")):
        px = left + p * (width - 1)
        anchor = {0.0: "lt", 0.5: "mt", 1.0: "rt"}[p]
        draw.line((px, bar_top + bar_height, px, bar_top + bar_height + 4), fill="black")
        draw.text((px, bar_top + bar_height + 6), name, fill="black", font=small, anchor=anchor)
    draw.text((left - 8, bar_top + bar_height / 2), "P", "black", label, "rm")
    return np.asarray(canvas)


def save_berkeley_map(
    log_odds: np.ndarray,
    path: str | Path,
    bounds: tuple[float, float, float, float],
    title: str = "",
) -> Path:
    """Write `berkeley_map_figure` as PNG."""
    return save_png(berkeley_map_figure(log_odds, bounds, title), path)


def cube_list_rgb(
    points: np.ndarray, colors: np.ndarray, scale: tuple[float, float], title: str = ""
) -> np.ndarray:
    """A CUBE_LIST marker seen from above as RViz draws it: each cube a `scale` rectangle at its
    point (x right, y up) in its RGBA colour, blended over RViz's background and 1 m grid."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    colors = np.clip(np.asarray(colors, dtype=np.float64).reshape(-1, 4), 0.0, 1.0)
    sx, sy = (abs(float(s)) for s in scale)
    if points.size:
        half = np.array([sx / 2, sy / 2])
        lo = points[:, :2].min(axis=0) - half
        hi = points[:, :2].max(axis=0) + half
    else:
        lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    margin = 0.04 * max(hi - lo) + 1e-9
    lo, hi = lo - margin, hi + margin
    ppm = 600.0 / max(hi - lo)  # pixels per metre
    width, height = (int(np.ceil(v * ppm)) for v in (hi - lo))
    image = np.empty((height, width, 3), dtype=np.float64)
    image[:] = RVIZ_BACKGROUND
    grid = 0.5 * np.array(RVIZ_GRID) + 0.5 * np.array(RVIZ_BACKGROUND)
    for x in np.arange(np.ceil(lo[0]), hi[0]):
        image[:, int((x - lo[0]) * ppm)] = grid
    for y in np.arange(np.ceil(lo[1]), hi[1]):
        image[int((hi[1] - y) * ppm) - 1] = grid
    cols0 = np.floor((points[:, 0] - sx / 2 - lo[0]) * ppm).astype(int)
    cols1 = np.maximum(np.floor((points[:, 0] + sx / 2 - lo[0]) * ppm).astype(int), cols0 + 1)
    rows0 = np.floor((hi[1] - points[:, 1] - sy / 2) * ppm).astype(int)
    rows1 = np.maximum(np.floor((hi[1] - points[:, 1] + sy / 2) * ppm).astype(int), rows0 + 1)
    for c0, c1, r0, r1, rgba in zip(cols0, cols1, rows0, rows1, colors, strict=True):
        patch = image[max(r0, 0) : r1, max(c0, 0) : c1]
        patch *= 1.0 - rgba[3]
        patch += rgba[3] * 255.0 * rgba[:3]
    out = Image.fromarray(np.round(image).astype(np.uint8), mode="RGB")
    if title:
        framed = Image.new("RGB", (out.width, out.height + 24), RVIZ_BACKGROUND)
        framed.paste(out, (0, 24))
        ImageDraw.Draw(framed).text((6, 5), title, fill="white", font=_font(13))
        out = framed
    return np.asarray(out)


@dataclass
class AnimationFrame:
    """One picture of the map building: the map after a scan, the bag time, the sensor's pose
    (x, y, yaw) in the fixed frame or None, and the scan's points there (N, 2)."""

    log_odds: np.ndarray
    seconds: float
    pose: tuple[float, float, float] | None
    scan: np.ndarray


def save_berkeley_animation(
    frames: list[AnimationFrame],
    path: str | Path,
    bounds: tuple[float, float, float, float],
    frame_seconds: float = 0.2,
) -> Path:
    """Write a GIF of the frames: each map in grey levels, the scan's points and the robot
    (a disc with a heading line) drawn on it, the time in a corner."""
    if not frames:
        msg = "an animation needs at least one frame"
        raise ValueError(msg)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    x_min, x_max, y_min, y_max = bounds
    scale = _pixels_per_cell(frames[0].log_odds.shape)
    font = _font(12)
    pictures = []
    for frame in frames:
        image = Image.fromarray(berkeley_map_rgb(frame.log_odds, scale), mode="RGB")
        draw = ImageDraw.Draw(image)
        ppm_x = image.width / (x_max - x_min)
        ppm_y = image.height / (y_max - y_min)

        def pixel(x: float, y: float, ppm_x: float = ppm_x, ppm_y: float = ppm_y) -> tuple:
            return ((x - x_min) * ppm_x, (y_max - y) * ppm_y)

        for x, y in np.asarray(frame.scan).reshape(-1, 2).tolist():
            px, py = pixel(x, y)
            draw.rectangle((px - 1, py - 1, px + 1, py + 1), fill=SCAN_COLOUR)
        if frame.pose is not None:
            x, y, yaw = frame.pose
            px, py = pixel(x, y)
            radius = max(3.0, 0.105 * ppm_x)  # the TurtleBot3 Burger's footprint
            draw.ellipse((px - radius, py - radius, px + radius, py + radius), fill=ROBOT_COLOUR)
            reach = 2.5 * radius
            hx, hy = px + reach * np.cos(yaw), py - reach * np.sin(yaw)
            draw.line((px, py, hx, hy), fill=ROBOT_COLOUR, width=2)
        draw.text((4, 4), f"t = {frame.seconds:.1f} s", fill=ROBOT_COLOUR, font=font)
        pictures.append(image.convert("P", palette=Image.Palette.ADAPTIVE, colors=64))
    pictures[0].save(
        path,
        save_all=True,
        append_images=pictures[1:],
        duration=max(20, round(frame_seconds * 1000)),
        loop=0,
    )
    return path


def scatter_figure(points: np.ndarray, path: np.ndarray, title: str = "") -> np.ndarray:
    """Scan endpoints (N, 2) as dark dots and the sensor's path (M, 2) as a blue line (start
    green, end red), x right and y up, equal scale, metre ticks: `occugrid info --preview`."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    both = np.concatenate([points, path]) if points.size or path.size else np.zeros((1, 2))
    lo, hi = both.min(axis=0), both.max(axis=0)
    margin = 0.03 * float(max(hi - lo)) + 0.5
    lo, hi = lo - margin, hi + margin
    ppm = MAP_PIXELS * 2 / float(max(hi - lo))  # pixels per metre
    width, height = (int(np.ceil(v * ppm)) for v in (hi - lo))
    left, top, right, bottom = 56, 34, 24, 48
    canvas = Image.new("RGB", (left + width + right, top + height + bottom), "white")
    draw = ImageDraw.Draw(canvas)

    def pixel(xy: np.ndarray) -> np.ndarray:
        return np.stack([left + (xy[:, 0] - lo[0]) * ppm, top + (hi[1] - xy[:, 1]) * ppm], 1)

    body = np.full((height, width, 3), 255, dtype=np.uint8)
    cols, rows = pixel(points).astype(int).T if points.size else (np.zeros(0, int),) * 2
    ok = (cols >= left) & (cols < left + width) & (rows >= top) & (rows < top + height)
    body[rows[ok] - top, cols[ok] - left] = (40, 40, 40)
    canvas.paste(Image.fromarray(body, mode="RGB"), (left, top))
    if len(path) > 1:
        draw.line([tuple(p) for p in pixel(path)], fill=(30, 90, 220), width=2)
    for xy, colour in ((path[:1], (0, 160, 0)), (path[-1:], (220, 0, 0))):
        if xy.size:
            px, py = pixel(xy)[0]
            draw.ellipse((px - 4, py - 4, px + 4, py + 4), fill=colour)
    draw.rectangle((left - 1, top - 1, left + width, top + height), outline="black")
    small, label = _font(12), _font(14)
    for x in _ticks(float(lo[0]), float(hi[0])):
        px = left + (x - lo[0]) * ppm
        draw.line((px, top + height, px, top + height + 5), fill="black")
        draw.text((px, top + height + 7), f"{x + 0.0:g}", fill="black", font=small, anchor="mt")
    for y in _ticks(float(lo[1]), float(hi[1])):
        py = top + (hi[1] - y) * ppm
        draw.line((left - 6, py, left - 1, py), fill="black")
        draw.text((left - 8, py), f"{y + 0.0:g}", fill="black", font=small, anchor="rm")
    draw.text((left + width / 2, top + height + 24), "x [m]", "black", label, "mt")
    if title:
        draw.text((left, 10), title, fill="black", font=label)
    return np.asarray(canvas)
