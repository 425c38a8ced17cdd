"""Hidden stages: fresh worlds and seeds with correct maps; graded, their tests stay hidden."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from occugrid import bags
from occugrid.cli import main
from occugrid.render import load_kth_map

ROOT = Path(__file__).resolve().parents[1]


def test_hidden_stages_are_new_worlds_with_maps_and_grade_hidden(tmp_path: Path, capsys) -> None:
    hidden = tmp_path / "hidden"
    args = ["sim", "kth", "--hidden", "2", "--seed", "77", "--duration", "3", "--out", str(hidden)]
    assert main(args) == 0
    assert "hidden stages from seed 77" in capsys.readouterr().out
    assert sorted(p.name for p in hidden.glob("*.bag")) == ["hidden_1.bag", "hidden_2.bag"]
    maps = [load_kth_map(hidden / "correct_maps" / f"hidden_{k}" / "e_map.png") for k in (1, 2)]
    public = load_kth_map(ROOT / "correct_maps" / "kth" / "stage_4" / "e_map.png")
    assert not np.array_equal(maps[0] == -2, maps[1] == -2)
    assert not np.array_equal(maps[0] == -2, public == -2)
    assert bags.topics(hidden / "hidden_1.bag")["/scan"] == "sensor_msgs/msg/LaserScan"

    out = tmp_path / "graded"
    e_only = ROOT / "tests" / "submissions" / "kth" / "e_only.py"
    public_bag = tmp_path / "stage_1.bag"
    assert main(["sim", "kth", "--stage", "1", "--duration", "3", "--out", str(public_bag)]) == 0
    grade = ["grade", "kth", str(e_only), "--out", str(out), "--bags", str(public_bag)]
    assert main([*grade, "--hidden", str(hidden)]) == 0
    results = json.loads((out / "results.json").read_text())
    visibility = {t["name"].split(":")[0]: t["visibility"] for t in results["tests"]}
    assert visibility == {
        "stage_1": "visible",
        "hidden_1": "after_published",
        "hidden_2": "after_published",
    }
    assert results["extra_data"]["grade"] == "E"
    assert "hidden_1: hidden bag" in results["output"]


def test_hidden_needs_an_empty_folder(tmp_path: Path, capsys) -> None:
    (tmp_path / "old.bag").write_text("x")
    assert main(["sim", "kth", "--hidden", "1", "--out", str(tmp_path)]) == 2
    assert "exists and is not empty" in capsys.readouterr().err


def test_hidden_berkeley_drives_are_the_single_recordings_of_their_seeds(
    tmp_path: Path, capsys
) -> None:
    hidden = tmp_path / "hidden"
    args = ["sim", "berkeley", "--hidden", "2", "--seed", "41", "--duration", "2"]
    assert main([*args, "--out", str(hidden)]) == 0
    printed = capsys.readouterr().out
    assert "hidden drives from seed 41 (keep it to remake them)" in printed
    assert "hidden_1.bag (lab_room, seed 42, 2.0 s, drift 1" in printed
    assert "hidden_2.bag (lab_room, seed 43, 2.0 s, drift 1" in printed
    assert sorted(p.name for p in hidden.iterdir()) == ["hidden_1.bag", "hidden_2.bag"]
    single = tmp_path / "seed_43.bag"
    assert main(["sim", "berkeley", "--seed", "43", "--duration", "2", "--out", str(single)]) == 0
    assert (hidden / "hidden_2.bag").read_bytes() == single.read_bytes()
    assert (hidden / "hidden_1.bag").read_bytes() != single.read_bytes()


def test_hidden_berkeley_drives_need_an_empty_folder_and_no_all(tmp_path: Path, capsys) -> None:
    (tmp_path / "old.bag").write_text("x")
    assert main(["sim", "berkeley", "--hidden", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "exists and is not empty; choose a new folder for hidden drives" in err
    assert main(["sim", "berkeley", "--hidden", "1", "--all", "--out", str(tmp_path / "n")]) == 2
    assert "--hidden fresh ones: give one of them" in capsys.readouterr().err
