"""Each test's role in a grade: gating (it counts for its checkpoint or the grade, with its
points) or advice (reported with its hint, worth no points), as the course grades.

The kit's `grader/roles.json` sets the roles the courses' checkoffs imply; an instructor's file
of the same form (`--roles FILE` of `grade`, `grade-all` and `gradescope`) is read after it and
changes any test's role and points. A file holds, per lab, a list of rules:

    {"berkeley": [{"tests": "missing/*", "role": "advice", "why": "..."}]}

`tests` is a shell-style pattern over the test ids (`grader.berkeley.grade` and
`grader.kth.grade` name them: `parameters/defaults`, `missing/x/num`,
`scan/ray_at_45_degrees`, `downsampling`, `bag/lab_room`; `occupied/stage_1`, `c_map/stage_1`,
`updates/stage_1`, `inflated/stage_1`).
Every rule that matches a test sets the keys it gives, in order: `role` ("gating" or
"advice"), `points` (what a gating test is worth on Gradescope) and, for a targeted scan,
`missed_voxels` (the role of a failed scan whose map only lacks voxels the expected map updated,
every voxel it did update being right, when every bag's map is within tolerance). `why` says
why, for the instructor reading the file. This module decides roles; it never grades.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, replace
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from occugrid.errors import OccugridError

GATING = "gating"
ADVICE = "advice"
ROLES_FILE = Path(__file__).with_name("roles.json")
LABS = ("kth", "berkeley")
_KEYS = {"tests", "role", "points", "missed_voxels", "why"}


class RolesError(OccugridError):
    """A roles file is unreadable or sets what no test has."""


@dataclass(frozen=True)
class Role:
    """What a test counts for: its role, its points when gating, the role of a targeted scan
    that only missed voxels (None: as `role`), and why."""

    role: str = GATING
    points: float = 1.0
    missed_voxels: str | None = None
    why: str = ""  # the last matching rule's

    @property
    def gating(self) -> bool:
        return self.role == GATING


class Roles:
    """The rules of every lab, the kit's first; `of` is a test's role."""

    def __init__(self, rules: Mapping[str, list[dict[str, Any]]], source: str = "roles") -> None:
        self.rules: dict[str, list[dict[str, Any]]] = {lab: [] for lab in LABS}
        self.add(rules, source)

    def add(self, rules: Mapping[str, list[dict[str, Any]]], source: str) -> None:
        """Append the rules of another file, after checking every one of them."""
        if not isinstance(rules, Mapping):
            msg = f"{source}: expected an object with a list of rules per lab ({', '.join(LABS)})"
            raise RolesError(msg)
        for lab, listed in rules.items():
            if lab not in LABS or not isinstance(listed, list):
                msg = f"{source}: {lab!r} is not a lab with a list of rules ({', '.join(LABS)})"
                raise RolesError(msg)
            for k, rule in enumerate(listed):
                _check_rule(rule, f"{source}: {lab} rule {k + 1}")
            self.rules[lab] += listed

    def of(self, lab: str, test_id: str) -> Role:
        role = Role()
        for rule in self.rules[lab]:
            if fnmatchcase(test_id, rule["tests"]):
                given = {k: rule[k] for k in ("role", "points", "missed_voxels") if k in rule}
                role = replace(role, **given, why=rule.get("why", ""))
        return role


def _check_rule(rule: Any, where: str) -> None:
    if not isinstance(rule, dict) or not isinstance(rule.get("tests"), str):
        msg = f"{where}: a rule is an object whose 'tests' is a pattern of test ids"
        raise RolesError(msg)
    unknown = sorted(set(rule) - _KEYS)
    if unknown:
        msg = f"{where}: unknown keys {unknown} (a rule has {sorted(_KEYS)})"
        raise RolesError(msg)
    for key in ("role", "missed_voxels"):
        if key in rule and rule[key] not in (GATING, ADVICE):
            msg = f"{where}: {key} is {rule[key]!r}, expected {GATING!r} or {ADVICE!r}"
            raise RolesError(msg)
    points = rule.get("points", 1.0)
    if isinstance(points, bool) or not isinstance(points, int | float) or not points >= 0:
        msg = f"{where}: points is {points!r}, expected a number of at least 0"
        raise RolesError(msg)


def _read(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        msg = f"{path}: cannot read the roles file ({exc.strerror})"
        raise RolesError(msg) from exc
    except ValueError as exc:
        msg = f"{path}: not JSON ({exc})"
        raise RolesError(msg) from exc


def load_roles(path: Path | None = None) -> Roles:
    """The kit's roles, then those of the instructor's file `path` on top."""
    roles = Roles(_read(ROLES_FILE), str(ROLES_FILE))
    if path is not None:
        roles.add(_read(path), str(path))
    return roles
