"""The files of a PrairieLearn external grader: a Docker build context (`Dockerfile`, the
`entrypoint`, and `source/`: the Gradescope autograder's staged files, unpacked from the zip
`grader.gradescope.build` makes, with its setup.sh installing the kit in the image) and the
question's `info.json` settings (`externalGradingOptions`) to paste.

Only instructors build it: the image holds the reference solution and the hidden bags, so it is
pushed to a registry the course controls and never given to students.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grader.gradescope.build import Autograder, build_autograder
from occugrid.errors import OccugridError

TEMPLATES = Path(__file__).parent
ENTRYPOINT = "/occugrid/entrypoint"
SOURCE = "/occugrid/source"
# PrairieLearn's longest external-grading timeout (seconds)
MAX_TIMEOUT = 600
DOCKERFILE = f"""\
# The occugrid external grader for PrairieLearn: build it, push it to a registry PrairieLearn can
# pull from (it holds the reference solution: keep the repository private to your course), and
# name it as the question's externalGradingOptions.image.
FROM ubuntu:22.04
COPY source {SOURCE}
COPY entrypoint {ENTRYPOINT}
# the Gradescope autograder's setup.sh: the sandbox's packages and the kit in /opt/occugrid
RUN AUTOGRADER_ROOT=/occugrid bash {SOURCE}/setup.sh && chmod 0755 {ENTRYPOINT} \\
    && rm {SOURCE}/run_autograder
"""


@dataclass(frozen=True)
class ExternalGrader:
    """What `build_external_grader` wrote."""

    folder: Path
    image: str
    autograder: Autograder
    options: dict[str, Any]  # the question's externalGradingOptions


def grading_options(image: str, budget: int) -> dict[str, Any]:
    """The question's info.json externalGradingOptions (PrairieLearn rejects unknown keys)."""
    return {
        "image": image,
        "entrypoint": ENTRYPOINT,
        "timeout": min(budget, MAX_TIMEOUT),
        "enableNetworking": False,
    }


def build_external_grader(out: Path, lab: str, image: str, **autograder: Any) -> ExternalGrader:
    """Write `lab`'s external grader into the new folder `out`: image/ (the Docker build
    context) and info.json (the question's settings); `autograder` are build_autograder's
    keyword arguments (bags, hidden, reference, settings, limits, roles, kit)."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        msg = f"{out}: exists already; remove it or choose another --out"
        raise OccugridError(msg)
    partial = out.with_name(f".{out.name}.partial")
    shutil.rmtree(partial, ignore_errors=True)
    context = partial / "image"
    with tempfile.TemporaryDirectory(prefix="occugrid-prairielearn-") as tmp:
        built = build_autograder(Path(tmp) / "autograder.zip", lab, **autograder)
        with zipfile.ZipFile(built.path) as archive:
            archive.extractall(context / "source")
    script = (TEMPLATES / "entrypoint").read_text()
    (context / "entrypoint").write_text(
        script.replace("@TIME_BUDGET@", str(built.time_budget_seconds))
    )
    (context / "entrypoint").chmod(0o755)
    (context / "Dockerfile").write_text(DOCKERFILE)
    options = grading_options(image, built.time_budget_seconds)
    info = {"gradingMethod": "External", "externalGradingOptions": options}
    (partial / "info.json").write_text(json.dumps(info, indent=2) + "\n")
    partial.replace(out)
    return ExternalGrader(out, image, built, options)
