"""The simulated laser: exact vectorized ray casting, and a sensor model turning distances into
the ranges a LaserScan carries (noise, clamping, no-returns, dropouts).

`GAZEBO_LDS` is the laser of the DD2410 course's Gazebo bags, `LDS_01` the real TurtleBot3 lidar
of the Berkeley lab's bags. Ray casting knows only geometry; the sensor model only numbers:
neither knows about messages or time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occugrid.sim.worlds import World

_CHUNK = 64  # origins cast at once; bounds the temporaries to a few tens of MB


@dataclass(frozen=True)
class LaserModel:
    """What a laser measures and how it reports it; angles and ranges are float32 values, as
    the LaserScan message stores them."""

    beams: int
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    rate_hz: float
    noise_sigma: float
    dropout: float  # chance that a return is dropped (reported as `dropped`)
    no_return: float  # the range reported when nothing is hit within range_max
    time_increment: float
    scan_time: float
    frame_id: str = "base_scan"
    offset: tuple[float, float, float] = (-0.032, 0.0, 0.172)  # in base_link (TurtleBot3 Burger)
    dropped: float | None = None  # what a dropped return reads; None: exactly range_max
    # True: a noisy return outside [range_min, range_max] is clamped into it (Gazebo);
    # False: it reads no_return, as a real lidar reports what it cannot measure.
    clamp: bool = True
    resolution: float = 0.0  # ranges are rounded to multiples of this (0: not rounded)

    def angles(self) -> np.ndarray:
        """Beam angles in the laser frame, `angle_min + i * angle_increment` (float64)."""
        return self.angle_min + np.arange(self.beams) * self.angle_increment


def _f32(value: float) -> float:
    return float(np.float32(value))


# Gazebo's simulated TurtleBot3 LDS in the course's bags: 90 beams over a full turn with the
# first and last beam both at 0 rad, and an instantaneous scan (Gazebo casts all beams at once).
GAZEBO_LDS = LaserModel(
    beams=90,
    angle_min=0.0,
    angle_max=_f32(2 * np.pi),
    angle_increment=_f32(2 * np.pi / 89),
    range_min=_f32(0.12),
    range_max=_f32(3.5),
    rate_hz=10.0,
    noise_sigma=0.01,
    dropout=0.002,
    no_return=float("inf"),
    time_increment=0.0,
    scan_time=_f32(0.1),
)


# The TurtleBot3's LDS-01 as its ROS1 driver (hls_lfcd_lds_driver) reports it: 360 beams, one per
# degree, angle_max one increment short of a full turn, ranges in whole millimetres, 0.0 for
# every beam it could not measure (nothing within 3.5 m, too close, or a lost return). The sweep
# is not modelled: every beam is measured at the header stamp (time_increment 0 says so).
LDS_01 = LaserModel(
    beams=360,
    angle_min=0.0,
    angle_max=_f32(2 * np.pi - _f32(2 * np.pi / 360)),
    angle_increment=_f32(2 * np.pi / 360),
    range_min=_f32(0.12),
    range_max=_f32(3.5),
    rate_hz=5.0,
    noise_sigma=0.01,
    dropout=0.01,
    no_return=0.0,
    time_increment=0.0,
    scan_time=_f32(0.2),
    dropped=0.0,
    clamp=False,
    resolution=0.001,
)


def cast(
    origin: np.ndarray,
    angles: np.ndarray,
    world: World,
    extra_circles: np.ndarray | None = None,
) -> np.ndarray:
    """Distance along each ray to the first wall face or circle it hits (inf when none).

    `origin` is (2,) with `angles` (B,), or (S, 2) with angles (S, B) or (B,); `extra_circles`
    are moving obstacles, (K, 3) for every origin or (S, K, 3) one set per origin.
    """
    origin = np.asarray(origin, dtype=float)
    single = origin.ndim == 1
    origins = origin.reshape(-1, 2)
    s = len(origins)
    rays = np.broadcast_to(np.asarray(angles, dtype=float), (s, np.shape(angles)[-1]))
    extra = np.zeros((s, 0, 3)) if extra_circles is None else np.asarray(extra_circles, dtype=float)
    if extra.ndim == 2:
        extra = np.broadcast_to(extra, (s, *extra.shape))
    circles = np.concatenate(
        [np.broadcast_to(world.circles, (s, *world.circles.shape)), extra], axis=1
    )
    out = np.empty(rays.shape)
    for lo in range(0, s, _CHUNK):
        hi = lo + _CHUNK
        out[lo:hi] = np.minimum(
            _hit_segments(origins[lo:hi], rays[lo:hi], world.segments),
            _hit_circles(origins[lo:hi], rays[lo:hi], circles[lo:hi]),
        )
    return out[0] if single else out


def _hit_segments(origins: np.ndarray, angles: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Solves origin + t * d = a + u * e for every ray and segment; hits have t > 0, 0 <= u <= 1."""
    if len(segments) == 0:
        return np.full(angles.shape, np.inf)
    dx, dy = np.cos(angles)[..., None], np.sin(angles)[..., None]  # (S, B, 1)
    a = segments[:, 0]
    ex, ey = (segments[:, 1] - a).T  # (N,)
    qx = a[None, :, 0] - origins[:, None, 0]  # (S, N)
    qy = a[None, :, 1] - origins[:, None, 1]
    denom = dx * ey - dy * ex  # (S, B, N)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((qx * ey - qy * ex)[:, None, :]) / denom
        u = (qx[:, None, :] * dy - qy[:, None, :] * dx) / denom
    hit = (denom != 0) & (t > 0) & (u >= 0) & (u <= 1)
    return np.where(hit, t, np.inf).min(axis=2)


def _hit_circles(origins: np.ndarray, angles: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """First positive root of |origin + t * d - c| = r for every ray and circle."""
    if circles.shape[1] == 0:
        return np.full(angles.shape, np.inf)
    dx, dy = np.cos(angles)[..., None], np.sin(angles)[..., None]  # (S, B, 1)
    fx = (origins[:, None, 0] - circles[..., 0])[:, None, :]  # (S, 1, C)
    fy = (origins[:, None, 1] - circles[..., 1])[:, None, :]
    b = dx * fx + dy * fy
    c = fx * fx + fy * fy - (circles[..., 2] ** 2)[:, None, :]
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    near, far = -b - root, -b + root
    t = np.where(near > 0, near, far)
    return np.where((disc >= 0) & (t > 0), t, np.inf).min(axis=2)


def measure(
    distances: np.ndarray,
    model: LaserModel,
    noise: np.random.Generator,
    dropouts: np.random.Generator,
) -> np.ndarray:
    """float32 ranges for true `distances` (any shape): Gaussian noise on every return, rounded
    to the model's resolution; with `clamp` a noisy return is clamped to [range_min, range_max]
    (one pushed past range_max reads exactly range_max, as in Gazebo), without it a return
    outside those limits reads `no_return`; a few returns are dropped (read `dropped`, or
    range_max), and `no_return` is reported beyond range_max.

    Both generators are drawn once per beam, in order, whatever the distances: the first
    scans of a longer recording equal those of a shorter one.
    """
    distances = np.asarray(distances, dtype=float)
    noisy = distances + noise.normal(0.0, model.noise_sigma, distances.shape)
    if model.resolution:
        noisy = np.round(noisy / model.resolution) * model.resolution
    dropped = dropouts.random(distances.shape) < model.dropout
    hit = distances <= model.range_max
    if model.clamp:
        ranges = np.where(hit, np.clip(noisy, model.range_min, model.range_max), model.no_return)
    else:
        measured = hit & (noisy >= model.range_min) & (noisy <= model.range_max)
        ranges = np.where(measured, noisy, model.no_return)
    lost = model.range_max if model.dropped is None else model.dropped
    ranges = np.where(hit & dropped, lost, ranges)
    return ranges.astype(np.float32)
