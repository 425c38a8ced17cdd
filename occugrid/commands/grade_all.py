"""`occugrid grade-all`: grade a whole class, resumably, several submissions at a time.

Each student's results.json is written last and atomically, so a student with one is finished
and skipped on a rerun; grades.csv is rebuilt from those files after every student.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
import threading
import traceback
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from tqdm import tqdm

from grader.classwork.submissions import students
from occugrid import paths
from occugrid.commands.export import add_roster_arguments, check_roster, roster_match
from occugrid.commands.grade import (
    add_berkeley_grading_arguments,
    add_kth_grading_arguments,
    berkeley_form,
    berkeley_grading,
    berkeley_tolerances,
    grading_roles,
    kth_bags,
    kth_limits,
    kth_setup,
)
from occugrid.errors import OccugridError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "grade-all",
        help="grade every submission of a class (resumable, parallel)",
        description=(
            "Grade every submission in SUBMISSIONS_DIR (one folder or one .py file per "
            "student) into DIR/<student>/ and write the gradebook DIR/grades.csv and the class "
            "report DIR/class.html. The reference "
            "runs once per bag. Interrupted? Run the same command again: finished students are "
            "not redone. One broken submission never stops the rest."
        ),
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    kth = labs.add_parser("kth", help="DD2410 Mapping")
    kth.add_argument("submissions", type=Path, help="folder with one entry per student")
    kth.add_argument("--out", type=Path, required=True, help="folder for the results")
    kth.add_argument("--jobs", type=int, default=1, help="submissions graded at once (default 1)")
    add_kth_grading_arguments(kth)
    _add_similarity_flag(kth)
    kth.set_defaults(func=grade_all_kth_command)
    berkeley = labs.add_parser(
        "berkeley",
        aliases=["berkeley_ros2"],
        help="Berkeley lab 6 (checkpoints 1 and 2), each submission in its form (ROS 1 or 2, "
        "told from its code; --ros forces one; berkeley_ros2: ROS 2) against that form's "
        "reference and bags",
    )
    berkeley.add_argument("submissions", type=Path, help="folder with one entry per student")
    berkeley.add_argument("--out", type=Path, required=True, help="folder for the results")
    berkeley.add_argument(
        "--jobs", type=int, default=1, help="submissions graded at once (default 1)"
    )
    add_berkeley_grading_arguments(berkeley)
    _add_similarity_flag(berkeley)
    berkeley.set_defaults(func=grade_all_berkeley_command)


def _add_similarity_flag(parser: argparse.ArgumentParser) -> None:
    add_roster_arguments(parser)
    parser.add_argument(
        "--similarity",
        action="store_true",
        help=(
            "also compare the students' code (as `occugrid similarity` does, default "
            "threshold): DIR/similarity.csv, DIR/similarity.html, and the pairs in class.html"
        ),
    )


def check_before_grading(args: argparse.Namespace, everyone: dict[str, Path]) -> None:
    """What would stop the class files after the grading is said first: the roster, the extra."""
    from grader.classwork.class_page import require_class_extras  # noqa: PLC0415

    check_roster(args, list(everyone))
    require_class_extras(similarity=args.similarity)


def write_class_files(lab: str, args: argparse.Namespace, everyone: dict[str, Path]) -> None:
    """DIR/class.html over every graded student, after the similarity reports when asked."""
    from grader.classwork.class_page import write_class_files as write_files  # noqa: PLC0415

    roster = roster_match(args, list(everyone))
    for line in write_files(lab, args.out, everyone, similarity=args.similarity, roster=roster):
        print(line)


def grade_all_kth_command(args: argparse.Namespace) -> int:
    from grader.kth.grade import ReferenceRuns, grade_kth  # noqa: PLC0415  # keeps --help fast
    from grader.report import write_kth_report  # noqa: PLC0415
    from grader.results import kth_results, write_json_atomically  # noqa: PLC0415

    if args.jobs < 1:
        msg = "--jobs must be at least 1"
        raise OccugridError(msg)
    roles = grading_roles(args)
    everyone = students(args.submissions)
    check_before_grading(args, everyone)
    bags, hidden = kth_bags(args)
    limits = kth_limits(args)
    reference = args.reference or paths.reference_solution("kth")
    cache = args.cache or args.out / ".reference-cache"
    references = ReferenceRuns(reference, cache, limits, kth_setup(args))
    for bag in bags:  # once, before the students share it
        references.capture(bag)

    def grade_student(submission: Path, out: Path, slot: int) -> str:
        try:
            grade = grade_kth(
                submission,
                bags,
                references,
                tolerance=args.tolerance,
                hidden=hidden,
                limits=limits,
                slot=slot,
                roles=roles,
                update_rule=args.update_check,
            )
        except OccugridError as exc:
            write_json_atomically(_failed_results(str(exc)), out / "results.json")
            return "F"
        write_kth_report(grade, out / "report.html")
        write_json_atomically(kth_results(grade), out / "results.json")
        return grade.grade

    status = grade_class(everyone, args.out, args.jobs, grade_student, write_gradebook)
    write_class_files("kth", args, everyone)
    return status


def grade_class(
    everyone: dict[str, Path],
    out: Path,
    jobs: int,
    grade_student: Callable[[Path, Path, int], str],
    write_book: Callable[[Path, dict[str, Path]], Path],
) -> int:
    """Grade every student without a results.json yet, `jobs` at a time, each worker with its
    own sandbox slot; `grade_student(submission, student_out, slot)` writes the student's files
    and returns a verdict for the progress bar. The gradebook is rewritten after every student."""
    todo = {s: p for s, p in everyone.items() if not (out / s / "results.json").exists()}
    done_before = len(everyone) - len(todo)
    if done_before:
        print(
            f"{done_before} of {len(everyone)} students already graded; grading the other "
            f"{len(todo)}"
        )
    slots = list(range(jobs))
    lock = threading.Lock()

    def grade_one(student: str, submission: Path) -> str:
        with lock:
            slot = slots.pop()
        try:
            (out / student).mkdir(parents=True, exist_ok=True)
            return grade_student(submission, out / student, slot)
        finally:
            with lock:
                slots.append(slot)

    failures = 0
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(grade_one, s, p): s for s, p in todo.items()}
        bar = tqdm(
            as_completed(futures),
            total=len(futures),
            desc="grading",
            unit="student",
            disable=not sys.stderr.isatty(),
        )
        for future in bar:
            student = futures[future]
            try:
                verdict = future.result()
            except Exception:  # a grader bug must not stop the class: record it and go on
                failures += 1
                (out / student).mkdir(parents=True, exist_ok=True)
                (out / student / "grader-error.txt").write_text(traceback.format_exc())
                verdict = "error"
            bar.set_postfix_str(f"{student}: {verdict}")
            with lock:
                write_book(out, everyone)
    write_book(out, everyone)
    print(f"wrote {out / 'grades.csv'} ({len(everyone)} students)")
    if failures:
        print(f"{failures} students could not be graded: see DIR/<student>/grader-error.txt")
    return 0


def _failed_results(message: str) -> dict:
    return {
        "score": 0.0,
        "output": f"Could not grade this submission: {message}",
        "tests": [],
        "extra_data": {"lab": "kth", "grade": "F", "bags": {}},
    }


def write_gradebook(out: Path, everyone: dict[str, Path]) -> Path:
    """grades.csv from every finished student's results.json, written atomically."""
    rows = []
    bag_names: list[str] = []
    for student in everyone:
        path = out / student / "results.json"
        if not path.exists():
            continue
        data = json.loads(path.read_text())
        extra = data.get("extra_data", {})
        bags = extra.get("bags", {})
        bag_names += [b for b in bags if b not in bag_names]
        rows.append((student, extra.get("grade", "F"), data.get("score", 0.0), bags))
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["student", "grade", "score", *bag_names])
    for student, grade, score, bags in rows:
        writer.writerow([student, grade, score, *(bags.get(b, "") for b in bag_names)])
    target = out / "grades.csv"
    tmp = target.with_name(".grades.csv.tmp")
    tmp.write_text(buffer.getvalue())
    tmp.replace(target)
    return target


# -- berkeley -----------------------------------------------------------------------------------


def grade_all_berkeley_command(args: argparse.Namespace) -> int:
    from grader.berkeley.grade import grade_berkeley  # noqa: PLC0415
    from grader.report import write_berkeley_report  # noqa: PLC0415
    from grader.results import berkeley_results, write_json_atomically  # noqa: PLC0415

    if args.jobs < 1:
        msg = "--jobs must be at least 1"
        raise OccugridError(msg)
    roles = grading_roles(args)
    everyone = students(args.submissions)
    check_before_grading(args, everyone)
    tolerance, sign = berkeley_tolerances(args)
    limits = kth_limits(args)
    cache = args.cache or args.out / ".reference-cache"
    # a class may mix both forms: each submission is graded with its form's reference and bags
    used = sorted({berkeley_form(args, submission) for submission in everyone.values()})
    forms = {ros: berkeley_grading(args, ros, limits, cache) for ros in used}
    for form in forms.values():  # once, before the students share it
        form.reference.runs(form.inputs.scenario_specs() + form.inputs.bag_specs(form.bags))

    def grade_student(submission: Path, out: Path, slot: int) -> str:
        form = forms[berkeley_form(args, submission)]
        try:
            grade = grade_berkeley(
                submission,
                form.bags,
                form.reference,
                form.inputs,
                tolerance=tolerance,
                sign_tolerance=sign,
                hidden=form.hidden,
                limits=limits,
                slot=slot,
                roles=roles,
            )
        except OccugridError as exc:
            results = _failed_berkeley_results(str(exc))
            write_json_atomically(results, out / "results.json")
            return "1: no, 2: no"
        write_berkeley_report(grade, out / "report.html")
        write_json_atomically(berkeley_results(grade), out / "results.json")
        return ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in grade.checkpoints.items())

    status = grade_class(everyone, args.out, args.jobs, grade_student, write_berkeley_gradebook)
    write_class_files("berkeley", args, everyone)
    return status


def _failed_berkeley_results(message: str) -> dict:
    return {
        "score": 0.0,
        "output": f"Could not grade this submission: {message}",
        "tests": [],
        "extra_data": {"lab": "berkeley", "checkpoints": {"1": False, "2": False}, "bags": {}},
    }


def write_berkeley_gradebook(out: Path, everyone: dict[str, Path]) -> Path:
    """grades.csv (student, checkpoint 1, checkpoint 2, score, one column per bag) from every
    finished student's results.json, written atomically."""
    rows = []
    bag_names: list[str] = []
    for student in everyone:
        path = out / student / "results.json"
        if not path.exists():
            continue
        data = json.loads(path.read_text())
        extra = data.get("extra_data", {})
        checkpoints = extra.get("checkpoints", {})
        bags = extra.get("bags", {})
        bag_names += [b for b in bags if b not in bag_names]
        rows.append((student, checkpoints, data.get("score", 0.0), bags))
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["student", "checkpoint_1", "checkpoint_2", "score", *bag_names])
    for student, checkpoints, score, bags in rows:
        marks = ["yes" if checkpoints.get(k) else "no" for k in ("1", "2")]
        writer.writerow([student, *marks, score, *(bags.get(b, "") for b in bag_names)])
    target = out / "grades.csv"
    tmp = target.with_name(".grades.csv.tmp")
    tmp.write_text(buffer.getvalue())
    tmp.replace(target)
    return target
