"""Where the kit's shipped files live: template, reference, bags and correct maps.

They sit beside the packages in a checkout (or an unpacked student bundle); `OCCUGRID_ROOT`
points elsewhere when the kit is installed without them.
"""

from __future__ import annotations

import os
from pathlib import Path

from occugrid.errors import OccugridError

LABS = ("kth", "berkeley")


def kit_root() -> Path:
    """The folder holding `bags/`, `correct_maps/`, `student_template/` (and, for instructors,
    `reference_solution/`)."""
    env = os.environ.get("OCCUGRID_ROOT")
    return Path(env) if env else Path(__file__).resolve().parents[1]


def _existing(path: Path, what: str) -> Path:
    if not path.exists():
        msg = (
            f"{what} not found at {path}; run from a checkout of the kit or set OCCUGRID_ROOT "
            "to the folder that holds it"
        )
        raise OccugridError(msg)
    return path


def template_solution(lab: str) -> Path:
    """The student template's solution file of a lab (`berkeley_ros2`: the lab's ROS 2 package)."""
    rel = {
        "kth": "kth/mapping.py",
        "berkeley": "berkeley/mapping",
        "berkeley_ros2": "berkeley_ros2/mapping",
    }[lab]
    return _existing(kit_root() / "student_template" / rel, f"the {lab} student template")


def reference_solution(lab: str) -> Path:
    """The hidden reference solution of a lab (instructors' checkouts only)."""
    rel = {"kth": "kth/mapping.py", "berkeley": "berkeley/mapping"}[lab]
    return _existing(kit_root() / "reference_solution" / rel, f"the {lab} reference solution")


def bags_dir(lab: str) -> Path:
    """The kit's public bags of a lab."""
    return _existing(kit_root() / "bags" / lab, f"the {lab} bags")


def correct_maps_dir(lab: str) -> Path:
    """The committed correct maps of a lab (made from the reference by `occugrid maps`)."""
    return kit_root() / "correct_maps" / lab
