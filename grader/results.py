"""Gradescope's results.json for a graded submission (the schema Gradescope's autograders write).

Top level: `score`, `output`, `tests[]` (each `name`, `score`, `max_score`, `status`, `output`,
`visibility`), `stdout_visibility`, and `extra_data` with the verdict. Tests of hidden bags are
visible only once the instructor publishes the grades.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from grader.berkeley.grade import BagResult, BerkeleyGrade, Result, ScenarioResult
from grader.kth.compare import UPDATE_RULES
from grader.kth.grade import CRITERIA, BagGrade, KthGrade, rule_contrast
from grader.roles import ADVICE, GATING, Role, Roles
from occugrid.numpy_compat import describe


def _test(
    name: str, passed: bool, output: str, hidden: bool, *, test_id: str, role: Role
) -> dict[str, Any]:
    """One test of the results: a gating test is worth its points, an advice test none (its
    max_score is 0, so Gradescope counts only the gating tests); extra_data names its id and
    role."""
    worth = float(role.points) if role.gating else 0.0
    return {
        "name": name,
        "score": worth if passed else 0.0,
        "max_score": worth,
        "status": "passed" if passed else "failed",
        "output": output,
        "visibility": "after_published" if hidden else "visible",
        "extra_data": {"id": test_id, "role": role.role},
    }


def viewer_advice(run: str, lab: str = "kth") -> str:
    """What a failed test says of its replay viewer (Gradescope's pages run no scripts, so the
    student makes the page on their own machine)."""
    return (
        f"To watch your map grow beside the correct one scan by scan, run `occugrid check {lab}` "
        f"on your solution and open check/viewers/{run}.html in a browser."
    )


def kth_tests(bag: BagGrade, roles: Roles) -> list[dict[str, Any]]:
    """The four tests of one bag: occupied cells (E), and the map, updates, inflation (C)."""
    names = (
        f"{bag.bag}: occupied cells (E)",
        f"{bag.bag}: map with free space (C)",
        f"{bag.bag}: map updates (C)",
        f"{bag.bag}: inflated map (C)",
    )
    ids = [f"{criterion}/{bag.bag}" for criterion in CRITERIA]
    if bag.comparison is None:
        output = f"The run gave nothing to compare: {bag.problem}"
        if bag.partial is not None and not bag.hidden:  # it failed after some scans
            output += "\n" + viewer_advice(bag.bag)
        return [
            _test(name, False, output, bag.hidden, test_id=i, role=roles.of("kth", i))
            for name, i in zip(names, ids, strict=True)
        ]
    c = bag.comparison
    hint = "\n".join(bag.hints)
    tests = []
    for name, test_id, key in zip(names, ids, CRITERIA, strict=True):
        criterion = getattr(c, key)
        output = criterion.detail
        if criterion.first_scan is not None and not criterion.passed:
            output += f"\nFirst differs after scan {criterion.first_scan} of the bag's replay."
        if criterion is c.updates:
            output += f"\nChecked by the {c.update_rule} rule: {UPDATE_RULES[c.update_rule]}."
            output += "".join(f"\n{note}" for note in filter(None, [rule_contrast(c)]))
        if hint and not criterion.passed:
            output += "\n" + hint
        if not criterion.passed and not bag.hidden:
            output += "\n" + viewer_advice(bag.bag)
        role = roles.of("kth", test_id)
        tests.append(_test(name, criterion.passed, output, bag.hidden, test_id=test_id, role=role))
    return tests


def summary(grade: KthGrade) -> str:
    """A few lines for a terminal or the top of Gradescope's page."""
    lines = [f"DD2410 Mapping: grade {grade.grade} (tolerance {grade.tolerance} pixels)"]
    for bag in grade.bags:
        if bag.hidden:
            state = "hidden bag"
        elif bag.comparison is None:
            state = f"no result: {bag.problem.splitlines()[0] if bag.problem else ''}"
        else:
            state = "C" if bag.c_passed else "E" if bag.e_passed else "F"
        lines.append(f"  {bag.bag}: {state}")
    if grade.numpy_names:
        lines.append(describe(grade.numpy_names))
    if grade.isolation_note:
        lines.append(f"Sandbox: {grade.isolation_note}")
    return "\n".join(lines)


def kth_results(grade: KthGrade) -> dict[str, Any]:
    tests = [t for bag in grade.bags for t in kth_tests(bag, grade.roles)]
    return {
        "score": sum(t["score"] for t in tests),
        "output": summary(grade),
        "stdout_visibility": "hidden",
        "visibility": "visible",
        "tests": tests,
        "extra_data": {
            "lab": "kth",
            "grade": grade.grade,
            "tolerance": grade.tolerance,
            "update_check": grade.update_rule,
            "numpy_1x_names": grade.numpy_names,
            "isolation": grade.isolation,
            # time the submission spent in its own update_map and inflate_map, all bags
            "callback_seconds": round(
                sum(float(b.mine.stats.get("callback_seconds", 0.0)) for b in grade.bags if b.mine),
                3,
            ),
            "bags": {
                b.bag: ("C" if b.c_passed else "E" if b.e_passed else "F") for b in grade.bags
            },
            # for the class report: what each bag's hints said, and where its maps first part
            "hints": list(dict.fromkeys(h for b in grade.bags for h in b.hints)),
            "first_wrong_scan": {b.bag: first_wrong_scan(b) for b in grade.bags},
        },
    }


def first_wrong_scan(bag: BagGrade) -> int | None:
    """The earliest scan after which a failed criterion of the bag differs (None: none did)."""
    if bag.comparison is None:
        return None
    c = bag.comparison
    scans = [
        k.first_scan
        for k in (c.occupied, c.c_map, c.updates, c.inflated)
        if not k.passed and k.first_scan is not None
    ]
    return min(scans, default=None)


def berkeley_tests(grade: BerkeleyGrade) -> list[dict[str, Any]]:
    """One test per check: parameters, each missing parameter, each targeted scan, the
    downsampling, each bag; a failed targeted scan or visible bag whose run can be replayed says
    how to see its viewer."""
    replayable = {
        r.test for r in grade.replays if r.mine is not None and r.mine.scan_changes is not None
    }
    return [
        _test(
            r.name,
            r.passed,
            r.detail + _berkeley_viewer_advice(r, replayable),
            r.hidden,
            test_id=r.test_id,
            role=Role(r.role, r.points),
        )
        for r in grade.results
    ]


def _berkeley_viewer_advice(result: Result, replayable: set[str]) -> str:
    """A failed targeted scan's or visible bag's line on its replay viewer, when its run left a
    map to replay ("" for the rest)."""
    if result.passed or result.hidden or result.name not in replayable:
        return ""
    if isinstance(result, ScenarioResult):
        return "\n" + viewer_advice(result.scenario.name, "berkeley")
    if isinstance(result, BagResult):
        return "\n" + viewer_advice(result.bag, "berkeley")
    return ""


def berkeley_summary(grade: BerkeleyGrade) -> str:
    """A few lines for a terminal or the top of Gradescope's page."""
    checkpoints = grade.checkpoints
    lines = [
        f"Berkeley lab 6 (occupancy grid{', ROS 2 form' if grade.ros == 2 else ''}): "
        + ", ".join(
            f"checkpoint {k} {'passed' if v else 'not passed'}" for k, v in checkpoints.items()
        )
    ]
    for checkpoint in ("1", "2"):
        failed = [r for r in grade.results if r.checkpoint == checkpoint and not r.passed]
        # a hidden bag's verdict waits for the grades to be published, as its test does
        lines.extend(f"  failed: {r.name}" for r in failed if not r.hidden and r.role == GATING)
        lines.extend(
            f"  advice (not counted): {r.name}" for r in failed if not r.hidden and r.role == ADVICE
        )
    hidden = sum(r.hidden for r in grade.results)
    if hidden:
        lines.append(f"  {hidden} test(s) on hidden bags: shown when grades are published")
    lines.extend(f"  note: {note}" for note in grade.notes)
    lines.extend(f"  hint: {hint}" for hint in grade.hints)
    if grade.isolation_note:
        lines.append(f"Sandbox: {grade.isolation_note}")
    return "\n".join(lines)


def berkeley_results(grade: BerkeleyGrade) -> dict[str, Any]:
    tests = berkeley_tests(grade)
    return {
        "score": sum(t["score"] for t in tests),
        "output": berkeley_summary(grade),
        "stdout_visibility": "hidden",
        "visibility": "visible",
        "tests": tests,
        "extra_data": {
            "lab": "berkeley",
            "ros": grade.ros,
            "checkpoints": grade.checkpoints,
            "tolerance": grade.tolerance,
            "sign_tolerance": grade.sign_tolerance,
            "isolation": grade.isolation,
            "bags": {b.bag: "pass" if b.passed else "fail" for b in grade.of(BagResult)},
            "callback_seconds": round(grade.callback_seconds, 3),
            "hints": list(grade.hints),
            "notes": list(grade.notes),  # how it ran: its own launch file, aliased names
        },
    }


def read_json_object(path: Path) -> dict[str, Any] | None:
    """A JSON object file's contents, or None when there is none, it is not whole (being
    written, or left half-written) or it holds no object."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_json_atomically(data: Any, path: Path) -> Path:
    """Write JSON so that no reader ever sees half a file (temp file, fsync, rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as handle:
            json.dump(data, handle, indent=2)
            handle.write("\n")
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; results are for the course to read
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
