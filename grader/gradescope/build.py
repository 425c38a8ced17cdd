"""The autograder zip for Gradescope: `setup.sh` and `run_autograder` at its root, the kit to
install, the reference solution, the public and hidden bags, the reference's runs on them (made
here, so that no container has to make them again) and the settings (`autograder.json`).

Only instructors make it and upload it: it holds the reference, so it is never a student's.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import stat
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import occugrid
from grader.gradescope.run import CONFIG
from grader.kth import ReferenceRuns
from grader.sandbox import Limits
from occugrid.errors import OccugridError

TEMPLATES = Path(__file__).parent
SCRIPTS = ("setup.sh", "run_autograder")
KIT_FILES = ("pyproject.toml", "README.md")
KIT_PACKAGES = ("occugrid", "grader")
SKIPPED = {"__pycache__", ".pytest_cache", ".ipynb_checkpoints"}
EXECUTABLE = 0o755
# what grading a submission takes besides its runs: start-up, loading the reference's runs
OVERHEAD_SECONDS = 120


@dataclass(frozen=True)
class Autograder:
    """What `build_autograder` wrote."""

    path: Path
    bags: list[str]
    hidden: list[str]
    time_budget_seconds: int
    files: int


def _kit_files(kit: Path) -> list[tuple[Path, str]]:
    found = [(kit / name, f"kit/{name}") for name in KIT_FILES]
    for package in KIT_PACKAGES:
        for path in sorted((kit / package).rglob("*")):
            if path.is_file() and not SKIPPED & set(path.parts) and path.suffix != ".pyc":
                found.append((path, f"kit/{path.relative_to(kit).as_posix()}"))
    return found


def time_budget(bags: int, limits: Limits) -> int:
    """Seconds `run_autograder` lets one grading take: every bag's run at its wall-clock limit."""
    return int(bags * limits.wall_seconds + OVERHEAD_SECONDS)


def _reference_runs(stage: Path, bags: list[Path], reference: Path, limits: Limits) -> None:
    """The reference's runs, cached in the zip: every grading needs them. The known-mistake
    variants run in the container only when a submission fails (for the hints): cached, they
    would make the unpacked autograder some 20 times larger."""
    runs = ReferenceRuns(reference, stage / "reference-cache", limits)
    for bag in bags:
        runs.capture(bag)  # a failing reference is an error: nothing could be graded


def build_autograder(
    out: Path,
    *,
    kit: Path,
    bags: list[Path],
    hidden: frozenset[str],
    reference: Path,
    tolerance: int = 0,
    limits: Limits | None = None,
) -> Autograder:
    """Write the autograder zip `out` for grading on `bags` (those named in `hidden` are hidden
    bags: their tests show once grades are published)."""
    limits = limits or Limits()
    if not bags:
        msg = "no bags to grade on"
        raise OccugridError(msg)
    if out.suffix != ".zip":
        msg = f"{out}: Gradescope takes the autograder as a .zip file"
        raise OccugridError(msg)
    budget = time_budget(len(bags), limits)
    with tempfile.TemporaryDirectory(prefix="occugrid-autograder-") as tmp:
        stage = Path(tmp)
        files = _kit_files(kit)
        files.append((reference, "reference_solution/kth/mapping.py"))
        placed = []
        for bag in bags:
            folder = "hidden" if bag.stem in hidden else "bags"
            placed.append({"path": f"{folder}/{bag.name}", "hidden": bag.stem in hidden})
            files.append((bag, f"{folder}/{bag.name}"))
        for source, name in files:
            (stage / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, stage / name)
        staged_bags = [stage / b["path"] for b in placed]
        _reference_runs(stage, staged_bags, stage / "reference_solution/kth/mapping.py", limits)
        config = {
            "lab": "kth",
            "kit_version": occugrid.__version__,
            "reference": "reference_solution/kth/mapping.py",
            "cache": "reference-cache",
            "bags": placed,
            "tolerance": tolerance,
            "limits": {
                k: v
                for k, v in dataclasses.asdict(limits).items()
                if k in ("wall_seconds", "cpu_seconds", "memory_bytes")
            },
            "time_budget_seconds": budget,
        }
        (stage / CONFIG).write_text(json.dumps(config, indent=2) + "\n")
        for script in SCRIPTS:
            text = (TEMPLATES / script).read_text().replace("@TIME_BUDGET@", str(budget))
            (stage / script).write_text(text)
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(f".{out.name}.partial")
        count = _write_zip(stage, partial)
        partial.replace(out)
    return Autograder(
        out,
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
