"""The Berkeley self-check: known submissions get the grader's verdicts test by test from the
shipped correct maps alone (no reference in the kit), the diff image shows exactly the voxels the
grader counts, and missing correct maps are a one-line error."""

from __future__ import annotations

import io
import shutil
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from test_grade_berkeley import EXPECTED, HINTS, key

from grader.berkeley.check import ADVICE_MARK, ShippedMaps, check_berkeley
from grader.berkeley.grade import BagResult, BerkeleyInputs
from grader.berkeley.hints import MISTAKES
from grader.berkeley.scenarios import SCENARIOS
from grader.report import DIFF_EXTRA, DIFF_MISSING
from occugrid.cli import main
from occugrid.render import load_png

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "berkeley"
TEMPLATE = ROOT / "student_template" / "berkeley" / "mapping"
REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"
BAG = "lab_short"


@pytest.fixture(scope="module")
def kit(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A kit root as a student has it: the template, a public bag (the grader test's ten seconds
    of the lab room) and its correct maps made by the instructor's `occugrid maps berkeley`; no
    reference solution."""
    root = tmp_path_factory.mktemp("kit")
    bags = root / "bags" / "berkeley"
    bags.mkdir(parents=True)
    bag = bags / f"{BAG}.bag"
    assert main(["sim", "berkeley", "--duration", "10", "--out", str(bag)]) == 0
    maps = root / "correct_maps" / "berkeley"
    with redirect_stdout(io.StringIO()):
        assert main(["maps", "berkeley", "--bags", str(bags), "--out", str(maps)]) == 0
    shutil.copytree(TEMPLATE, root / "student_template" / "berkeley" / "mapping")
    return root


def _solution(name: str) -> Path:
    return {"reference": REFERENCE, "template": TEMPLATE}.get(name, KNOWN / f"{name}.py")


@pytest.fixture(scope="module")
def checked(kit: Path, tmp_path_factory: pytest.TempPathFactory, request) -> dict:
    """Each known submission checked once through the command: (its --out, what it printed)."""
    mp = pytest.MonkeyPatch()
    request.addfinalizer(mp.undo)
    mp.setenv("OCCUGRID_ROOT", str(kit))
    found = {}
    for name in EXPECTED:
        out = tmp_path_factory.mktemp(name)
        args = ["check", "berkeley", "--out", str(out), "--solution", str(_solution(name))]
        with redirect_stdout(io.StringIO()) as printed:
            assert main(args) == 0
        found[name] = (out, printed.getvalue())
    return found


def _failed(printed: str) -> set[str]:
    """The keys (as test_grade_berkeley names them) of the tests the check printed FAILED."""
    failed = set()
    checkpoint = ""
    for line in printed.splitlines():
        if line.startswith("Checkpoint "):
            checkpoint = line.split(":")[0]
        elif line.startswith("  FAILED  "):
            name = line.removeprefix("  FAILED  ").removesuffix(ADVICE_MARK)
            failed.add(key(f"{checkpoint}: {name}"))
    return failed


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_known_submissions_fail_exactly_the_tests_the_grader_fails(checked, name: str) -> None:
    one, two, failing, hint, _ = EXPECTED[name]
    out, printed = checked[name]
    assert _failed(printed) == failing
    verdict = {True: "passed", False: "not passed"}
    assert (
        f"On these bags: checkpoint 1 {verdict[one]}, checkpoint 2 {verdict[two]} "
        "(the course's grade also counts its hidden bags)"
    ) in printed
    if hint is not None:
        assert hint in printed
    assert (out / "report.html").is_file()


def _hints(printed: str) -> list[str]:
    lines = printed.splitlines()
    return [line.removeprefix("hint: ") for line in lines if line.startswith("hint: ")]


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_check_gives_the_graders_hints_from_the_shipped_maps(checked, name: str) -> None:
    hints, expected = _hints(checked[name][1]), HINTS.get(name, [])
    assert len(hints) == len(expected)
    assert all(hint.startswith(start) for hint, start in zip(hints, expected, strict=True))


def test_a_mistake_is_named_from_its_maps_alone(kit: Path, tmp_path: Path) -> None:
    maps = tmp_path / "maps"
    shutil.copytree(kit / "correct_maps" / "berkeley", maps)
    bag = kit / "bags" / "berkeley" / f"{BAG}.bag"
    swapped = KNOWN / "bug_sin_cos_swapped.py"
    assert check_berkeley(swapped, [bag], maps).hints == [MISTAKES["SinCosSwapped"]]
    # without the mistakes' maps (a bundle of an older kit) the same failures, and no name
    shutil.rmtree(maps / "mistakes")
    grade = check_berkeley(swapped, [bag], maps)
    assert grade.hints == []
    assert grade.checkpoints == {"1": True, "2": False}


def test_repeated_failure_is_printed_once(checked) -> None:
    # the template's node crashes the same way in all ten runs of checkpoint 2: the eight
    # scans and the bag say it alike (once in full), the downsampling run in its own words
    printed = checked["template"][1]
    assert printed.count("(the same as above)") == 8
    assert printed.count("fill the TODOs in LoadParameters") == 2


def test_diff_image_marks_the_voxels_off_by_more_than_one_step(kit: Path, tmp_path: Path) -> None:
    bag = kit / "bags" / "berkeley" / f"{BAG}.bag"
    maps = kit / "correct_maps" / "berkeley"
    grade = check_berkeley(KNOWN / "bug_pose_ignored.py", [bag], maps)
    (result,) = grade.of(BagResult)
    assert not result.passed and result.beyond_step > 20
    main_args = ["check", "berkeley", "--solution", str(KNOWN / "bug_pose_ignored.py")]
    main_args += ["--bags", str(bag), "--maps", str(maps), "--out", str(tmp_path)]
    with redirect_stdout(io.StringIO()):
        assert main(main_args) == 0
    diff = load_png(tmp_path / BAG / "map_diff.png")
    assert diff.shape == (300, 300, 3)  # 25 voxels of 12 pixels
    voxels = diff[6::12, 6::12]  # the centre pixel of each voxel
    off = np.all(voxels == DIFF_EXTRA, axis=-1) | np.all(voxels == DIFF_MISSING, axis=-1)
    assert int(off.sum()) == result.beyond_step
    assert load_png(tmp_path / BAG / "map.png").shape[2] == 3


def test_shipped_scenario_maps_stand_for_every_targeted_scan_of_the_grader() -> None:
    # (that they equal the reference's sandboxed runs shows in the reference's check above:
    # every scan within 1e-9); the saturation scan's map is clamped at both thresholds
    shipped = ShippedMaps(ROOT / "correct_maps" / "berkeley", [])
    specs = BerkeleyInputs().scenario_specs()
    assert [s.name for s in specs] == [s.name for s in SCENARIOS]
    runs = shipped.runs(specs)
    assert runs["saturation"].grid is not None
    assert float(runs["saturation"].grid.max()) == pytest.approx(np.log(0.97 / 0.03), abs=1e-12)
    assert float(runs["saturation"].grid.min()) == pytest.approx(np.log(0.03 / 0.97), abs=1e-12)


def test_missing_scenario_maps_is_a_one_line_error(kit: Path, tmp_path: Path, capsys) -> None:
    maps = tmp_path / "maps"
    shutil.copytree(kit / "correct_maps" / "berkeley", maps)
    (maps / "scenarios" / "saturation.npy").unlink()
    args = ["check", "berkeley", "--bags", str(kit / "bags" / "berkeley"), "--maps", str(maps)]
    assert main([*args, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("occugrid: error: ")
    assert "saturation.npy: missing; the correct map of the targeted scan saturation" in err
    assert err.count("\n") == 1


def test_check_speaks_of_the_correct_maps_not_of_a_reference(checked) -> None:
    out, printed = checked["perray_walk"]
    assert "differ from the correct map's by more than one update step" in printed
    assert "reference" not in printed.replace("reference_solution", "")
    report = (out / "report.html").read_text()
    assert "<h1>Berkeley lab 6: self-check</h1>" in report
    assert 'alt="correct map"' in report and 'alt="reference"' not in report
