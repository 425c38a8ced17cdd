"""The committed correct maps: the reference regenerates them exactly, and they are consistent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grader.kth.grade import MISTAKES
from occugrid.cli import main
from occugrid.render import load_kth_map, save_kth_map

ROOT = Path(__file__).resolve().parents[1]
MAPS = ROOT / "correct_maps" / "kth"
STAGES = [f"stage_{n}" for n in (1, 2, 3, 4)]


def test_regenerating_reproduces_the_committed_maps(capsys) -> None:
    assert main(["maps", "kth", "--check"]) == 0
    lines = capsys.readouterr().out.splitlines()
    # per bag: the three correct maps, the replay (the correct map's per-scan changes) and the
    # map of each known mistake (what check compares)
    assert len(lines) == 4 * (4 + len(MISTAKES))
    assert f"{MAPS / 'stage_4' / 'replay.npz'}: same" in lines
    assert all(line.endswith(": same") for line in lines)
    assert f"{MAPS / 'stage_3' / 'mistakes' / 'SquareInflation.png'}: same" in lines


def test_check_reports_a_changed_map(tmp_path: Path, capsys) -> None:
    out = tmp_path / "maps"
    for stage in STAGES:
        (out / stage).mkdir(parents=True)
        for name in ("e_map.png", "c_map.png", "c_inflated_map.png"):
            (out / stage / name).write_bytes((MAPS / stage / name).read_bytes())
    grid = load_kth_map(out / "stage_2" / "c_map.png")
    grid[150, 150:153] = 127  # no cell value: drawn blue, unlike anything the reference draws
    save_kth_map(grid, out / "stage_2" / "c_map.png")
    assert main(["maps", "kth", "--check", "--out", str(out)]) == 1
    assert f"{out / 'stage_2' / 'c_map.png'}: 3 pixels differ" in capsys.readouterr().out


@pytest.mark.parametrize("stage", STAGES)
def test_maps_are_consistent(stage: str) -> None:
    e_map = load_kth_map(MAPS / stage / "e_map.png")
    c_map = load_kth_map(MAPS / stage / "c_map.png")
    inflated = load_kth_map(MAPS / stage / "c_inflated_map.png")
    assert set(np.unique(e_map)) == {-2, -1}
    assert set(np.unique(c_map)) == {-2, -1, 0}
    assert set(np.unique(inflated)) == {-128, -2, -1, 0}
    # Every cell the C map calls occupied was some scan's endpoint, so the E map has it too.
    assert not np.any((c_map == -2) & (e_map != -2))
    # Inflation keeps the occupied cells and only turns others into c-space.
    assert np.array_equal(inflated == -2, c_map == -2)
    changed = inflated != c_map
    assert np.all(inflated[changed] == -128)
