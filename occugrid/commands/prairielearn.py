"""`occugrid prairielearn`: build the external grader a PrairieLearn question runs.

Only parses the command line; the files are `grader.prairielearn.build`'s, made of the same
staged source as the Gradescope zip. The image holds the reference solution and the hidden
bags: it is for the course's registry, never for students.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from occugrid.commands.gradescope import LABS, add_autograder_arguments, autograder_inputs


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "prairielearn",
        help="build the PrairieLearn external grader: a Docker image's files (instructors)",
        description=(
            "Write DIR/image/ (a Docker build context: the Dockerfile, an entrypoint that "
            "grades /grade/student into /grade/results/results.json in PrairieLearn's schema, "
            "the student's code in the kit's sandbox, and source/: the kit, the reference, the "
            "bags and the reference's runs, as in the Gradescope zip) and DIR/info.json (the "
            "question's gradingMethod and externalGradingOptions). A failure of the grader or "
            "the machine is results.json with gradable: false: PrairieLearn then gives and "
            "takes no points and uses no attempt. Build and push the image, then paste the "
            "options into the question's info.json."
        ),
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    for lab, command in LABS.items():
        sub = labs.add_parser(lab, help=command.help, description=f"Build {command.grades}.")
        add_autograder_arguments(sub, command, "the new folder to write image/ and info.json in")
        sub.set_defaults(func=prairielearn_command)
        sub.add_argument(
            "--image",
            default=f"occugrid-{lab.replace('_', '-')}",
            help=(
                "the image's name as PrairieLearn pulls it (your registry's, e.g. "
                f"ghcr.io/COURSE/occugrid-{lab.replace('_', '-')}:fall; default "
                f"occugrid-{lab.replace('_', '-')})"
            ),
        )


def prairielearn_command(args: argparse.Namespace) -> int:
    from grader.prairielearn.build import MAX_TIMEOUT, build_external_grader  # noqa: PLC0415

    out: Path = args.out
    built = build_external_grader(out, args.lab, args.image, **autograder_inputs(args))
    budget = built.autograder.time_budget_seconds
    print(f"wrote {out / 'image'} (the Docker build context) and {out / 'info.json'}")
    print(f"  public bags: {', '.join(built.autograder.bags) or 'none'}")
    print(f"  hidden bags: {', '.join(built.autograder.hidden) or 'none'}")
    if budget > MAX_TIMEOUT:
        print(
            f"warning: grading may take {budget} s, over PrairieLearn's {MAX_TIMEOUT} s limit: "
            "lower --wall-seconds or grade on fewer bags"
        )
    print(f"then: docker build -t {args.image} {out / 'image'} && docker push {args.image}")
    return 0
