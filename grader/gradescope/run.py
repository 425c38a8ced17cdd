"""Grading one submission in Gradescope's container, as `run_autograder` asks: the autograder's
config, the reference's runs made when the zip was built, the sandboxed submission, results.json.

Whatever goes wrong, results.json is written (score 0 and the reason): Gradescope shows a student
nothing useful without it. It never imports or runs the submission outside the sandbox.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
import traceback
from pathlib import Path
from typing import Any

from grader.roles import Roles
from grader.sandbox import Limits
from occugrid.errors import OccugridError

CONFIG = "autograder.json"
# where the zip keeps its copy of the kit (with the Berkeley lab's package, which grading runs)
KIT = "kit"
# extra_data's verdict when there is no grade
FAILED_VERDICTS: dict[str, dict[str, Any]] = {
    "kth": {"grade": "F"},
    "berkeley": {"checkpoints": {"1": False, "2": False}},
    "berkeley_ros2": {"checkpoints": {"1": False, "2": False}},
}


def read_config(source: Path) -> dict[str, Any]:
    """The autograder's settings, as `build` wrote them into the zip."""
    return json.loads((source / CONFIG).read_text(encoding="utf-8"))


def _roles(config: dict[str, Any]) -> Roles:
    """The tests' roles the zip was built with (the kit's and the instructor's rules)."""
    return Roles(config["roles"], CONFIG)


def _limits(config: dict[str, Any]) -> Limits:
    return dataclasses.replace(Limits(), **config["limits"])


def _bags(config: dict[str, Any], source: Path) -> tuple[list[Path], frozenset[str]]:
    """The bags to grade on and the names of the hidden ones (a file's stem, a folder's name)."""
    from grader.berkeley.grade import bag_name  # noqa: PLC0415  # after the config loads

    bags = [source / bag["path"] for bag in config["bags"]]
    hidden = frozenset(bag_name(source / b["path"]) for b in config["bags"] if b["hidden"])
    return bags, hidden


def grade_kth_submission(config: dict[str, Any], source: Path, submission: Path) -> dict[str, Any]:
    """Gradescope's results of a DD2410 submission graded as `config` says."""
    from grader.kth.grade import ReferenceRuns, grade_kth  # noqa: PLC0415  # after the config loads
    from grader.results import kth_results  # noqa: PLC0415
    from occugrid.assignments.kth import KthSetup  # noqa: PLC0415

    limits = _limits(config)
    bags, hidden = _bags(config, source)
    setup = KthSetup.from_json(config["setup"])  # the map and topics the zip was built with
    references = ReferenceRuns(
        source / config["reference"], source / config["cache"], limits, setup
    )
    grade = grade_kth(
        submission,
        bags,
        references,
        tolerance=config["tolerance"],
        hidden=hidden,
        limits=limits,
        roles=_roles(config),
        update_rule=config["update_check"],
    )
    return kth_results(grade)


def grade_berkeley_submission(
    config: dict[str, Any], source: Path, submission: Path
) -> dict[str, Any]:
    """Gradescope's results of a Berkeley lab 6 submission graded as `config` says: those of
    `occugrid grade berkeley`, against the reference's runs the zip's cache holds."""
    from grader.berkeley.grade import BerkeleyInputs, BerkeleyReference, grade_berkeley  # noqa: PLC0415
    from grader.results import berkeley_results  # noqa: PLC0415

    limits = _limits(config)
    bags, hidden = _bags(config, source)
    ros = 2 if config["lab"] == "berkeley_ros2" else 1  # a zip is built for one form
    other = config.get("other_reference")
    launch = config.get("launch")  # the course's launch file the zip carries, if any
    references = BerkeleyReference(
        source / config["reference"],
        source / config["cache"],
        limits,
        ros=ros,
        mistakes_of=source / other if other else None,
    )
    grade = grade_berkeley(
        submission,
        bags,
        references,
        BerkeleyInputs(ros=ros, launch=source / launch if launch else None),
        tolerance=config["tolerance"],
        sign_tolerance=config["sign_tolerance"],
        hidden=hidden,
        limits=limits,
        roles=_roles(config),
    )
    return berkeley_results(grade)


# lab -> how its submissions are graded from the zip's config
GRADERS = {
    "kth": grade_kth_submission,
    "berkeley": grade_berkeley_submission,
    "berkeley_ros2": grade_berkeley_submission,
}


def grade_submission(source: Path, submission: Path) -> dict[str, Any]:
    """Gradescope's results of `submission` graded as `source/autograder.json` says."""
    config = read_config(source)
    if config.get("lab") not in GRADERS:
        msg = f"this autograder is for {config.get('lab')!r}, which this kit cannot grade"
        raise OccugridError(msg)
    return GRADERS[config["lab"]](config, source, submission)


def failed_results(message: str, lab: str | None = "kth") -> dict[str, Any]:
    """Results with score 0 that say why there is no grade."""
    verdict = FAILED_VERDICTS.get(lab or "", FAILED_VERDICTS["kth"])
    return {
        "score": 0.0,
        "output": message,
        "stdout_visibility": "hidden",
        "tests": [],
        "extra_data": {"lab": lab, **verdict, "bags": {}, "error": message[:2000]},
    }


def _configured_lab(source: Path) -> str | None:
    """The lab the config names (None when it cannot be read)."""
    try:
        return read_config(source).get("lab")
    except (OSError, ValueError):
        return None


def main(argv: list[str] | None = None) -> int:
    from grader.results import write_json_atomically  # noqa: PLC0415

    parser = argparse.ArgumentParser(prog="python -m grader.gradescope")
    parser.add_argument("--source", type=Path, required=True, help="/autograder/source")
    parser.add_argument("--submission", type=Path, required=True, help="/autograder/submission")
    parser.add_argument("--results", type=Path, required=True, help="/autograder/results")
    args = parser.parse_args(argv)
    # the kit's shipped files are the zip's copy: the installed kit has only its packages
    os.environ["OCCUGRID_ROOT"] = str(args.source / KIT)
    start = time.monotonic()
    status = 0
    try:
        results = grade_submission(args.source, args.submission)
    except OccugridError as exc:  # the submission's own problem: it is told what to do
        results = failed_results(
            f"Could not grade this submission: {exc}", _configured_lab(args.source)
        )
    except Exception:  # the autograder's: the course staff need the traceback
        results = failed_results(
            "The autograder failed on this submission; tell your instructor.\n"
            + traceback.format_exc()[-4000:],
            _configured_lab(args.source),
        )
        status = 1
    results["execution_time"] = round(time.monotonic() - start)
    path = write_json_atomically(results, args.results / "results.json")
    print(results["output"])
    print(f"wrote {path}")
    return status
