"""Grading one submission in PrairieLearn's external-grader container: the Gradescope grading
of `grader.gradescope.run` (the zip's config, the reference's cached runs, the sandboxed
submission), its results turned into PrairieLearn's results.json.

PrairieLearn's schema (../shared/facts/gradebook.md): `score` in [0, 1], `gradable`, `message`,
`output`, `tests[]` with `name`, `points`, `max_points`, `message`. A failure of the grader or the
machine (the config unreadable, the sandbox unable to start, a bug) is `gradable: false`: the
student loses no attempt and no points. A failure of the submission (no mapping.py, a crash, a
timeout of the student's code) is a grade, with the reason, as on Gradescope. It never imports
or runs the submission outside the sandbox.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import traceback
from pathlib import Path
from typing import Any

from grader.gradescope.run import KIT, grade_submission
from occugrid.errors import OccugridError, SandboxError

# PrairieLearn reads at most 1 MB of results.json; texts are cut to stay well under it
MAX_BYTES = 1_000_000
MESSAGE_CHARS = 4000
RESULTS_KEYS = frozenset({"gradable", "score", "message", "output", "images", "tests"})
TEST_KEYS = frozenset({"name", "description", "points", "max_points", "message", "output"})


def prairielearn_results(graded: dict[str, Any]) -> dict[str, Any]:
    """PrairieLearn's results of a graded submission, from its Gradescope results: points are
    the tests' scores, the score the fraction of the points possible."""
    tests = [
        {
            "name": str(t["name"]),
            "points": float(t.get("score", 0.0)),
            "max_points": float(t.get("max_score", 0.0)),
            "message": str(t.get("output", ""))[:MESSAGE_CHARS],
        }
        for t in graded.get("tests", [])
    ]
    possible = sum(t["max_points"] for t in tests)
    points = sum(t["points"] for t in tests)
    return {
        "gradable": True,
        "score": min(1.0, max(0.0, points / possible)) if possible > 0 else 0.0,
        "message": str(graded.get("output", ""))[:MESSAGE_CHARS],
        "output": "",
        "tests": tests,
    }


def not_gradable(message: str, output: str = "") -> dict[str, Any]:
    """Results that give no points and take none: the grader, not the submission, failed."""
    return {
        "gradable": False,
        "score": 0.0,
        "message": message[:MESSAGE_CHARS],
        "output": output[-MESSAGE_CHARS:],
        "tests": [],
    }


def fit(results: dict[str, Any]) -> str:
    """results.json's text, its tests' messages cut further while it is over PrairieLearn's
    limit."""
    text = json.dumps(results)
    chars = MESSAGE_CHARS
    while len(text.encode()) > MAX_BYTES and chars > 50:
        chars //= 2
        for test in results["tests"]:
            test["message"] = test["message"][:chars]
        text = json.dumps(results)
    return text


def grade(source: Path, submission: Path) -> dict[str, Any]:
    """PrairieLearn's results of `submission`, graded as `source/autograder.json` says."""
    try:
        return prairielearn_results(grade_submission(source, submission))
    except SandboxError as exc:  # the machine cannot run the sandbox: nobody's fault but ours
        return not_gradable(f"The grader could not start its sandbox: {exc}")
    except OccugridError as exc:  # the submission's own problem: a grade, and what to do
        return {**prairielearn_results({"tests": []}), "message": f"Could not grade: {exc}"}
    except Exception:  # the grader's: the course staff need the traceback
        return not_gradable(
            "The grader failed on this submission; it was not graded and costs you nothing. "
            "Tell your instructor.",
            traceback.format_exc(),
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m grader.prairielearn")
    parser.add_argument("--source", type=Path, required=True, help="the staged autograder")
    parser.add_argument("--submission", type=Path, required=True, help="/grade/student")
    parser.add_argument("--results", type=Path, required=True, help="/grade/results")
    args = parser.parse_args(argv)
    os.environ["OCCUGRID_ROOT"] = str(args.source / KIT)
    start = time.monotonic()
    results = grade(args.source, args.submission)
    args.results.mkdir(parents=True, exist_ok=True)
    target = args.results / "results.json"
    partial = target.with_name(".results.json.partial")
    partial.write_text(fit(results), encoding="utf-8")
    partial.replace(target)
    print(results["message"])
    print(f"wrote {target} in {time.monotonic() - start:.0f} s")
    return 0
