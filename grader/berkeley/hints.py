"""The Berkeley grader's known mistakes: the hint of each, the package that runs it, and when a
submission's maps show it.

Each mistake is a subclass of the reference in `grader/berkeley/mistakes.py`, run like a
solution on the targeted scans and the bags (in the sandbox when grading; by `occugrid maps
berkeley` for the maps the self-check ships under `correct_maps/berkeley/mistakes/`). A test
shows a mistake when the submission's map is much closer to the mistake's map than to the
expected one (`explains`); a mistake is named when it explains at least half of the tests on
which its maps differ from the expected ones, and at least one. The maps decide, not the
client library: a ROS 2 form of the lab compares its maps with the same mistakes' maps.

This module never imports `grader.berkeley.mistakes` (which imports the reference); it only
copies it.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

MISTAKES_FILE = Path(__file__).with_name("mistakes.py")
PACKAGE_MODULE = "berkeley_mistakes.py"  # its name in a mistake's package
REFERENCE_MODULE = "reference_occupancy_grid_2d"
# a test is explained when the submission is this many times closer to the mistake's map
CLOSER = 4
EXACT = 1e-9

HINT_LOG_ODDS = (
    "The update values and thresholds are probabilities in the launch file: store them as "
    "log-odds with self.ProbabilityToLogOdds(...) (the ROS 2 starter: self.probability_to_logodds)."
)
HINT_ONCE_PER_RAY = (
    "Voxels got several updates from one ray: every step of your walk that lands in a voxel "
    "already updated by this ray must be skipped (keep a set of the voxels the ray updated)."
)
HINT_TRANSLATION = (
    "Your rays turn with the robot but start at the origin: add the sensor's position "
    "(pose.transform.translation.x, .y) to each point of the ray."
)

# class of grader/berkeley/mistakes.py -> the hint its maps give
MISTAKES = {
    "SinCosSwapped": (
        "Your maps match a node that swaps sine and cosine: the point at distance d along the "
        "ray is (x + d * cos(angle), y + d * sin(angle)), the cosine for x."
    ),
    "PositionNotAdded": HINT_TRANSLATION,
    "FreeUpdateSubtracted": (
        "Your free voxels drift back towards occupied: your maps match a node that subtracts "
        "the free update from a voxel that is already negative. free_update is negative "
        "itself: always add it, max(free_threshold, l + free_update)."
    ),
    "ProbabilitiesNotLogOdds": HINT_LOG_ODDS,
    "ThresholdsWrongSide": (
        "Your maps match a node that applies the thresholds on the wrong side, "
        "max(occupied_threshold, ...) and min(free_threshold, ...), so a voxel jumps past a "
        "threshold at its first update and keeps growing: an update stops at its threshold, "
        "min(occupied_threshold, l + occupied_update) and max(free_threshold, l + free_update)."
    ),
    "UpdatedEveryStep": HINT_ONCE_PER_RAY,
    "QuaternionXyzw": (
        "Your maps match a node whose robot always faces -x (yaw pi): the quaternion went to "
        "quat2euler in x, y, z, w order. transforms3d's quat2euler takes w first, "
        "quat2euler([q.w, q.x, q.y, q.z]) (ROS 1's euler_from_quaternion takes x, y, z, w)."
    ),
}


RAY_UPDATES = "ray_updates.py"


def mistake_package(reference_module: Path, mistake: str, into: Path) -> Path:
    """A package folder (`into/mapping`) whose node is the mistake's class: `src/` holds the
    reference's module as `reference_occupancy_grid_2d.py` (and the ray_updates.py it imports),
    berkeley_mistakes.py and an occupancy_grid_2d.py that names the class. The same inputs give
    the same bytes, so the runs' cache finds the runs of an earlier grading."""
    if mistake not in MISTAKES:
        msg = f"unknown mistake {mistake!r}"
        raise ValueError(msg)
    src = into / "mapping" / "src"
    src.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(reference_module, src / f"{REFERENCE_MODULE}.py")
    core = reference_module.with_name(RAY_UPDATES)  # the vectorized core the reference imports
    if core.is_file():
        shutil.copyfile(core, src / RAY_UPDATES)
    shutil.copyfile(MISTAKES_FILE, src / PACKAGE_MODULE)
    (src / "occupancy_grid_2d.py").write_text(
        f"from berkeley_mistakes import {mistake} as OccupancyGrid2d  # noqa: F401\n"
    )
    return into / "mapping"


def differing(a: np.ndarray, b: np.ndarray, step: float) -> int:
    """Voxels where two maps differ materially: by more than one update step, in sign
    (occupied / unknown / free), or NaN in `a`."""
    with np.errstate(invalid="ignore"):
        far = np.isnan(a) | (np.abs(a - b) > step + EXACT)
        sign = np.sign(np.round(np.nan_to_num(a, nan=np.inf), 9)) != np.sign(np.round(b, 9))
    return int((far | sign).sum())


def explains(mine: np.ndarray, right: np.ndarray, variant: np.ndarray, step: float) -> bool:
    """The mistake's map is much closer to the submission's than the expected map is."""
    if not (mine.shape == right.shape == variant.shape):
        return False
    to_right = differing(mine, right, step)
    return to_right > 0 and differing(mine, variant, step) * CLOSER <= to_right


def bears_on(right: np.ndarray, variant: np.ndarray, step: float) -> bool:
    """The mistake shows on this test at all: its map differs from the expected one."""
    return right.shape == variant.shape and differing(variant, right, step) > 0
