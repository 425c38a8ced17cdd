"""Grading one submission in Gradescope's container, as `run_autograder` asks: the autograder's
config, the reference's runs made when the zip was built, the sandboxed submission, results.json.

Whatever goes wrong, results.json is written (score 0 and the reason): Gradescope shows a student
nothing useful without it. It never imports or runs the submission outside the sandbox.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import traceback
from pathlib import Path
from typing import Any

from grader.sandbox import Limits
from occugrid.errors import OccugridError

CONFIG = "autograder.json"


def read_config(source: Path) -> dict[str, Any]:
    """The autograder's settings, as `build` wrote them into the zip."""
    return json.loads((source / CONFIG).read_text(encoding="utf-8"))


def grade_kth_submission(config: dict[str, Any], source: Path, submission: Path) -> dict[str, Any]:
    """Gradescope's results of a DD2410 submission graded as `config` says."""
    from grader.kth import ReferenceRuns, grade_kth  # noqa: PLC0415  # after the config loads
    from grader.results import kth_results  # noqa: PLC0415

    limits = dataclasses.replace(Limits(), **config["limits"])
    bags = [source / bag["path"] for bag in config["bags"]]
    hidden = frozenset(Path(b["path"]).stem for b in config["bags"] if b["hidden"])
    references = ReferenceRuns(source / config["reference"], source / config["cache"], limits)
    grade = grade_kth(
        submission, bags, references, tolerance=config["tolerance"], hidden=hidden, limits=limits
    )
    return kth_results(grade)


# lab -> how its submissions are graded from the zip's config
GRADERS = {"kth": grade_kth_submission}


def grade_submission(source: Path, submission: Path) -> dict[str, Any]:
    """Gradescope's results of `submission` graded as `source/autograder.json` says."""
    config = read_config(source)
    if config.get("lab") not in GRADERS:
        msg = f"this autograder is for {config.get('lab')!r}, which this kit cannot grade"
        raise OccugridError(msg)
    return GRADERS[config["lab"]](config, source, submission)


def failed_results(message: str, lab: str = "kth") -> dict[str, Any]:
    """Results with score 0 that say why there is no grade."""
    return {
        "score": 0.0,
        "output": message,
        "stdout_visibility": "hidden",
        "tests": [],
        "extra_data": {"lab": lab, "grade": "F", "bags": {}, "error": message[:2000]},
    }


def main(argv: list[str] | None = None) -> int:
    from grader.results import write_json_atomically  # noqa: PLC0415

    parser = argparse.ArgumentParser(prog="python -m grader.gradescope")
    parser.add_argument("--source", type=Path, required=True, help="/autograder/source")
    parser.add_argument("--submission", type=Path, required=True, help="/autograder/submission")
    parser.add_argument("--results", type=Path, required=True, help="/autograder/results")
    args = parser.parse_args(argv)
    start = time.monotonic()
    status = 0
    try:
        results = grade_submission(args.source, args.submission)
    except OccugridError as exc:  # the submission's own problem: it is told what to do
        results = failed_results(f"Could not grade this submission: {exc}")
    except Exception:  # the autograder's: the course staff need the traceback
        results = failed_results(
            "The autograder failed on this submission; tell your instructor.\n"
            + traceback.format_exc()[-4000:]
        )
        status = 1
    results["execution_time"] = round(time.monotonic() - start)
    path = write_json_atomically(results, args.results / "results.json")
    print(results["output"])
    print(f"wrote {path}")
    return status
