"""The autograder zip for Gradescope: `setup.sh` and `run_autograder` at its root, the kit to
install, the reference solution, the public and hidden bags, the reference's runs on them (made
here, so that no container has to make them again), the settings (`autograder.json`) and, for
the ROS 2 lab, the course's launch file when the instructor gives one (`--launch`).

One builder serves both labs; a `LabSpec` says what differs. Only instructors make the zip and
upload it: it holds the reference, so it is never a student's.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import stat
import tempfile
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import occugrid
from grader.berkeley.grade import (
    BAG_TOLERANCE,
    SIGN_TOLERANCE,
    BerkeleyInputs,
    BerkeleyReference,
    bag_name,
)
from grader.berkeley.launches import CourseLaunch
from grader.gradescope.run import CONFIG, FAILED_VERDICTS, KIT
from grader.kth.grade import ReferenceRuns
from grader.roles import Roles, load_roles
from grader.sandbox import Limits
from occugrid.assignments.kth import COURSE, KthSetup
from occugrid.errors import OccugridError

TEMPLATES = Path(__file__).parent
SCRIPTS = ("setup.sh", "run_autograder")
KIT_FILES = ("pyproject.toml", "README.md")
KIT_PACKAGES = ("occugrid", "grader")
SKIPPED = {"__pycache__", ".pytest_cache", ".ipynb_checkpoints"}
EXECUTABLE = 0o755
CACHE = "reference-cache"
# what grading a submission takes besides its runs: start-up, loading the reference's runs
OVERHEAD_SECONDS = 120


def _cache_kth_reference(
    reference: Path,
    cache: Path,
    bags: list[Path],
    limits: Limits,
    settings: Mapping[str, float | str],
) -> None:
    """The reference's run on every bag, with the settings' map and topics. The known-mistake
    variants run in the container only when a submission fails (for the hints): cached, they
    would make the unpacked autograder some 20 times larger."""
    runs = ReferenceRuns(reference, cache, limits, KthSetup.from_json(str(settings["setup"])))
    for bag in bags:
        runs.capture(bag)  # a failing reference is an error: nothing could be graded


def _cache_berkeley_reference(
    reference: Path, cache: Path, bags: list[Path], limits: Limits
) -> None:
    """Every run of the reference a grading compares with: the targeted scans and the bags,
    and the known mistakes' runs of them for the hints (maps of 25 x 25 and 40 x 40 voxels,
    some 16 kB a run). The grader's own inputs are written afresh in the container, byte for
    byte the same, so the runs' keys find these."""
    with tempfile.TemporaryDirectory(prefix="occugrid-berkeley-inputs-") as tmp:
        inputs = BerkeleyInputs(Path(tmp))
        specs = inputs.scenario_specs() + inputs.bag_specs(bags)
        runs = BerkeleyReference(reference, cache, limits)
        runs.runs(specs)
        runs.mistake_runs(specs)


MISTAKES_REFERENCE = "reference_solution/berkeley/mapping"  # the ROS 2 zip's, for the mistakes


def _cache_berkeley_ros2_reference(
    reference: Path, cache: Path, bags: list[Path], limits: Limits
) -> None:
    """As `_cache_berkeley_reference`, for the lab's ROS 2 form: the ROS 2 reference's runs,
    and the known mistakes' over the ROS 1 reference the zip holds beside it."""
    stage = reference.parents[2]  # reference_solution/berkeley_ros2/<the reference>
    with tempfile.TemporaryDirectory(prefix="occugrid-berkeley-inputs-") as tmp:
        inputs = BerkeleyInputs(Path(tmp), ros=2)
        specs = inputs.scenario_specs() + inputs.bag_specs(bags)
        mistakes_of = stage / MISTAKES_REFERENCE
        runs = BerkeleyReference(reference, cache, limits, ros=2, mistakes_of=mistakes_of)
        runs.runs(specs)
        runs.mistake_runs(specs)


@dataclass(frozen=True)
class LabSpec:
    """What one lab's autograder holds and how long its grading may take."""

    lab: str
    # where the reference goes in the zip: a one-file reference, a package folder (None: the
    # lab's reference is one file)
    reference_file: str
    reference_package: str | None
    # folders of the kit's checkout its grader reads besides the packages, under kit/
    kit_folders: tuple[str, ...]
    # the grading settings and their defaults, written to the config
    settings: Mapping[str, float | str]
    # sandboxed runs of the submission per grading, from the number of bags
    runs: Callable[[int], int]
    # the reference's runs a grading compares with: (reference, cache, bags, limits, settings)
    cache_reference: Callable[[Path, Path, list[Path], Limits, Mapping[str, float | str]], None]
    # another reference the zip holds (its place in the zip and the kit's), if any
    other_reference: str | None = None
    # the ROS form whose course launch file (`--launch`) the zip may carry, if any
    launch_ros: int | None = None


LABS = {
    "kth": LabSpec(
        lab="kth",
        reference_file="reference_solution/kth/mapping.py",
        reference_package=None,
        kit_folders=(),
        settings={"tolerance": 0, "update_check": "full", "setup": COURSE.to_json()},
        runs=lambda bags: bags,  # one per bag
        cache_reference=_cache_kth_reference,
    ),
    "berkeley": LabSpec(
        lab="berkeley",
        reference_file="reference_solution/berkeley/occupancy_grid_2d.py",
        reference_package="reference_solution/berkeley/mapping",
        # the lab's package: its node script and demo.launch run every submission
        kit_folders=("student_template/berkeley/mapping",),
        settings={"tolerance": BAG_TOLERANCE, "sign_tolerance": SIGN_TOLERANCE},
        runs=lambda bags: 2,  # one per checkpoint, whatever the number of bags
        cache_reference=lambda reference, cache, bags, limits, _: _cache_berkeley_reference(
            reference, cache, bags, limits
        ),
    ),
    "berkeley_ros2": LabSpec(
        lab="berkeley_ros2",
        reference_file="reference_solution/berkeley_ros2/occupancy_grid_2d.py",
        reference_package="reference_solution/berkeley_ros2/mapping",
        # the ROS 2 lab's package runs every submission; the ROS 1 one's launch, the mistakes
        kit_folders=("student_template/berkeley_ros2/mapping", "student_template/berkeley/mapping"),
        settings={"tolerance": BAG_TOLERANCE, "sign_tolerance": SIGN_TOLERANCE},
        runs=lambda bags: 2,
        cache_reference=lambda reference, cache, bags, limits, _: _cache_berkeley_ros2_reference(
            reference, cache, bags, limits
        ),
        other_reference=MISTAKES_REFERENCE,
        launch_ros=2,
    ),
}

# where the zip keeps the course's launch file (`--launch`), under its own name
COURSE_LAUNCH = "course_launch"


@dataclass(frozen=True)
class Autograder:
    """What `build_autograder` wrote."""

    path: Path
    lab: str
    bags: list[str]
    hidden: list[str]
    time_budget_seconds: int
    files: int


def _tree_files(source: Path, name: str) -> list[tuple[Path, str]]:
    """A file as `name`, or every file under a folder under `name/`, caches left out."""
    if source.is_file():
        return [(source, name)]
    return [
        (path, f"{name}/{path.relative_to(source).as_posix()}")
        for path in sorted(source.rglob("*"))
        if path.is_file()
        and not SKIPPED & set(path.relative_to(source).parts)
        and path.suffix != ".pyc"
    ]


def _kit_files(kit: Path, folders: tuple[str, ...]) -> list[tuple[Path, str]]:
    found = [(kit / name, f"{KIT}/{name}") for name in KIT_FILES]
    for folder in (*KIT_PACKAGES, *folders):
        found += _tree_files(kit / folder, f"{KIT}/{folder}")
    return found


def _reference_name(spec: LabSpec, reference: Path) -> str:
    if reference.is_file():
        return spec.reference_file
    if reference.is_dir() and spec.reference_package is not None:
        return spec.reference_package
    msg = f"{reference}: no such reference (the {spec.lab} reference is " + (
        "one file)" if spec.reference_package is None else "a package folder or one file)"
    )
    raise OccugridError(msg)


def _course_launch(spec: LabSpec, launch: Path | None) -> str | None:
    """The course launch file's place in the zip (None: the kit's runs every submission without
    its own), after reading it as the container's grading will: a file the grading would refuse
    is refused here, with the same line."""
    if launch is None:
        return None
    if spec.launch_ros is None:
        msg = f"{launch}: --launch grades the ROS 2 form of the lab (berkeley_ros2), not {spec.lab}"
        raise OccugridError(msg)
    if not launch.is_file():
        msg = f"{launch}: no such launch file"
        raise OccugridError(msg)
    CourseLaunch(spec.launch_ros, launch)
    return f"{COURSE_LAUNCH}/{launch.name}"


def time_budget(runs: int, limits: Limits) -> int:
    """Seconds `run_autograder` lets one grading take: every sandboxed run at its wall-clock
    limit."""
    return int(runs * limits.wall_seconds + OVERHEAD_SECONDS)


def _settings(spec: LabSpec, given: Mapping[str, float | str] | None) -> dict[str, float | str]:
    unknown = sorted(set(given or {}) - set(spec.settings))
    if unknown:
        msg = f"{spec.lab} grading has no setting {', '.join(unknown)}"
        raise OccugridError(msg)
    return {**spec.settings, **(given or {})}


def build_autograder(
    out: Path,
    lab: str,
    *,
    kit: Path,
    bags: list[Path],
    hidden: frozenset[str],
    reference: Path,
    settings: Mapping[str, float | str] | None = None,
    limits: Limits | None = None,
    roles: Roles | None = None,
    launch: Path | None = None,
) -> Autograder:
    """Write `lab`'s autograder zip `out` for grading on `bags` (files, or ROS2 bag folders;
    those whose names are in `hidden` are hidden bags: their tests show once grades are
    published) with `settings` (kth: tolerance, update_check, setup: a `KthSetup`'s JSON;
    berkeley: tolerance, sign_tolerance), the tests' `roles` (default: the kit's) and the
    course's `launch` file (berkeley_ros2; None: the kit's), which the config carries."""
    spec = LABS[lab]
    limits = limits or Limits()
    if not bags:
        msg = "no bags to grade on"
        raise OccugridError(msg)
    if out.suffix != ".zip":
        msg = f"{out}: Gradescope takes the autograder as a .zip file"
        raise OccugridError(msg)
    config_settings = _settings(spec, settings)
    reference_name = _reference_name(spec, reference)
    launch_name = _course_launch(spec, launch)
    budget = time_budget(spec.runs(len(bags)), limits)
    with tempfile.TemporaryDirectory(prefix="occugrid-autograder-") as tmp:
        stage = Path(tmp)
        files = _kit_files(kit, spec.kit_folders) + _tree_files(reference, reference_name)
        if spec.other_reference is not None:
            files += _tree_files(kit / spec.other_reference, spec.other_reference)
        if launch is not None and launch_name is not None:
            files.append((launch, launch_name))
        placed = []
        for bag in bags:
            folder = "hidden" if bag_name(bag) in hidden else "bags"
            placed.append({"path": f"{folder}/{bag.name}", "hidden": bag_name(bag) in hidden})
            files += _tree_files(bag, f"{folder}/{bag.name}")
        for source, name in files:
            (stage / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, stage / name)
        staged_bags = [stage / b["path"] for b in placed]
        spec.cache_reference(
            stage / reference_name, stage / CACHE, staged_bags, limits, config_settings
        )
        config = {
            "lab": lab,
            "kit_version": occugrid.__version__,
            "reference": reference_name,
            **({"other_reference": spec.other_reference} if spec.other_reference else {}),
            **({"launch": launch_name} if launch_name else {}),
            "cache": CACHE,
            "bags": placed,
            **config_settings,
            "roles": (roles or load_roles()).rules,
            "limits": {
                k: v
                for k, v in dataclasses.asdict(limits).items()
                if k in ("wall_seconds", "cpu_seconds", "memory_bytes")
            },
            "time_budget_seconds": budget,
        }
        (stage / CONFIG).write_text(json.dumps(config, indent=2) + "\n")
        for script in SCRIPTS:
            text = (TEMPLATES / script).read_text()
            text = text.replace("@TIME_BUDGET@", str(budget))
            text = text.replace("@FAILED_VERDICT@", json.dumps(FAILED_VERDICTS[lab])[1:-1])
            (stage / script).write_text(text)
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(f".{out.name}.partial")
        count = _write_zip(stage, partial)
        partial.replace(out)
    return Autograder(
        out,
        lab,
        [b["path"] for b in placed if not b["hidden"]],
        [b["path"] for b in placed if b["hidden"]],
        budget,
        count,
    )


def _write_zip(stage: Path, target: Path) -> int:
    """Zip `stage`'s files at the archive's root; the two scripts executable."""
    count = 0
    with zipfile.ZipFile(target, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(stage.rglob("*")):
            if not path.is_file():
                continue
            name = path.relative_to(stage).as_posix()
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            mode = EXECUTABLE if name in SCRIPTS else 0o644
            info.external_attr = (stat.S_IFREG | mode) << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, path.read_bytes())
            count += 1
    return count
