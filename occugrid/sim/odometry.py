"""Wheel odometry that drifts: the pose a robot integrates from its own, slightly wrong, velocities.

Between two odometry samples the robot truly moves by a world-frame step d and turns by dtheta.
Its odometry sees the turn as dtheta (1 + angular_scale) plus curvature_bias per metre driven
(unequal wheels) plus random-walk noise, and the step as d (1 + linear_scale) plus noise along
it, turned by the heading error accumulated halfway through the step:

    err[k]  = err[k-1] + angular_scale dtheta + curvature_bias |d| + noise
    odom[k] = odom[k-1] + R((err[k-1] + err[k]) / 2) d (1 + linear_scale + noise)

The errors are summed as errors, never by re-integrating the pose, so a model with every
coefficient 0 gives exactly the true pose, bit for bit. Noise is drawn once per step, in order:
a longer recording starts with the odometry of a shorter one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from occugrid.errors import SimError
from occugrid.sim.motion import States


@dataclass(frozen=True)
class DriftModel:
    """How wrong the odometry is: relative scale errors of distance and turn, a turn per metre
    from unequal wheels (rad/m), and random-walk noise: metres per sqrt(metre) driven and
    radians per sqrt(radian) turned."""

    linear_scale: float = 0.0
    angular_scale: float = 0.0
    curvature_bias: float = 0.0
    linear_noise: float = 0.0
    angular_noise: float = 0.0

    def scaled(self, factor: float) -> DriftModel:
        """Every error multiplied by `factor` (0: perfect odometry)."""
        if not np.isfinite(factor) or factor < 0:
            msg = f"drift factor {factor!r} must be a finite number >= 0"
            raise SimError(msg)
        return DriftModel(*(factor * getattr(self, f.name) for f in dataclasses.fields(self)))


# The kit's default: distances read 2 % long, turns 1.6 % short, the robot seems to veer left by
# a degree every 3 m (unequal wheels), and a little noise. Over a two-minute tour of the lab room
# that leaves the odometry 3-6 degrees and 10-30 cm off at worst.
DEFAULT_DRIFT = DriftModel(
    linear_scale=0.02,
    angular_scale=-0.01,
    curvature_bias=0.004,
    linear_noise=0.005,
    angular_noise=0.006,
)


def wheel_odometry(truth: States, model: DriftModel, rng: np.random.Generator) -> States:
    """The odometry's estimate at truth.t, starting at the true first pose; its twist is what
    the wheels read (v (1 + linear_scale), w (1 + angular_scale) + curvature_bias v)."""
    step = np.diff(truth.xy, axis=0)
    dist = np.hypot(step[:, 0], step[:, 1])
    turn = np.angle(np.exp(1j * np.diff(truth.yaw)))
    draws = rng.standard_normal((len(step), 2))  # one row per step: prefixes stay the same
    heading_noise = draws[:, 0] * model.angular_noise * np.sqrt(np.abs(turn))
    distance_noise = draws[:, 1] * model.linear_noise * np.sqrt(dist)
    err_theta = np.concatenate(
        [
            [0.0],
            np.cumsum(model.angular_scale * turn + model.curvature_bias * dist + heading_noise),
        ]
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        stretch = np.where(dist > 0, model.linear_scale + distance_noise / dist, 0.0)
    # A step is taken at the heading error halfway through it, as odometry integrates.
    half = (err_theta[:-1] + err_theta[1:]) / 2
    c, s = np.cos(half), np.sin(half)
    seen_x = (c * step[:, 0] - s * step[:, 1]) * (1 + stretch)
    seen_y = (s * step[:, 0] + c * step[:, 1]) * (1 + stretch)
    err_x = np.concatenate([[0.0], np.cumsum(seen_x - step[:, 0])])
    err_y = np.concatenate([[0.0], np.cumsum(seen_y - step[:, 1])])
    yaw = truth.yaw + err_theta
    return States(
        t=truth.t,
        x=truth.x + err_x,
        y=truth.y + err_y,
        yaw=np.where(np.abs(yaw) > np.pi, np.angle(np.exp(1j * yaw)), yaw),
        v=truth.v * (1 + model.linear_scale),
        w=truth.w * (1 + model.angular_scale) + model.curvature_bias * truth.v,
    )
