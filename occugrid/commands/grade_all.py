"""`occugrid grade-all`: grade a whole class, resumably, on this machine or a cluster.

Each student's results.json is written last and atomically, so a student with one is finished
and skipped on a rerun; grades.csv is rebuilt from those files as students finish. Where the
work runs (`--executor local|slurm|dask`), what a machine's fault costs (`--retries`, the status
`not_gradable`) and what a class folder holds are grader.classwork's; this module wires each
lab's grader to it.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import time
from collections.abc import Callable
from pathlib import Path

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
    write_berkeley_grade_files,
)
from occugrid.errors import OccugridError, SandboxError

BOOK_EVERY_SECONDS = 5.0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "grade-all",
        help="grade every submission of a class (resumable, parallel)",
        description=(
            "Grade every submission in SUBMISSIONS_DIR (one folder or one .py file per "
            "student) into DIR/<student>/ and write the gradebook DIR/grades.csv and the class "
            "report DIR/class.html. The reference "
            "runs once per bag. Interrupted? Run the same command again: finished students are "
            "not redone. One broken submission never stops the rest. --executor grades on "
            "this machine (local, --jobs at a time), on a Slurm job array (slurm) or on a Dask "
            "cluster (dask); --retries tries again a run killed from outside or a worker that "
            "died, before the student is marked not gradable; --only NAME... and --regrade "
            "all|failed|not_gradable grade chosen students again (earlier grades kept in "
            "history/), and --status DIR says how a class stands."
        ),
    )
    parser.add_argument(
        "--status",
        type=Path,
        metavar="DIR",
        help="say how the class in DIR stands (graded, not gradable, running, waiting) and exit",
    )
    parser.set_defaults(func=status_command)
    labs = parser.add_subparsers(dest="lab", metavar="LAB")
    kth = labs.add_parser("kth", help="DD2410 Mapping")
    kth.add_argument("submissions", type=Path, help="folder with one entry per student")
    kth.add_argument("--out", type=Path, required=True, help="folder for the results")
    kth.add_argument("--jobs", type=int, default=1, help="submissions graded at once (default 1)")
    add_kth_grading_arguments(kth)
    _add_similarity_flag(kth)
    _add_class_arguments(kth)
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
    _add_class_arguments(berkeley)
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


def _add_class_arguments(parser: argparse.ArgumentParser) -> None:
    from grader.classwork.options import add_class_arguments  # noqa: PLC0415

    add_class_arguments(parser)


def status_command(args: argparse.Namespace) -> int:
    """`grade-all --status DIR`: the four counts, then who is not gradable and why."""
    from grader.classwork.status import class_status  # noqa: PLC0415

    if args.status is None:
        msg = "grade-all: give a lab (grade-all kth|berkeley ...) or --status DIR"
        raise OccugridError(msg)
    for line in class_status(args.status).lines():
        print(line)
    return 0


def write_class_files(lab: str, args: argparse.Namespace, everyone: dict[str, Path]) -> None:
    """DIR/class.html over every graded student, after the similarity reports when asked."""
    from grader.classwork.class_page import write_class_files as write_files  # noqa: PLC0415

    roster = roster_match(args, list(everyone))
    for line in write_files(lab, args.out, everyone, similarity=args.similarity, roster=roster):
        print(line)


def kth_grader(args: argparse.Namespace) -> Callable[[Path, Path, int], str]:
    """The kth grader of a class: the reference's runs on every bag (from the cache in DIR once
    they are there), and `grade_student(submission, folder, slot)` writing the student's files."""
    from grader.kth.grade import ReferenceRuns, grade_kth  # noqa: PLC0415  # keeps --help fast
    from grader.kth.viewer import write_kth_viewers  # noqa: PLC0415
    from grader.report import write_kth_report  # noqa: PLC0415
    from grader.results import kth_results, write_json_atomically  # noqa: PLC0415

    roles = grading_roles(args)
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
        except SandboxError:
            raise  # the machine's (no free sandbox uid, survivors): retried, never a grade
        except OccugridError as exc:
            write_json_atomically(_failed_results(str(exc)), out / "results.json")
            return "F"
        # as `grade kth` does: a replay viewer per bag, linked from the report and the class page
        viewers, no_viewer = write_kth_viewers(grade, bags, out, references.setup)
        write_kth_report(grade, out / "report.html", viewers, no_viewer)
        results = kth_results(grade)
        results["extra_data"]["viewers"] = viewers
        write_json_atomically(results, out / "results.json")
        return grade.grade

    return grade_student


def grade_all_kth_command(args: argparse.Namespace) -> int:
    status = grade_class("kth", args, "occugrid.commands.grade_all:kth_grader", write_gradebook)
    write_class_files("kth", args, students(args.submissions))
    return status


def _absolute_paths(args: argparse.Namespace) -> argparse.Namespace:
    """The arguments with every path absolute: workers may start in another folder."""
    fixed = argparse.Namespace(**vars(args))
    for key, value in vars(args).items():
        if isinstance(value, Path):
            setattr(fixed, key, value.absolute())
        elif isinstance(value, list) and value and all(isinstance(v, Path) for v in value):
            setattr(fixed, key, [v.absolute() for v in value])
    return fixed


def grade_class(
    lab: str,
    args: argparse.Namespace,
    factory: str,
    write_book: Callable[[Path, dict[str, Path]], Path],
) -> int:
    """Grade every student of the class without a finished results.json yet (and those --only
    or --regrade name) on the chosen executor; the gradebook is rewritten as they finish (every
    BOOK_EVERY_SECONDS at most) and at the end.

    `factory` ("module:function") builds the lab's grader from the arguments, here first (the
    reference's runs are computed before the fan-out) and again on each remote worker."""
    from grader.classwork import executors, status  # noqa: PLC0415
    from grader.classwork.faults import read_results  # noqa: PLC0415
    from grader.classwork.options import executor_options  # noqa: PLC0415

    options = executor_options(args)
    args = _absolute_paths(args)
    everyone = students(args.submissions)
    check_before_grading(args, everyone)
    out = args.out
    names = list(everyone)
    if args.only:
        status.unknown_names(args.only, names, args.submissions)
    chosen = [n for n in names if not args.only or n in args.only]
    # what a remote worker reads or writes: the folders it must see as this machine does
    extra = [getattr(args, name, None) for name in ("hidden", "cache")]
    shared = [out, args.submissions, *(getattr(args, "bags", None) or []), *extra]
    executors.check_executor(options, [p for p in shared if p is not None])
    out.mkdir(parents=True, exist_ok=True)
    plan = executors.GradingPlan(lab, factory, args, args.retries)
    # the reference's runs, once, before the fan-out, and before a regrade moves any grade
    executors.grader_for(plan)
    # --regrade picks among the chosen; --only alone regrades the named who are finished
    again = status.to_regrade(out, chosen, args.regrade or ("all" if args.only else None))
    for student in again:
        kept = status.archive(out / student)
        status.log(out, f"regrade ({args.regrade or 'only'}): {student}, earlier grade in {kept}")
    if again:
        print(f"regrading {len(again)} students; their earlier grades are in <student>/history/")
    todo = [n for n in chosen if read_results(out / n) is None]
    done_before = len(chosen) - len(todo)
    if done_before:
        print(
            f"{done_before} of {len(chosen)} students already graded; grading the other {len(todo)}"
        )
    status.write_state(out, names, options.name, len(todo))
    status.remove_stale_running(out, todo)
    progress = status.Progress(len(todo))
    last_book = [time.monotonic()]
    not_gradable = 0

    def on_done(outcome: executors.Outcome) -> None:
        nonlocal not_gradable
        not_gradable += outcome.status == "not_gradable"
        if outcome.log:
            status.log(out, f"{outcome.student}: {outcome.status}: {'; '.join(outcome.log)}")
        progress.update(outcome)
        # it reads every results.json: after each student, a class of thousands costs the
        # square of its size; every BOOK_EVERY_SECONDS is as current for a reader
        if time.monotonic() - last_book[0] >= BOOK_EVERY_SECONDS:
            write_book(out, everyone)
            last_book[0] = time.monotonic()

    work = [(n, everyone[n], out / n) for n in todo]
    try:
        executors.run_class(plan, work, options, on_done, out)
    finally:
        progress.close()
    status.finish_state(out)
    write_book(out, everyone)
    print(f"wrote {out / 'grades.csv'} ({len(everyone)} students)")
    if not_gradable:
        print(
            f"{not_gradable} students could not be graded (a machine's fault, not theirs): "
            "see grade-all --status DIR, then --regrade not_gradable"
        )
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
        state = extra.get("status", "graded")
        grade = extra.get("grade", "F") if state == "graded" else ""
        score = data.get("score", 0.0) if state == "graded" else ""
        rows.append((student, grade, score, bags, state))
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["student", "grade", "score", *bag_names, "status"])
    for student, grade, score, bags, state in rows:
        writer.writerow([student, grade, score, *(bags.get(b, "") for b in bag_names), state])
    target = out / "grades.csv"
    tmp = target.with_name(".grades.csv.tmp")
    tmp.write_text(buffer.getvalue())
    tmp.replace(target)
    return target


# -- berkeley -----------------------------------------------------------------------------------


def berkeley_grader(args: argparse.Namespace) -> Callable[[Path, Path, int], str]:
    """The berkeley grader of a class: each form's reference runs (from the cache in DIR once
    they are there), and `grade_student(submission, folder, slot)` writing the student's files."""
    from grader.berkeley.grade import grade_berkeley  # noqa: PLC0415
    from grader.results import write_json_atomically  # noqa: PLC0415

    roles = grading_roles(args)
    everyone = students(args.submissions)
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
        except SandboxError:
            raise  # the machine's (no free sandbox uid, survivors): retried, never a grade
        except OccugridError as exc:
            results = _failed_berkeley_results(str(exc))
            write_json_atomically(results, out / "results.json")
            return "1: no, 2: no"
        # as `grade berkeley` does: the viewers, linked from the report and the class page
        write_berkeley_grade_files(grade, out)
        return ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in grade.checkpoints.items())

    return grade_student


def grade_all_berkeley_command(args: argparse.Namespace) -> int:
    factory = "occugrid.commands.grade_all:berkeley_grader"
    status = grade_class("berkeley", args, factory, write_berkeley_gradebook)
    write_class_files("berkeley", args, students(args.submissions))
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
        state = extra.get("status", "graded")
        rows.append((student, checkpoints, data.get("score", 0.0), bags, state))
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["student", "checkpoint_1", "checkpoint_2", "score", *bag_names, "status"])
    for student, checkpoints, score, bags, state in rows:
        marks = ["yes" if checkpoints.get(k) else "no" for k in ("1", "2")]
        mark = score
        if state != "graded":  # the machine's fault: no mark at all, not a zero
            marks, mark = ["", ""], ""
        bag_cells = [bags.get(b, "") for b in bag_names]
        writer.writerow([student, *marks, mark, *bag_cells, state])
    target = out / "grades.csv"
    tmp = target.with_name(".grades.csv.tmp")
    tmp.write_text(buffer.getvalue())
    tmp.replace(target)
    return target
