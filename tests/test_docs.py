"""The docs say what the kit does: every `sh` block of README.md and docs/ runs as written (the
students' guide inside a freshly released bundle, the others in a copy of the checkout's layout),
the pictures are what those commands draw, every `occugrid` command line of the docs parses with
the real command line, and `occugrid --help` lists every command.

Blocks fenced as `console` are shown, not run: installs, the whole test suite, real-scale runs.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from occugrid.cli import COMMANDS, build_parser, main
from occugrid.render import load_png
from tests.real_data import real_data

ROOT = Path(__file__).resolve().parents[1]
DOCS = {
    "README.md": "checkout",
    "docs/instructors.md": "checkout",
    "docs/students.md": "bundle",
    "docs/students_berkeley.md": "bundle",
    "docs/students_berkeley_ros2.md": "bundle",
}
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)
CHECKOUT_DIRS = ("bags", "correct_maps", "reference_solution", "student_template", "tests")


def blocks(doc: str, language: str | None = None) -> list[str]:
    found = FENCE.findall((ROOT / doc).read_text())
    return [body for lang, body in found if language is None or lang == language]


def _shim(folder: Path, kit: Path) -> dict[str, str]:
    """An environment whose `occugrid` is `python -m occugrid` of the kit at `kit`."""
    bin_dir = folder / "bin"
    bin_dir.mkdir()
    shim = bin_dir / "occugrid"
    shim.write_text(f'#!/bin/sh\nexec {shlex.quote(sys.executable)} -m occugrid "$@"\n')
    shim.chmod(0o755)
    env = {k: v for k, v in os.environ.items() if k != "OCCUGRID_ROOT"}
    return env | {"PATH": f"{bin_dir}:{env['PATH']}", "PYTHONPATH": str(kit)}


def _run_blocks(doc: str, cwd: Path, env: dict[str, str]) -> None:
    runnable = blocks(doc, "sh")
    assert runnable, f"{doc} has no sh block to run"
    for block in runnable:
        done = subprocess.run(
            ["bash", "-euo", "pipefail", "-c", block],
            cwd=cwd,
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0, f"{doc}:\n{block}\n{done.stdout[-2000:]}{done.stderr[-2000:]}"


@pytest.fixture(scope="module")
def checkout_view(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """An empty working folder that sees the checkout's data folders (outputs stay in it)."""
    work = tmp_path_factory.mktemp("checkout")
    for name in CHECKOUT_DIRS:
        (work / name).symlink_to(ROOT / name)
    return work, _shim(tmp_path_factory.mktemp("shim"), ROOT)


def test_readme_commands_draw_the_readme_pictures(checkout_view) -> None:
    work, env = checkout_view
    _run_blocks("README.md", work, env)
    images = ROOT / "docs" / "images"
    for made, committed in (
        ("out/stage_4/map.png", "stage_4_map.png"),
        ("out/e_only/stage_4/map_diff.png", "stage_4_e_only_map_diff.png"),
        ("out/e_only/stage_4/map.png", "stage_4_e_only_map.png"),
    ):
        assert np.array_equal(load_png(work / made), load_png(images / committed)), committed


def test_instructors_quick_tour_runs(checkout_view) -> None:
    work, env = checkout_view
    _run_blocks("docs/instructors.md", work, env)
    with (work / "tour" / "graded" / "grades.csv").open() as handle:
        rows = [line.split(",")[:2] for line in handle.read().splitlines()]
    assert rows == [["student", "grade"], ["alice", "F"], ["bob", "E"]]
    assert (work / "tour" / "dd2410-mapping" / "student_template" / "kth" / "mapping.py").is_file()
    assert (work / "tour" / "autograder.zip").is_file()
    carol = json.loads((work / "tour" / "berkeley_carol" / "results.json").read_text())
    assert carol["extra_data"]["checkpoints"] == {"1": True, "2": False}
    assert carol["extra_data"]["bags"] == {"drive_8812": "fail"}
    failed = [t["name"] for t in carol["tests"] if t["status"] == "failed"]
    assert failed == [
        "Checkpoint 2: one ray at 45 degrees",
        "Checkpoint 2: a rotated robot away from the origin",
        "Checkpoint 2: drive_8812: map within tolerance",
    ]
    package = work / "tour" / "c106a-lab6" / "student_template" / "berkeley" / "mapping"
    assert (package / "src" / "occupancy_grid_2d.py").is_file()
    ros2 = work / "tour" / "c106a-lab6-ros2" / "student_template" / "berkeley_ros2" / "mapping"
    assert (ros2 / "mapping" / "occupancy_grid_2d.py").is_file()
    assert (work / "tour" / "c106a-lab6-ros2" / "README.md").read_text() == (
        ROOT / "docs" / "students_berkeley_ros2.md"
    ).read_text()
    assert (work / "tour" / "autograder_berkeley.zip").is_file()


@pytest.mark.slow
def test_the_documented_commands_remake_the_intel_map_from_the_real_log(tmp_path: Path) -> None:
    """The instructors' guide's console block that maps the Intel log (shown, not run with the
    others: it needs the log in ../shared and about a minute) draws docs/images'
    intel_berkeley_map.png pixel for pixel."""
    shared = real_data("carmen", "intel.clf.bz2").parents[3]
    (shown,) = [b for b in blocks("docs/instructors.md", "console") if "out/intel random" in b]
    work = tmp_path / "checkout"
    work.mkdir()
    (tmp_path / "shared").symlink_to(shared)  # the block's ../shared/data/real
    for name in CHECKOUT_DIRS:
        (work / name).symlink_to(ROOT / name)
    done = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", shown],
        cwd=work,
        env=_shim(tmp_path, ROOT),
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, f"{shown}\n{done.stdout[-2000:]}{done.stderr[-2000:]}"
    assert "13631 scans over 2691.3 s, 508.4 m of odometry" in done.stdout
    assert "out/intel.bag: 13631 scans, " in done.stdout
    made = load_png(work / "out" / "intel" / "map.png")
    assert made.shape == (505, 505, 3)
    assert np.array_equal(made, load_png(ROOT / "docs" / "images" / "intel_berkeley_map.png"))


def test_students_quick_start_runs_in_a_released_bundle(tmp_path: Path) -> None:
    bundle = tmp_path / "bundle"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["release", "kth", "--out", str(bundle)]) == 0
    _run_blocks("docs/students.md", bundle, _shim(tmp_path, bundle))
    assert (bundle / "out" / "stage_1" / "map.png").is_file()
    assert sorted(p.name for p in (bundle / "check").iterdir()) == [
        "report.html",
        "stage_1",
        "stage_2",
        "stage_3",
        "stage_4",
        "viewers",  # one replay viewer per stage
    ]


def test_berkeley_students_quick_start_runs_in_a_released_bundle(tmp_path: Path) -> None:
    bundle = tmp_path / "bundle"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["release", "berkeley", "--out", str(bundle)]) == 0
    _run_blocks("docs/students_berkeley.md", bundle, _shim(tmp_path, bundle))
    # the template stops at its LoadParameters TODOs, as the guide says: a log, no map
    log = (bundle / "out" / "lab_room_nodrift" / "node.log").read_text()
    assert "TODO not filled in yet: LoadParameters: topics" in log
    assert not (bundle / "out" / "lab_room_nodrift" / "map.npy").exists()
    assert sorted(p.name for p in (bundle / "check").iterdir()) == ["report.html"]


def test_berkeley_ros2_students_quick_start_runs_in_a_released_bundle(tmp_path: Path) -> None:
    bundle = tmp_path / "bundle"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["release", "berkeley_ros2", "--out", str(bundle)]) == 0
    _run_blocks("docs/students_berkeley_ros2.md", bundle, _shim(tmp_path, bundle))
    # the template runs to the end on its placeholders, as the guide says: a 1 x 1 map, no scan
    out = bundle / "out" / "lab_room_nodrift"
    log = (out / "node.log").read_text()
    assert "TODO not filled in yet: load_parameters: topics" in log
    assert log.count("which the node never declares: rclpy ignores it") == 10
    assert np.load(out / "map.npy", allow_pickle=False).shape == (1, 1)
    assert json.loads((out / "stats.json").read_text())["scans"] == 0
    drives = ["lab_room", "lab_room_lds02_mcap", "lab_room_mcap", "lab_room_nodrift"]
    assert sorted(p.name for p in (bundle / "check").iterdir()) == [*drives, "report.html"]
    assert "ROS 2 form" in (bundle / "check" / "report.html").read_text()


def test_berkeley_students_pictures_are_what_the_check_draws(tmp_path: Path) -> None:
    # the guide's pictures: the committed correct map, and `occugrid check berkeley` of the
    # node that ignores the pose (tests/submissions/berkeley/bug_pose_ignored.py)
    images = ROOT / "docs" / "images"
    nodrift = ROOT / "correct_maps" / "berkeley" / "lab_room_nodrift"
    assert np.array_equal(
        load_png(images / "berkeley_lab_room_nodrift_map.png"), load_png(nodrift / "map.png")
    )
    solution = ROOT / "tests" / "submissions" / "berkeley" / "bug_pose_ignored.py"
    args = ["check", "berkeley", "--solution", str(solution), "--out", str(tmp_path)]
    args += ["--bags", str(ROOT / "bags" / "berkeley" / "lab_room_nodrift.bag")]
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(args) == 0
    for made, committed in (
        ("map.png", "berkeley_pose_ignored_map.png"),
        ("map_diff.png", "berkeley_pose_ignored_map_diff.png"),
    ):
        made_rgb = load_png(tmp_path / "lab_room_nodrift" / made)
        assert np.array_equal(made_rgb, load_png(images / committed)), committed


def test_pictures_the_docs_show_exist() -> None:
    for doc in DOCS:
        text = (ROOT / doc).read_text()
        for src in re.findall(r'<img src="([^"]+)"', text):
            assert (ROOT / Path(doc).parent / src).is_file(), (doc, src)


def _occugrid_lines(block: str) -> list[list[str]]:
    """The argument lists of every `occugrid ...` command in a shell block."""
    found = []
    for line in block.splitlines():
        for command in re.split(r"&&|;|\|", line.split(" #")[0]):
            words = shlex.split(command)
            if words and (words[0] == "occugrid" or words[0].endswith("/occugrid")):
                found.append(words[1:])
    return found


@pytest.mark.parametrize("doc", sorted(DOCS))
def test_every_documented_command_line_parses(doc: str) -> None:
    parser = build_parser()
    shown = blocks(doc, "sh") + blocks(doc, "console")
    commands = [args for block in shown for args in _occugrid_lines(block)]
    assert commands, doc
    for args in commands:
        with contextlib.redirect_stderr(io.StringIO()) as err:
            try:
                parser.parse_args(args)
            except SystemExit:
                pytest.fail(f"{doc}: occugrid {shlex.join(args)}: {err.getvalue()}")


def test_help_lists_every_command(capsys) -> None:
    modules = sorted(
        # a command named by a Python keyword lives in NAME_.py (import_.py)
        p.stem.rstrip("_").replace("_", "-")
        for p in (ROOT / "occugrid" / "commands").glob("*.py")
    )
    modules.remove("--init")
    assert sorted(COMMANDS) == modules
    with pytest.raises(SystemExit) as exit_status:
        main(["--help"])
    assert exit_status.value.code == 0
    listed = capsys.readouterr().out
    for name in COMMANDS:
        assert re.search(rf"^    {re.escape(name)}\s", listed, re.MULTILINE), name
