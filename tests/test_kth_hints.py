"""The DD2410 mistakes real students make each get their verdict and a hint that says what the
submission did, by both update rules (`--update-check full|geometry`), in results.json, the
report and `occugrid check`. Known submissions under tests/submissions/kth/."""

from __future__ import annotations

import csv
import io
import json
import shutil
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "kth"

# submission -> (grade by the full rule, grade by the geometry rule, the hint's words)
EXPECTED = {
    "percell_c": ("C", "C", None),
    "update_rows_bottom_to_top": (
        "E",
        "C",
        "Your update's rows are the map's rows y+height-1 .. y (here ",
    ),
    "update_rows_shifted": (
        "E",
        "C",
        "Your update's rows are the map's rows y+height .. y+1 (here ",
    ),
    "update_xy_swapped": ("E", "C", "Your update's data reads grid_map[y, x]: x and y are swapped"),
    "update_column_major": ("E", "C", "Your update's data is column-major (x in the outer loop"),
    "update_offsets_zero": ("E", "E", "Your update's x and y are 0, but its data is the map's "),
    "update_w_h": (
        "E",
        "E",
        "Your update sets update.h, update.w, which an OccupancyGridUpdate does not have: its "
        "fields are x, y, width, height and data. The course's message class accepts any "
        "attribute, so nothing failed, but width and height stayed 0 and 0: set update.width "
        "and update.height.",
    ),
    "update_data_2d_list": (
        "E",
        "E",
        "Your update's data is a 2-D list (",
    ),
    "update_data_2d_array": ("E", "E", "and its rows are the map's columns (one per x)"),
    "inflation_square": ("E", "E", "Your inflated map matches one made with a square"),
    "inflation_disc_small": ("E", "E", "Your inflated map matches a disc one cell too small"),
    "inflation_disc_large": ("E", "E", "Your inflated map matches a disc one cell too large"),
    "inflation_over_occupied": ("E", "E", "Your inflated map writes c-space over occupied cells"),
    "numpy1_names": ("C", "C", None),
    "numpy_testing_removed": ("F", "F", None),
}
DATA_ORDER = {"update_rows_bottom_to_top", "update_rows_shifted", "update_xy_swapped"}
DATA_ORDER |= {"update_column_major"}


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("bags") / "stage_4_short.bag"
    assert main(["sim", "kth", "--stage", "4", "--duration", "2", "--out", str(bag)]) == 0
    return bag


@pytest.fixture(scope="module")
def graded(short_bag: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The class graded once by each update rule: rule -> its --out folder."""
    folder = tmp_path_factory.mktemp("class")
    for name in EXPECTED:
        (folder / name).mkdir()
        shutil.copy(KNOWN / f"{name}.py", folder / name / "mapping.py")
    cache = tmp_path_factory.mktemp("cache")
    found = {}
    for rule in ("full", "geometry"):
        out = tmp_path_factory.mktemp(rule)
        args = ["grade-all", "kth", str(folder), "--out", str(out), "--bags", str(short_bag)]
        assert main([*args, "--update-check", rule, "--cache", str(cache), "--jobs", "2"]) == 0
        found[rule] = out
    return found


def _grades(out: Path) -> dict[str, str]:
    with (out / "grades.csv").open() as handle:
        return {row["student"]: row["grade"] for row in csv.DictReader(handle)}


def _outputs(results: dict) -> str:
    return "\n".join(t["output"] for t in results["tests"])


@pytest.mark.parametrize("rule", ["full", "geometry"])
def test_each_mistake_gets_its_grade_by_each_update_rule(graded: dict[str, Path], rule: str):
    column = 0 if rule == "full" else 1
    assert _grades(graded[rule]) == {name: v[column] for name, v in EXPECTED.items()}


@pytest.mark.parametrize("name", sorted(n for n, (_, _, hint) in EXPECTED.items() if hint))
def test_each_mistake_is_named_in_results_and_report(graded: dict[str, Path], name: str):
    results = json.loads((graded["full"] / name / "results.json").read_text())
    hint = EXPECTED[name][2]
    assert hint in _outputs(results)
    report = (graded["full"] / name / "report.html").read_text()
    assert hint.replace("'", "&#x27;") in report


def test_rows_shifted_hint_gives_the_rows_and_the_loop(graded: dict[str, Path]):
    results = json.loads((graded["full"] / "update_rows_shifted" / "results.json").read_text())
    updates = next(t for t in results["tests"] if t["name"].endswith("map updates (C)"))
    lines = updates["output"].splitlines()
    assert lines[0].startswith("scan 0: the update says ")
    assert lines[2] == (
        "Checked by the full rule: the data is the map inside the rectangle, row-major, after "
        "all of the scan's writes."
    )
    hint = next(line for line in lines if line.startswith("Your update's rows"))
    rows = hint.split("(here ")[1].split(")")[0]  # "H .. L; the rectangle's rows are L-1 .. H-1"
    mine, rectangle = rows.split("; the rectangle's rows are ")
    top, bottom = (int(v) for v in mine.split(" .. "))
    low, high = (int(v) for v in rectangle.split(" .. "))
    assert (top, bottom) == (high + 1, low + 1)
    assert hint.endswith(
        ": loop y from update.y to update.y + height - 1 and, inside it, x from update.x to "
        "update.x + width - 1, appending grid_map[x, y]."
    )


@pytest.mark.parametrize("name", sorted(DATA_ORDER))
def test_data_order_mistakes_are_told_they_pass_geometry_only(graded: dict[str, Path], name):
    for rule, other in (("full", "geometry"), ("geometry", "full")):
        results = json.loads((graded[rule] / name / "results.json").read_text())
        assert results["extra_data"]["update_check"] == rule
        told = (
            "Your updates pass the geometry rule (only x, y, width, height and the data's length "
            "are checked, and that the rectangle covers every cell the scan changed) but not the "
            "full rule (the data is the map inside the rectangle, row-major, after all of the "
            "scan's writes): scan 0: the update says "
        )
        assert told in _outputs(results), (name, rule, other)
        assert f"This grading used the {rule} rule." in _outputs(results)


def test_report_and_results_say_which_rule_graded(graded: dict[str, Path]):
    for rule in ("full", "geometry"):
        results = json.loads((graded[rule] / "percell_c" / "results.json").read_text())
        assert results["extra_data"]["update_check"] == rule
        assert "Your updates pass" not in _outputs(results)
        report = (graded[rule] / "percell_c" / "report.html").read_text()
        assert f"<p>Updates checked by the {rule} rule: " in report


def test_update_check_rejects_an_unknown_rule(capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["grade", "kth", "x.py", "--out", "o", "--update-check", "loose"])
    assert stopped.value.code == 2
    assert "invalid choice: 'loose' (choose from 'full', 'geometry')" in capsys.readouterr().err


def test_check_gives_the_update_hints_without_a_reference(short_bag: Path, tmp_path: Path):
    maps = tmp_path / "maps"
    assert main(["maps", "kth", "--bags", str(short_bag.parent), "--out", str(maps)]) == 0
    for name in ("update_w_h", "update_rows_bottom_to_top"):
        out = tmp_path / name
        args = ["check", "kth", "--solution", str(KNOWN / f"{name}.py"), "--out", str(out)]
        with redirect_stdout(io.StringIO()) as printed:
            assert main([*args, "--bags", str(short_bag), "--maps", str(maps)]) == 0
        text = printed.getvalue()
        assert "updates checked by the full rule" in text.splitlines()[0]
        assert f"  hint: {EXPECTED[name][2]}" in text, text


def test_numpy_1x_names_resolve_as_numpy_1x_meant_and_are_reported(graded: dict[str, Path]):
    results = json.loads((graded["full"] / "numpy1_names" / "results.json").read_text())
    assert results["extra_data"]["grade"] == "C"
    assert results["extra_data"]["numpy_1x_names"] == ["float_", "PINF", "int"]
    told = (
        "Your code uses names numpy 2 removed: np.float_ (as np.float64), np.PINF (as np.inf), "
        f"np.int (as int). The kit (numpy {np.__version__}) resolved them as numpy 1.x meant "
        "them; write the numpy 2 spelling to run anywhere."
    )
    assert told in results["output"].splitlines()
    assert told in (graded["full"] / "numpy1_names" / "report.html").read_text()
    plain = json.loads((graded["full"] / "percell_c" / "results.json").read_text())
    assert plain["extra_data"]["numpy_1x_names"] == []


def test_a_removed_numpy_testing_helper_is_named_with_the_kits_numpy(graded: dict[str, Path]):
    results = json.loads((graded["full"] / "numpy_testing_removed" / "results.json").read_text())
    assert (
        f"(numpy.testing.run_module_suite does not exist in numpy {np.__version__}, which the "
        "kit runs (code written for numpy 1.x may use names numpy 2 removed): use its numpy 2 "
        "replacement)"
    ) in _outputs(results)
