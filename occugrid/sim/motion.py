"""Robots driving loops in time: unicycle motion along a smooth closed curve, sampled at any times.

A robot starts at rest at the loop's first point, heading along it, and drives lap after lap.
Its speed is the most the limits allow: top speed, turn rate, lateral and forward acceleration;
braking before bends is planned ahead, and where the curve turns sharply the robot slows to turn
almost on the spot. The heading follows the curve's tangent and the reported twist (v, w) is the
pose's actual rate of change, as for a differential-drive robot. Sampling is a pure function of
time: a longer recording starts with exactly the motion of a shorter one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CREEP = 0.03  # m/s: the speed a robot approaches a sharp turn with


@dataclass(frozen=True)
class SpeedLimits:
    """Limits of a drive: m/s, rad/s, m/s^2."""

    speed: float = 0.2
    turn_rate: float = 1.2
    accel: float = 0.4
    lateral_accel: float = 0.4


@dataclass(frozen=True)
class States:
    """Robot states at a series of times: pose (x, y, yaw) and body velocities (v, w)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    w: np.ndarray

    @property
    def xy(self) -> np.ndarray:
        return np.stack([self.x, self.y], axis=1)


class LoopDrive:
    """A robot driving the closed curve `loop` (points about 1 cm apart) lap after lap."""

    def __init__(self, loop: np.ndarray, limits: SpeedLimits) -> None:
        self.loop = np.asarray(loop, dtype=float)
        self._closed = np.vstack([self.loop, self.loop[:1]])
        seg = np.hypot(*np.diff(self._closed, axis=0).T)
        tangent = np.roll(self.loop, -1, axis=0) - np.roll(self.loop, 1, axis=0)
        heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
        turn = np.angle(np.exp(1j * (np.roll(heading, -1) - heading)))
        self._heading = np.concatenate([heading, [heading[0] + turn.sum()]])
        # Speeds are interpolated between points: a point's cap must hold for its neighbours too.
        bend = np.maximum(np.abs(turn / seg), 1e-9)
        bend = np.maximum.reduce([bend, np.roll(bend, 1), np.roll(bend, -1)])
        reach = np.minimum(limits.turn_rate / bend, np.sqrt(limits.lateral_accel / bend))
        # At a sharp turn the segment time rule makes the robot turn on the spot; creeping up to
        # it slower than CREEP would only waste time.
        reach = np.maximum(reach, CREEP)
        steady = _accel_limited(np.minimum(limits.speed, reach), seg, limits.accel)
        ramp = np.sqrt(2 * limits.accel * np.concatenate([[0.0], np.cumsum(seg)[:-1]]))
        self._first = _Lap(seg, turn, np.minimum(steady, ramp), steady[0], limits.turn_rate)
        self._steady = _Lap(seg, turn, steady, steady[0], limits.turn_rate)
        self.length = float(seg.sum())

    @property
    def lap_time(self) -> float:
        """Seconds per lap once the robot is up to speed."""
        return float(self._steady.times[-1])

    def sample(self, times: np.ndarray) -> States:
        """The states at `times` (seconds since the start, >= 0)."""
        t = np.asarray(times, dtype=float)
        first_end = self._first.times[-1]
        first_lap = t < first_end
        tau = np.where(first_lap, t, (t - first_end) % self.lap_time)
        i1, f1 = self._first.locate(tau)
        i2, f2 = self._steady.locate(tau)
        i, f = np.where(first_lap, i1, i2), np.where(first_lap, f1, f2)
        xy = self._closed[i] + f[:, None] * (self._closed[i + 1] - self._closed[i])
        yaw = self._heading[i] + f * (self._heading[i + 1] - self._heading[i])
        return States(
            t=t,
            x=xy[:, 0],
            y=xy[:, 1],
            yaw=np.angle(np.exp(1j * yaw)),
            v=np.where(first_lap, self._first.v[i1], self._steady.v[i2]),
            w=np.where(first_lap, self._first.w[i1], self._steady.w[i2]),
        )


class _Lap:
    """One lap's timing: a segment takes as long as its speeds need, or as its turn needs at
    `turn_rate` when that is longer (the robot then all but turns on the spot)."""

    def __init__(
        self, seg: np.ndarray, turn: np.ndarray, speed: np.ndarray, end: float, turn_rate: float
    ) -> None:
        ends = np.concatenate([speed, [end]])
        self.dt = np.maximum(2 * seg / (ends[:-1] + ends[1:]), np.abs(turn) / turn_rate)
        self.times = np.concatenate([[0.0], np.cumsum(self.dt)])
        self.v = seg / self.dt
        self.w = turn / self.dt

    def locate(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment index and fraction of it done at each time within the lap."""
        i = np.clip(np.searchsorted(self.times, tau, side="right") - 1, 0, len(self.dt) - 1)
        return i, np.clip((tau - self.times[i]) / self.dt[i], 0.0, 1.0)


def _accel_limited(cap: np.ndarray, seg: np.ndarray, accel: float) -> np.ndarray:
    """The fastest cyclic speed profile under `cap` with |d(v^2)/ds| <= 2 * accel."""
    v2 = cap**2
    n = len(v2)
    for _ in range(2):
        for i in range(2 * n):
            k, j = i % n, (i - 1) % n
            v2[k] = min(v2[k], v2[j] + 2 * accel * seg[j])
        for i in range(2 * n, 0, -1):
            k, j = i % n, (i + 1) % n
            v2[k] = min(v2[k], v2[j] + 2 * accel * seg[k])
    return np.sqrt(v2)
