"""The TurtleBot3's LDS-02 (LDROBOT LD08) as ROBOTIS' `ld08_driver` reports it on ROS 2 Humble.

Unlike the LDS-01, the LD08 samples at a fixed 2.3 kHz while its motor spins at a rate that
wanders, and the driver bins each revolution's points into a LaserScan of its own geometry
(`lipkg.cpp` `ToLaserscan`): `angle_min`/`angle_max` are the first and last point's angles,
`angle_increment` is speed / 2300 degrees, the beam count `ceil((max - min) / increment)` (about
2300 / rate, 380-390 at 6 Hz); `range_min` 0, `range_max` 100; every beam starts as NaN and takes
the nearest point that falls into it, so beams that no point falls into (or whose point the
driver's noise filter removed) stay NaN. A point the sensor could not measure (nothing within
8 m, closer than 0.16 m) carries distance 0 and reads 0.0, which `range_min` 0 does not discard
(the facts file's contract; the current `transform.cpp` drops such points, leaving NaN).

The simulation follows the hardware and driver step by step: revolutions of one speed each
(degrees/s, an integer as the packet carries it); samples every 1/2300 s; 12 points a packet
whose angles the driver spreads evenly between the packet's start and end angle (hundredths of
a degree, the step truncated as its integer arithmetic does); the emitter's offset from the
rotation centre and its tilted beam, which the driver's `Transform` undoes (the angle shifts by up
to 6.8 degrees with the distance); the driver's float32 arithmetic and its pi of 3.14159. The
sweep is not modelled: every point is measured from the laser's pose at the scan's stamp. This
module knows geometry and numbers, not messages or time stamps.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from occugrid.sim import laser
from occugrid.sim.worlds import World

SAMPLE_HZ = 2300  # the LD08's fixed sampling rate
SPEED = 2160  # degrees/s the motor is regulated to (6 Hz)
SPEED_SPREAD = (2100, 2220)  # what it wanders within
POINTS_PER_PACKET = 12
DIST_MIN_MM, DIST_MAX_MM = 160, 8000  # the e-manual's detection distance
RANGE_MIN, RANGE_MAX = 0.0, 100.0  # what the driver writes into every scan
FRAME_ID = "base_scan"
DROPOUT = 0.01  # points lost to weak returns and the driver's near filter
# ld08_driver transform.cpp (LD_EIGHT): the emitter sits at (5.9, -20.14) mm from the rotation
# centre in the rotating frame and its beam leaves at atan(0.11923) to the rotating x axis.
_EMITTER_MM = (5.9, -20.14)
_SLOPE = 0.11923
_DRIVER_PI = 3.14159


@dataclass(frozen=True)
class Revolutions:
    """The motor's revolutions: each one's speed (degrees/s) and start (s since the recording's
    start; the first begins before it)."""

    speed: np.ndarray
    start: np.ndarray

    @property
    def end(self) -> np.ndarray:
        return self.start + 360.0 / self.speed


def revolutions(duration: float, spin: np.random.Generator, phase: float) -> Revolutions:
    """Revolutions covering [-1 revolution, duration + 1 revolution] s: the speed a slow random
    walk round SPEED within SPEED_SPREAD, one value a revolution; `phase` (0-1) of the first."""
    count = int(np.ceil((duration + 2.0) * max(SPEED_SPREAD) / 360.0)) + 2
    steps = spin.normal(0.0, 6.0, count)
    speed = np.empty(count)
    value = float(SPEED)
    for k in range(count):
        value = float(np.clip(value + steps[k] - 0.1 * (value - SPEED), *SPEED_SPREAD))
        speed[k] = round(value)
    periods = 360.0 / speed
    start = np.concatenate([[0.0], np.cumsum(periods[:-1])]) - (1.0 + phase) * periods[0]
    return Revolutions(speed, start)


@dataclass(frozen=True)
class Frame:
    """One revolution as the driver publishes it: the LaserScan's geometry, `speed` the one the
    driver knew last (degrees/s), `ready` the time (s) it has the whole revolution."""

    speed: float
    angle_min: float
    angle_max: float
    angle_increment: float
    time_increment: float
    scan_time: float
    range_min: float
    range_max: float
    frame_id: str
    ready: float


@dataclass(frozen=True)
class Points:
    """The point stream: per sample, its time (s), the driver's frame it falls into (counting the
    reported angle's wraps), the angle the driver believes (degrees, float32, the sensor's
    clockwise reading) and the true one (rad)."""

    time: np.ndarray
    frame: np.ndarray
    reported: np.ndarray
    true: np.ndarray


def point_stream(revs: Revolutions) -> Points:
    """Every sample from the first revolution's start to the last one's end, in packets."""
    first = int(np.ceil(revs.start[0] * SAMPLE_HZ))
    last = int(np.floor(revs.end[-1] * SAMPLE_HZ))
    count = (last - first) // POINTS_PER_PACKET * POINTS_PER_PACKET
    time = (first + np.arange(count)) / SAMPLE_HZ
    rev = np.searchsorted(revs.start, time, side="right") - 1
    unwrapped = 360.0 * rev + revs.speed[rev] * (time - revs.start[rev])
    # each packet: start and end angle in hundredths of a degree, the points spread between
    # them with an integer step (Parse: `diff / (POINT_PER_PACK - 1) / 100.0`)
    packets = unwrapped.reshape(-1, POINTS_PER_PACKET)
    start_c = np.rint(packets[:, 0] * 100).astype(np.int64) % 36000
    end_c = np.rint(packets[:, -1] * 100).astype(np.int64) % 36000
    step = np.float32(((end_c + 36000 - start_c) % 36000) // (POINTS_PER_PACKET - 1) / 100.0)
    start = (start_c / 100.0).astype(np.float32)
    angles = (
        start[:, None] + np.arange(POINTS_PER_PACKET, dtype=np.float32)[None, :] * step[:, None]
    )
    angles = np.where(angles >= 360.0, angles - np.float32(360.0), angles).astype(np.float32)
    # a frame runs from one wrap of the reported angle to the next (AssemblePacket)
    reported = angles.reshape(-1)
    wraps = np.concatenate([[0], np.cumsum(np.diff(reported) < -350.0)])
    return Points(time, wraps, reported, np.radians(unwrapped % 360.0))


def driver_frames(points: Points, revs: Revolutions) -> list[tuple[Frame, np.ndarray]]:
    """The frames the driver publishes (the first, partial one dropped), each with the indices of
    its points in the stream. A frame is ready when the packet holding the next frame's first
    point has arrived; the driver then knows that packet's speed."""
    frames = []
    last_of_packet = (np.arange(len(points.time)) // POINTS_PER_PACKET + 1) * POINTS_PER_PACKET - 1
    bounds = np.flatnonzero(np.diff(points.frame)) + 1
    for k in range(len(bounds) - 1):
        lo, hi = int(bounds[k]), int(bounds[k + 1])
        ready = float(points.time[last_of_packet[hi]])
        speed = float(revs.speed[np.searchsorted(revs.start, ready, side="right") - 1])
        frame = Frame(
            speed=speed,
            angle_min=0.0,
            angle_max=0.0,
            angle_increment=float(to_radian(speed / SAMPLE_HZ)),
            time_increment=0.0,
            scan_time=float(np.float32(360.0 / speed)),
            range_min=RANGE_MIN,
            range_max=RANGE_MAX,
            frame_id=FRAME_ID,
            ready=ready,
        )
        frames.append((frame, np.arange(lo, hi)))
    return frames


def to_radian(degrees: np.ndarray | float) -> np.ndarray:
    """ANGLE_TO_RADIAN of lipkg.hpp (`angle * 3141.59 / 180000`), stored as float32."""
    return np.float32(np.asarray(degrees, dtype=float) * (_DRIVER_PI * 1000.0) / 180000.0)


def measure(
    origin: np.ndarray,
    yaw: float,
    true_angles: np.ndarray,
    world: World,
    *,
    noise: np.random.Generator,
    dropouts: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sensor's raw readings of one revolution from the laser at `origin` (x, y) facing
    `yaw`: distance (integer mm, 0 for no return), confidence, and which points survive.

    `true_angles` are the clockwise readings (rad) of the rotating head; each beam leaves the
    emitter off the centre, tilted by atan(0.11923). Noise: Gaussian, 10 mm or 1 % of the
    distance, whichever is larger. Both generators are drawn once per point, whatever it hits.
    """
    head = yaw - true_angles  # the head's x axis in the world (it turns clockwise)
    ex, ey = (v / 1000.0 for v in _EMITTER_MM)
    c, s = np.cos(head), np.sin(head)
    emitters = np.stack([origin[0] + ex * c - ey * s, origin[1] + ex * s + ey * c], axis=1)
    beam = head + np.arctan(_SLOPE)
    length = laser.cast(emitters, beam[:, None], world)[:, 0]
    dist = length * 1000.0 / np.hypot(1.0, _SLOPE)
    sigma = np.maximum(10.0, 0.01 * np.where(np.isfinite(dist), dist, 0.0))
    noisy = np.rint(dist + noise.normal(0.0, 1.0, dist.shape) * sigma)
    measured = np.isfinite(dist) & (noisy >= DIST_MIN_MM) & (noisy <= DIST_MAX_MM)
    distance = np.where(measured, noisy, 0.0).astype(np.int64)
    confidence = np.where(measured, np.clip(230 - distance // 60, 100, 230), 0)
    kept = dropouts.random(dist.shape) >= DROPOUT
    return distance, confidence, kept


def to_laserscan(
    frame: Frame, reported: np.ndarray, distance: np.ndarray, confidence: np.ndarray
) -> tuple[Frame, np.ndarray, np.ndarray]:
    """The driver's `Transform` and `ToLaserscan` of one frame's surviving points: the frame with
    its angles filled in, and float32 ranges and intensities (NaN where no point fell)."""
    f32 = np.float32
    right_hand = f32(360.0) - reported.astype(np.float32)
    x = distance + 5.9
    y = distance * _SLOPE - 20.14
    shift = np.arctan(y / x) * 180.0 / _DRIVER_PI
    angle = np.where(distance > 0, right_hand + shift, right_hand)
    angle = np.where(angle > 360, angle - 360, np.where(angle < 0, angle + 360, angle))
    angle = angle.astype(np.float32)
    dist = np.where(distance > 0, np.hypot(x, y), 0.0).astype(np.uint16)
    order = np.argsort(angle, kind="stable")
    angle, dist, confidence = angle[order], dist[order], confidence[order]
    angle_min, angle_max = to_radian(angle[0]), to_radian(angle[-1])
    increment = f32(frame.angle_increment)
    beams = int(np.ceil(f32(angle_max - angle_min) / increment))
    ranges = np.full(beams, np.nan, dtype=np.float32)
    intensities = np.full(beams, np.nan, dtype=np.float32)
    index = (to_radian(angle) - angle_min) / increment
    for i, r, conf in zip(
        index.tolist(), (dist / f32(1000.0)).tolist(), confidence.tolist(), strict=True
    ):
        if 0.0 <= i < beams:
            j = int(i)
            if np.isnan(ranges[j]) or r < ranges[j]:
                ranges[j] = r
            intensities[j] = conf
    span = f32(angle_max - angle_min)
    done = dataclasses.replace(
        frame,
        angle_min=float(angle_min),
        angle_max=float(angle_max),
        time_increment=float(f32((360.0 / frame.speed) / float(span / increment))),
    )
    return done, ranges, intensities
