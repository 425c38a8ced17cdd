"""A person driving a TurtleBot with the teleop keys: stop, turn on the spot, go, and gentle arcs.

`TeleopDrive` is a list of velocity commands (v, w), each held from its tick to the next (ticks
about 0.1 s apart, with a keyboard loop's jitter); the robot follows them exactly, so its pose is
the exact integral of piecewise-constant unicycle motion (straight lines and circular arcs), and
can be sampled at any time. `explore_room` is the person: a collision-free tour round the room's
middle (planned with `planning`), driven as one would with the keys, watching the
robot: commands in whole key steps (0.01 m/s, 0.1 rad/s) that ramp, a turn released a little
early or late and then corrected, steering nudges on the straights, pauses at corners, and a
full turn on the spot back at the start. The drive depends only on the world and the random
generator: never on how long a recording will be.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from occugrid.errors import SimError
from occugrid.sim import planning, routes
from occugrid.sim.motion import States
from occugrid.sim.worlds import World

ROBOT_RADIUS = routes.ROBOT_RADIUS
KEEP_CLEAR = 0.25  # what the planned path keeps beyond the robot's radius (plus PLAN_SLACK)
MIN_CLEARANCE = 0.12  # what the driven path keeps beyond the robot's radius, checked
TICK = 0.1  # s between commands (turtlebot3_teleop_key publishes at about 10 Hz)
TICK_JITTER = (-0.002, 0.006)  # s added to each tick
LINEAR_STEP = 0.01  # m/s of one key press
ANGULAR_STEP = 0.1  # rad/s of one key press
LINEAR_RAMP = 2  # key steps per tick the command moves toward the wanted speed
ANGULAR_RAMP = 2
SPEEDS = (17, 22)  # cruising speed of a straight, in key steps (0.17-0.22 m/s)
TURN_RATES = (7, 10)  # turning on the spot, in key steps (0.7-1.0 rad/s)
FINE_TURN = 3  # the rate of a small correction
STEER_MAX = 3  # steering nudges on a straight
ARC_RATE_MAX = 8  # turning while driving round a corner
ARC_SPEED = 14  # the most one drives round a corner
ARC_CORNER = math.radians(90)  # corners gentler than this may be taken in an arc
ARC_CHANCE = 0.8
LOOKAHEAD = (0.3, 0.5)  # m before a corner where an arc begins
TURN_FIRST = 1.3  # rad: a heading so far off that one stops and turns on the spot
GO_TOLERANCE = 0.09  # rad: a heading good enough to drive off and correct on the way
PAUSES = (0.2, 1.0)  # s standing still at a corner
IDLE = (1.0, 3.0)  # s at the start before the first key press
GOALS = (2, 3)  # the person's own goals, besides the start and the sights
RING = (1.2, 2.0)  # m from the room's middle: where those goals are
_GRID_RES = 0.05
_ATTEMPTS = 8


class TeleopDrive:
    """The robot following velocity commands: v[i], w[i] held from ticks[i] to ticks[i + 1],
    starting at rest at the origin facing +x, and standing still after the last tick."""

    def __init__(self, ticks: np.ndarray, v: np.ndarray, w: np.ndarray) -> None:
        self.ticks = np.asarray(ticks, dtype=float)
        self.v = np.asarray(v, dtype=float)
        self.w = np.asarray(w, dtype=float)
        if len(self.ticks) != len(self.v) + 1 or len(self.v) != len(self.w):
            msg = "a drive needs one more tick than commands"
            raise SimError(msg)
        dt = np.diff(self.ticks)
        turn = self.w * dt
        chord = self.v * dt * np.sinc(turn / (2 * np.pi))
        # Poses at the ticks: each command's arc starts where the previous one ended.
        self._yaw = np.concatenate([[0.0], np.cumsum(turn)])
        heading = self._yaw[:-1] + turn / 2
        self._x = np.concatenate([[0.0], np.cumsum(chord * np.cos(heading))])
        self._y = np.concatenate([[0.0], np.cumsum(chord * np.sin(heading))])
        self._v = np.concatenate([self.v, [0.0]])
        self._w = np.concatenate([self.w, [0.0]])

    @property
    def duration(self) -> float:
        """Seconds until the last command ends and the robot stands still."""
        return float(self.ticks[-1])

    def sample(self, times: np.ndarray) -> States:
        """The true states at `times` (seconds since the start, >= 0)."""
        t = np.asarray(times, dtype=float)
        i = np.clip(np.searchsorted(self.ticks, t, side="right") - 1, 0, len(self.v))
        tau = np.maximum(t - self.ticks[i], 0.0)
        dx, dy, turn = _arc(self._v[i], self._w[i], tau)
        c, s = np.cos(self._yaw[i]), np.sin(self._yaw[i])
        return States(
            t=t,
            x=self._x[i] + c * dx - s * dy,
            y=self._y[i] + s * dx + c * dy,
            yaw=np.angle(np.exp(1j * (self._yaw[i] + turn))),
            v=self._v[i],
            w=self._w[i],
        )


def _arc(
    v: np.ndarray | float, w: np.ndarray | float, dt: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where constant (v, w) for dt takes the robot, in its own frame (forward, left, turn):
    along the chord of the arc, of length v dt sinc(w dt / 2), at half the turn."""
    turn = np.asarray(w) * dt
    chord = np.asarray(v) * dt * np.sinc(turn / (2 * np.pi))
    return chord * np.cos(turn / 2), chord * np.sin(turn / 2), turn


@dataclass(frozen=True)
class Tour:
    """The corners of the path the person drives (the start excluded, back at the start last),
    and per corner the choices made before setting off: arc or stop, where an arc begins, how
    long to pause there, the cruising speed of the straight leading to it, the rate of the turn
    toward it and how early the key is let go in that turn (rad; the last for the final spin)."""

    corners: np.ndarray
    arc: np.ndarray
    lookahead: np.ndarray
    pause: np.ndarray
    speed: np.ndarray
    turn_rate: np.ndarray
    release: np.ndarray
    idle: float  # s the person waits before the first key press


def explore_room(
    world: World, rng: np.random.Generator, sights: Sequence[tuple[float, float]] = ()
) -> TeleopDrive:
    """A person driving the robot from the origin round the room (by way of the `sights`, and
    goals of their own) and back, then turning once on the spot; the drive keeps MIN_CLEARANCE
    beyond the robot's radius everywhere."""
    tour = plan_tour(world, rng, sights)
    jitter = rng.uniform(*TICK_JITTER, 4000)
    arcs = tour.arc.copy()
    for _attempt in range(_ATTEMPTS):
        drive, corner_at = _drive(tour, arcs, jitter)
        t = np.arange(0.0, drive.duration, 0.05)
        states = drive.sample(t)
        clearance = world.distance(states.xy) - ROBOT_RADIUS
        bad = np.flatnonzero(clearance < MIN_CLEARANCE)
        if len(bad) == 0:
            return drive
        tick = np.searchsorted(drive.ticks, t[bad[0]], side="right") - 1
        j = corner_at[min(tick, len(corner_at) - 1)]
        near = [k for k in (j - 1, j) if 0 <= k < len(arcs) and arcs[k]]
        if not near:
            break
        arcs[near] = False  # the arc cut the corner too close: stop and turn there instead
    msg = f"{world.name}: the person's drive comes too close to an obstacle"
    raise SimError(msg)


def plan_tour(
    world: World, rng: np.random.Generator, sights: Sequence[tuple[float, float]] = ()
) -> Tour:
    """A loop round the room's middle through the sights and goals of the person's own, joined
    by the start at the origin where that is the shortest detour, driven along collision-free
    polylines; with the person's choices at each corner."""
    grid = planning.Grid.over(world.interior, _GRID_RES)
    centers = grid.centers()

    def room(p: np.ndarray) -> np.ndarray:
        return world.distance(p) - (ROBOT_RADIUS + KEEP_CLEAR)

    cell_room = room(centers)
    start = int(np.argmin(np.hypot(*centers.T)))
    labels = planning.components((cell_room >= planning.PLAN_SLACK).reshape(grid.shape)).ravel()
    if cell_room[start] < planning.PLAN_SLACK or labels[start] != 1:
        msg = f"{world.name}: the robot's start at the origin has no room to drive"
        raise SimError(msg)
    roomy = np.flatnonzero((labels == 1) & (cell_room >= 0.25))
    xmin, ymin, xmax, ymax = world.interior
    middle = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2])
    count = int(rng.integers(GOALS[0], GOALS[1] + 1))
    offsets = np.asarray(sights, dtype=float).reshape(-1, 2) - middle
    goals = _ring_goals(centers[roomy] - middle, roomy, offsets, count, rng)
    if rng.random() < 0.5:
        goals = goals[::-1]
    # The start joins the loop between the two goals where that costs the least detour.
    costs = planning.path_costs(grid, cell_room, [start]) * grid.res
    legs = [
        costs[0, a] + costs[0, b] - np.hypot(*(centers[a] - centers[b]))
        for a, b in zip(goals, np.roll(goals, -1), strict=True)
    ]
    cut = int(np.argmin(legs)) + 1
    stops = [start, *goals[cut:], *goals[:cut], start]
    corners = np.concatenate(
        [
            planning.shortcut(centers[planning.grid_path(grid, cell_room, a, b)], room)[1:]
            for a, b in itertools.pairwise(stops)
        ]
    )
    n = len(corners)
    previous = np.vstack([[0.0, 0.0], corners[:-1]])
    following = np.vstack([corners[1:], corners[-1:]])
    heading_in = np.arctan2(*(corners - previous).T[::-1])
    heading_out = np.arctan2(*(following - corners).T[::-1])
    bend = np.abs(np.angle(np.exp(1j * (heading_out - heading_in))))
    leg = np.hypot(*(following - corners).T)
    arc = (bend < ARC_CORNER) & (rng.random(n) < ARC_CHANCE) & (leg > 0.8)
    arc[-1] = False
    return Tour(
        corners=corners,
        arc=arc,
        lookahead=rng.uniform(*LOOKAHEAD, n),
        pause=np.where(rng.random(n) < 0.3, 0.0, rng.uniform(*PAUSES, n)),
        speed=rng.integers(SPEEDS[0], SPEEDS[1] + 1, n),
        turn_rate=rng.integers(TURN_RATES[0], TURN_RATES[1] + 1, n + 1),
        release=rng.uniform(-0.06, 0.1, n + 1),
        idle=float(rng.uniform(*IDLE)),
    )


def _ring_goals(
    offsets: np.ndarray, cells: np.ndarray, sights: np.ndarray, count: int, rng: np.random.Generator
) -> list[int]:
    """Goals round the room's middle, in turning order: the cells nearest to the `sights` and
    `count` more, spaced evenly round the turn from the first sight (or from a random angle) with
    some randomness, RING from the middle; `offsets` are the `cells`' from the middle."""

    def nearest(point: np.ndarray) -> int:
        return int(cells[np.argmin(np.hypot(*(offsets - point).T))])

    sight_angles = np.arctan2(sights[:, 1], sights[:, 0])
    first = float(sight_angles[0]) if len(sights) else rng.uniform(0.0, 2 * np.pi)
    step = 2 * np.pi / (count + len(sights))
    wanted = [(float(a), nearest(p)) for a, p in zip(sight_angles, sights, strict=True)]
    for k in range(len(sights), count + len(sights)):
        angle = first + (k + rng.uniform(-0.25, 0.25)) * step
        radius = rng.uniform(*RING)
        wanted.append((angle, nearest(radius * np.array([np.cos(angle), np.sin(angle)]))))
    wanted.sort(key=lambda goal: (goal[0] - first) % (2 * np.pi))
    return [cell for _, cell in wanted]


def _stopping(speed: int, ramp: int, step: float) -> float:
    """How far a command of `speed` key steps goes while it ramps down to 0 (plus one tick of
    reaction): the distance (or angle) to let go of the key at."""
    rest = np.arange(speed, 0, -ramp)
    return float(rest.sum() * step * TICK)


def _ramp(current: int, wanted: int, ramp: int) -> int:
    return current + max(-ramp, min(ramp, wanted - current))


def _drive(tour: Tour, arcs: np.ndarray, jitter: np.ndarray) -> tuple[TeleopDrive, list[int]]:
    """The commands the person gives, tick by tick, watching the robot; also the corner being
    driven to at each tick."""
    corners = tour.corners
    last = len(corners) - 1
    x = y = yaw = 0.0
    v = w = 0  # the commands, in key steps
    j = 0
    mode, resume = "pause", tour.idle
    spun = 0.0
    t = 0.0
    ticks, vs, ws, corner_at = [0.0], [], [], []
    while mode != "done":
        dx, dy = corners[j, 0] - x, corners[j, 1] - y
        dist = math.hypot(dx, dy)
        err = _wrap(math.atan2(dy, dx) - yaw)
        want_v, want_w = 0, 0
        if mode == "pause":
            if t >= resume and v == 0 and w == 0:
                mode = "turn"
        elif mode == "turn":
            rate = int(tour.turn_rate[j])
            brake = _stopping(abs(w), ANGULAR_RAMP, ANGULAR_STEP)
            if w == 0 and v == 0 and abs(err) <= GO_TOLERANCE:
                mode = "drive"
            elif w * err > 0 and abs(err) <= brake + tour.release[j]:
                want_w = 0
            elif abs(err) > GO_TOLERANCE:
                want_w = int(math.copysign(rate if abs(err) > 0.35 else FINE_TURN, err))
        elif mode == "drive":
            if arcs[j] and j < last and dist < tour.lookahead[j]:
                j += 1
                continue
            brake = _stopping(v, LINEAR_RAMP, LINEAR_STEP)
            arrived = dist <= brake + 0.01 or (dist < 0.1 and abs(err) > math.pi / 2)
            if arrived and not arcs[j]:
                if v == 0 and w == 0:
                    if j == last:
                        mode = "spin"
                    else:
                        mode, resume = "pause", t + float(tour.pause[j])
                        j += 1
            elif abs(err) > TURN_FIRST and dist > 0.1:
                if v == 0 and w == 0:
                    mode = "turn"
            else:
                want_v = int(tour.speed[j])
                if dist > 0.1 and abs(err) > 0.03:
                    limit = ARC_RATE_MAX if abs(err) > 0.2 else STEER_MAX
                    want_w = int(np.clip(round(2.0 * err / ANGULAR_STEP), -limit, limit))
                if abs(err) > 0.2:
                    want_v = min(want_v, ARC_SPEED)
        elif mode == "spin":
            rate = int(tour.turn_rate[-1])
            if spun + _stopping(abs(w), ANGULAR_RAMP, ANGULAR_STEP) < 2 * math.pi:
                want_w = rate
            elif w == 0:
                mode = "done"
        v = _ramp(v, want_v, LINEAR_RAMP)
        w = _ramp(w, want_w, ANGULAR_RAMP)
        if mode == "done":
            break
        dt = TICK + float(jitter[len(vs) % len(jitter)])
        cv, cw = v * LINEAR_STEP, w * ANGULAR_STEP
        forward, left, turn = (float(a) for a in _arc(cv, cw, dt))
        x += forward * math.cos(yaw) - left * math.sin(yaw)
        y += forward * math.sin(yaw) + left * math.cos(yaw)
        yaw += turn
        if mode == "spin":
            spun += turn
        t += dt
        ticks.append(t)
        vs.append(cv)
        ws.append(cw)
        corner_at.append(j)
        if len(vs) > 20_000:
            msg = "the person's drive does not come to an end"
            raise SimError(msg)
    return TeleopDrive(np.array(ticks), np.array(vs), np.array(ws)), corner_at


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
