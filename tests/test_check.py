"""The student's self-check: known submissions get the grader's verdicts from the correct maps
alone, the diff images show exactly where a map differs, and no reference solution is needed."""

from __future__ import annotations

import io
import shutil
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from grader.kth.check import correct_capture, load_correct_maps
from grader.kth.compare import occupied_mask
from grader.kth.grade import MISTAKES
from occugrid.cli import main
from occugrid.grid import KTH_CELLS
from occugrid.render import DIFF_EXTRA, DIFF_MISSING, kth_diff_rgb, load_kth_map, load_png

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "kth"
TEMPLATE = ROOT / "student_template" / "kth" / "mapping.py"
BAG = "stage_4_short"

# submission -> (verdict, a line the check must print); the grader's verdicts (test_grade_kth)
EXPECTED = {
    "percell_c": ("C", "map updates (C)          passed  all 18 updates correct"),
    "e_only": ("E", "hint: Your map has no free space."),
    "stale_update": ("E", "map updates (C)          failed  scan 0: the update says -1 at cell ("),
    "round_instead_of_int": ("F", "occupied cells (E)       failed"),
    # named from the maps `occugrid maps kth` ships beside the correct ones
    "yaw_ignored": ("F", "hint: Your map matches a solution that leaves out the robot's yaw"),
    "strict_inflation": ("E", "hint: Your inflated map matches one made with a strict disc"),
    "inflation_square": ("E", "hint: Your inflated map matches one made with a square"),
    "update_rows_bottom_to_top": ("E", "hint: Your update's rows are the map's rows y+height-1"),
}


@pytest.fixture(scope="module")
def kit(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A kit root without a reference solution: a short public bag, its correct maps (made by
    the instructor's `occugrid maps`), the template."""
    root = tmp_path_factory.mktemp("kit")
    (root / "bags" / "kth").mkdir(parents=True)
    bag = root / "bags" / "kth" / f"{BAG}.bag"
    assert main(["sim", "kth", "--stage", "4", "--duration", "2", "--out", str(bag)]) == 0
    maps = root / "correct_maps" / "kth"
    assert main(["maps", "kth", "--bags", str(bag.parent), "--out", str(maps)]) == 0
    (root / "student_template" / "kth").mkdir(parents=True)
    shutil.copy(TEMPLATE, root / "student_template" / "kth" / "mapping.py")
    return root


@pytest.fixture(scope="module")
def checked(kit: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, str]]:
    """Each known submission checked once: its --out folder and what the check printed."""
    found = {}
    bags = ["--bags", str(kit / "bags" / "kth"), "--maps", str(kit / "correct_maps" / "kth")]
    for name in EXPECTED:
        out = tmp_path_factory.mktemp(name)
        args = ["check", "kth", "--out", str(out), "--solution", str(KNOWN / f"{name}.py")]
        with redirect_stdout(io.StringIO()) as printed:
            assert main([*args, *bags]) == 0
        found[name] = (out, printed.getvalue())
    return found


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_known_submissions_get_the_graders_verdict(checked, name: str) -> None:
    verdict, line = EXPECTED[name]
    out, printed = checked[name]
    assert f"\n{BAG}: {verdict}\n" in printed
    assert line in printed
    assert f"Grade on these bags: {verdict} (" in printed
    report = (out / "report.html").read_text()
    assert "DD2410 Mapping: self-check" in report
    assert f"Grade {verdict}" in report


def test_round_names_the_first_scan_with_a_wrong_occupied_cell(checked) -> None:
    _, printed = checked["round_instead_of_int"]
    occupied = next(line for line in printed.splitlines() if "occupied cells (E)" in line)
    assert occupied.endswith("(first wrong after scan 0)")


def test_diff_image_of_an_e_solution_is_the_e_map_against_the_c_map(kit: Path, checked) -> None:
    # an exact E solution's final map is the E map, so its map diff is exactly this image
    out, _ = checked["e_only"]
    maps = kit / "correct_maps" / "kth" / BAG
    expected = kth_diff_rgb(load_kth_map(maps / "e_map.png"), load_kth_map(maps / "c_map.png"))
    assert np.array_equal(load_png(out / BAG / "map_diff.png"), expected)
    occupied_diff = load_png(out / BAG / "occupied_diff.png")
    assert not np.all(occupied_diff == DIFF_MISSING, axis=-1).any()
    assert not np.all(occupied_diff == DIFF_EXTRA, axis=-1).any()
    assert sorted(p.name for p in (out / BAG).iterdir()) == [
        "inflated_diff.png",
        "inflated_map.png",
        "map.png",
        "map_diff.png",
        "occupied_diff.png",
    ]


def test_template_check_needs_no_reference_solution(kit: Path, tmp_path: Path, monkeypatch, capsys):
    assert not (kit / "reference_solution").exists()
    monkeypatch.setenv("OCCUGRID_ROOT", str(kit))
    monkeypatch.chdir(tmp_path)
    assert main(["check", "kth"]) == 0
    printed = capsys.readouterr().out
    maps = load_correct_maps(kit / "correct_maps" / "kth" / BAG)
    expected = int(np.count_nonzero(maps.e_map == KTH_CELLS.occupied))
    assert f"{expected} occupied cells expected; {expected} missing, 0 extra" in printed
    assert f"{BAG}: F" in printed
    # the default --out is ./check; the template's map is all unknown
    assert np.all(load_kth_map(tmp_path / "check" / BAG / "map.png") == KTH_CELLS.unknown)


def test_correct_capture_holds_every_occupied_cell_of_the_e_map(kit: Path) -> None:
    maps = load_correct_maps(kit / "correct_maps" / "kth" / BAG)
    right = correct_capture(maps, scans=18)
    assert right.scans == 18
    mask = occupied_mask(right)
    assert np.array_equal(mask, (maps.e_map == KTH_CELLS.occupied) | (maps.c_map == -2))
    assert right.occupied_writes.part(0).size == int(mask.sum())
    assert right.occupied_writes.part(17).size == 0


def test_missing_correct_maps_is_a_one_line_error(kit: Path, tmp_path: Path, capsys) -> None:
    bags = ["--bags", str(kit / "bags" / "kth"), "--maps", str(tmp_path / "none")]
    assert main(["check", "kth", "--out", str(tmp_path), *bags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("occugrid: error: ")
    assert "e_map.png: missing" in err
    assert err.count("\n") == 1


def test_maps_ship_the_map_of_each_known_mistake_and_no_code(kit: Path) -> None:
    folder = kit / "correct_maps" / "kth" / BAG
    assert sorted(p.name for p in (folder / "mistakes").iterdir()) == sorted(
        f"{name}.png" for name in MISTAKES
    )
    yaw = load_kth_map(folder / "mistakes" / "YawIgnored.png")
    assert set(np.unique(yaw).tolist()) == {KTH_CELLS.occupied, KTH_CELLS.unknown}
    strict = load_kth_map(folder / "mistakes" / "StrictInflation.png")
    inflated = load_kth_map(folder / "c_inflated_map.png")
    assert 0 < np.count_nonzero(strict != inflated) < np.count_nonzero(inflated == -128)


def test_check_without_shipped_mistake_maps_gives_the_verdict_without_their_hints(
    kit: Path, tmp_path: Path
) -> None:
    maps = tmp_path / "maps"
    shutil.copytree(kit / "correct_maps" / "kth", maps)
    shutil.rmtree(maps / BAG / "mistakes")
    args = ["check", "kth", "--solution", str(KNOWN / "strict_inflation.py")]
    args += ["--bags", str(kit / "bags" / "kth"), "--maps", str(maps), "--out", str(tmp_path)]
    with redirect_stdout(io.StringIO()) as printed:
        assert main(args) == 0
    assert f"\n{BAG}: E\n" in printed.getvalue()
    assert "strict disc" not in printed.getvalue()
