"""`occugrid run kth`: the course's runner end to end on a hand-made bag."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from occugrid.assignments.kth import run_kth
from occugrid.cli import main
from occugrid.errors import SubmissionError

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "reference_solution" / "kth" / "mapping.py"
PER_CELL = ROOT / "tests" / "submissions" / "kth" / "percell_c.py"


def test_reference_run_writes_maps_and_stats(tiny_bag: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["run", "kth", str(tiny_bag), "--solution", str(REFERENCE), "--out", str(out)]) == 0
    grid = np.load(out / "map.npy", allow_pickle=False)
    inflated = np.load(out / "inflated_map.npy", allow_pickle=False)
    assert grid.dtype == np.int8 and grid.shape == (300, 300)
    # Two scans (one skipped), 89 beams of 1 m from x = 0.03 and 0.06: the first and the last
    # beam coincide, so at most 88 distinct endpoints per scan.
    occupied = grid == -2
    assert 100 < occupied.sum() <= 176
    assert set(np.unique(grid)) == {-2, -1, 0}
    assert set(np.unique(inflated)) == {-128, -2, -1, 0}
    assert np.array_equal(inflated == -2, occupied)
    stats = json.loads((out / "stats.json").read_text())
    assert (stats["scans"], stats["skipped_scans"], stats["updates_with_data"]) == (2, 1, 2)
    assert stats["callback_seconds"] > 0 and stats["replay_seconds"] >= stats["callback_seconds"]
    printed = capsys.readouterr().out
    assert f"wrote {out / 'map.png'}" in printed
    assert "2 scans (1 skipped" in printed


def test_course_style_file_runs_unmodified_and_equals_reference(tiny_bag: Path) -> None:
    ref, cell = run_kth(tiny_bag, REFERENCE), run_kth(tiny_bag, PER_CELL)
    assert np.array_equal(ref.grid, cell.grid)
    assert cell.inflated is not None and ref.inflated is not None
    assert np.array_equal(ref.inflated, cell.inflated)


def test_template_gives_unknown_map_and_no_inflated_map(tiny_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["run", "kth", str(tiny_bag), "--out", str(out)]) == 0
    assert np.all(np.load(out / "map.npy") == -1)
    assert not (out / "inflated_map.png").exists()
    assert json.loads((out / "stats.json").read_text())["updates_with_data"] == 0


def test_e_class_gives_occupied_cells_only(tiny_bag: Path) -> None:
    e_occupied = run_kth(tiny_bag, REFERENCE, "MappingE").grid
    assert set(np.unique(e_occupied)) == {-2, -1}
    e_occupied = e_occupied == -2
    c_occupied = run_kth(tiny_bag, REFERENCE).grid == -2
    # The C map's second scan clears some of the first scan's endpoints; the E map keeps them.
    assert not np.any(c_occupied & ~e_occupied)
    assert e_occupied.sum() > c_occupied.sum()


def test_missing_class_is_a_submission_error(tiny_bag: Path, tmp_path: Path) -> None:
    solution = tmp_path / "mapping.py"
    solution.write_text("class Mapper:\n    pass\n")
    with pytest.raises(SubmissionError, match="no class Mapping"):
        run_kth(tiny_bag, solution)


def test_wrong_return_shape_names_the_scan(tiny_bag: Path, tmp_path: Path) -> None:
    solution = tmp_path / "mapping.py"
    solution.write_text(
        "class Mapping:\n"
        "    def __init__(self, *args, **kwargs):\n        pass\n"
        "    def update_map(self, grid_map, pose, scan):\n        return grid_map\n"
    )
    with pytest.raises(SubmissionError, match="must return \\(grid_map, update\\); on scan 0"):
        run_kth(tiny_bag, solution)


def test_syntax_error_names_file_and_line(tiny_bag: Path, tmp_path: Path) -> None:
    solution = tmp_path / "mapping.py"
    solution.write_text("class Mapping:\n    def broken(:\n")
    with pytest.raises(SubmissionError, match=r"mapping\.py:2: syntax error"):
        run_kth(tiny_bag, solution)
