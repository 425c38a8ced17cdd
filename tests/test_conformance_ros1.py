"""Every ROS 1 submission the kit knows gives the same map under Debian's real ROS 1 (roscore,
roslaunch of the package's demo.launch, a lock-step rosbag player) as through `occugrid run
berkeley`, on the same bags and overrides (the harness: tests/conformance/harness.py; what was
found and how it was settled: docs/conformance-ros1.md).

The bags are cut so that the slowest known submission (a per-ray Python walk) still runs every
case: the first 5 scans of lab_room.bag (360 rays each, random_downsample 1.0 as the grader
runs the bags) and checkpoint 2's eight scenarios one after the other in one bag, with the
grader's overrides; the reference besides on checkpoint 1's bag with every arg overridden, on
the downsampling scenario (the same seed on both sides) and with a parameter left out of the
launch file. Then small nodes each using one piece of the ROS 1 API real students use
(tests/conformance/api/) print the same under both. Skipped, with the reason, where Debian's
ROS 1 is not installed (.ci/run installs it).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conformance.harness import (
    HarnessError,
    KitRun,
    RealRun,
    Roscore,
    api_lines,
    api_package,
    compare_maps,
    crop_bag,
    log_records,
    run_kit,
    run_real,
    unavailable,
    write_scenario_medley,
)

from grader.berkeley import scenarios
from occugrid.assignments.berkeley import template_package

pytestmark = pytest.mark.conformance

ROOT = Path(__file__).resolve().parents[1]
SUBMISSIONS = ROOT / "tests" / "submissions" / "berkeley"
REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"
LAB_ROOM = ROOT / "bags" / "berkeley" / "lab_room.bag"
LAB_ROOM_SCANS = 5
BAG_OVERRIDES = {"random_downsample": "1.0"}  # the grader's bag runs (grader.berkeley)

# The ROS 1 submissions the kit knows: the reference, the template, every fixture.
KNOWN = {
    "reference": REFERENCE,
    "template": None,
    **{p.stem: p for p in sorted(SUBMISSIONS.glob("*.py"))},
}
# The template's LoadParameters is the lab's stub: it never reads the topics, so
# RegisterCallbacks fails on a missing attribute and the node exits, on both sides alike.
TEMPLATE_FAILURE = "AttributeError: 'OccupancyGrid2d' object has no attribute '_sensor_topic'"
# numpy.testing.Tester is in Debian's numpy 1.24 (removed in 1.25), not in the kit's numpy 2:
# real ROS 1 here runs the node, the kit says the name is gone (docs/conformance-ros1.md).
NUMPY_VERSION_BOUND = {"bug_numpy1_import": "numpy.testing.Tester does not exist in numpy"}
# numpy 1.17's private helper, which Debian's numpy 1.24 lacks too: real ROS 1 runs the node with
# that one import removed, the kit with it in place (numpy_compat resolves it)
NUMPY_1_17_IMPORT = {"numpy1_private_rand": "from numpy.testing._private.utils import rand\n"}


@pytest.fixture(scope="module")
def core(tmp_path_factory: pytest.TempPathFactory) -> Roscore:
    reason = unavailable()
    if reason is not None:
        pytest.skip(f"real ROS 1 cannot run here: {reason}")
    try:
        started = Roscore(tmp_path_factory.mktemp("ros")).__enter__()
    except HarnessError as exc:
        pytest.skip(f"real ROS 1 is installed but cannot start here: {exc}")
    try:
        yield started
    finally:
        started.__exit__()


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory, core: Roscore) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bags")
    return {
        "lab_room": crop_bag(LAB_ROOM, folder / "lab_room_start.bag", LAB_ROOM_SCANS),
        "scenarios": write_scenario_medley(folder / "scenarios.bag"),
    }


OVERRIDES = {"lab_room": BAG_OVERRIDES, "scenarios": scenarios.SCENARIO_OVERRIDES}


def both(
    core: Roscore, solution: Path | None, bag: Path, overrides: dict[str, str], **kw: object
) -> tuple[RealRun, KitRun]:
    return run_real(core, solution, bag, overrides, **kw), run_kit(solution, bag, overrides, **kw)


def assert_same_map(real: RealRun, kit: KitRun) -> None:
    assert kit.error is None
    assert real.stopped is None, real.log[-3000:]
    # every scan answered: handled by the callback and a Marker published for it
    assert real.handled == real.scans == real.markers == kit.scans > 0
    comparison = compare_maps(real.grid, kit.grid)
    assert comparison.same, comparison.summary()


@pytest.mark.parametrize("bag", ["lab_room", "scenarios"])
@pytest.mark.parametrize("name", list(KNOWN))
def test_known_submission_makes_the_same_map_under_real_ros1(
    core: Roscore, bags: dict[str, Path], tmp_path: Path, name: str, bag: str
) -> None:
    solution = KNOWN[name]
    real_solution = solution
    if name in NUMPY_1_17_IMPORT:
        assert solution is not None and NUMPY_1_17_IMPORT[name] in solution.read_text()
        real_solution = tmp_path / "occupancy_grid_2d.py"
        real_solution.write_text(solution.read_text().replace(NUMPY_1_17_IMPORT[name], "", 1))
    real = run_real(core, real_solution, bags[bag], OVERRIDES[bag])
    kit = run_kit(solution, bags[bag], OVERRIDES[bag])
    if name == "template":
        assert real.exit_code == 1 and real.handled == 0
        assert TEMPLATE_FAILURE in real.log
        assert kit.error is not None and TEMPLATE_FAILURE.split(": ", 1)[1] in kit.error
        assert kit.grid is None and real.grid is None
    elif name in NUMPY_VERSION_BOUND:
        assert real.stopped is None and real.handled == real.scans > 0
        assert kit.error is not None and NUMPY_VERSION_BOUND[name] in kit.error
    else:
        assert_same_map(real, kit)


def test_reference_under_every_checkpoint_1_override(core: Roscore, tmp_path: Path) -> None:
    # /scan_alt, the map frame, another grid and other updates: three of the bag's five scans
    bag = scenarios.write_parameter_bag(tmp_path / "parameters.bag")
    real, kit = both(core, REFERENCE, bag, dict(scenarios.PARAMETER_OVERRIDES))
    assert real.subscribed.count("/scan_alt") == 1 and "/scan" not in real.subscribed
    assert_same_map(real, kit)
    assert kit.scans == scenarios.PARAMETER_BAG_SCANS["/scan_alt"]
    assert kit.grid is not None and kit.grid.shape == (50, 40)


def test_downsampling_keeps_the_same_rays_under_the_same_seed(
    core: Roscore, tmp_path: Path
) -> None:
    bag = scenarios.write_scenario_bag(scenarios.DOWNSAMPLE, tmp_path / "downsampling.bag")
    real, kit = both(core, REFERENCE, bag, dict(scenarios.DOWNSAMPLE_OVERRIDES), seed=7)
    assert_same_map(real, kit)
    # the fraction really drops rays: some of the voxels the rays end in stay unknown
    assert kit.grid is not None and 0 < np.count_nonzero(kit.grid > 0) < kit.grid.size


def test_a_launch_without_a_parameter_ends_initialize_alike(core: Roscore, tmp_path: Path) -> None:
    launch = scenarios.write_launch_without(
        template_package() / "launch" / "demo.launch", "x/num", tmp_path / "without.launch"
    )
    bag = scenarios.write_parameter_bag(tmp_path / "parameters.bag")
    real, kit = both(core, REFERENCE, bag, {}, launch=launch)
    assert real.exit_code == 1 and real.handled == 0
    assert "missing parameter /mapper/x/num" in real.log
    assert kit.error is not None and "status 1" in kit.error


def test_real_ros1_here_stops_at_the_private_numpy_import_the_kit_resolves(
    core: Roscore, bags: dict[str, Path]
) -> None:
    # the matrix above runs it without the import under real ROS; with it, Debian's numpy 1.24
    # stops the node at the import, where the kit runs it (and says so)
    solution = SUBMISSIONS / "numpy1_private_rand.py"
    real = run_real(core, solution, bags["lab_room"], BAG_OVERRIDES)
    assert real.exit_code == 1 and real.handled == 0
    assert "cannot import name 'rand' from 'numpy.testing._private.utils'" in real.log
    assert run_kit(solution, bags["lab_room"], BAG_OVERRIDES).error is None


BAD_PACKAGES = {
    # a hurried edit: a colon lost at the end of a def
    "syntax_error": ("    def PointToVoxel(self, x, y):\n", "    def PointToVoxel(self, x, y)\n"),
    # a module the machine does not have
    "missing_import": ("import numpy as np\n", "import numpy as np\nimport scipy_spatial_kdtree\n"),
}


@pytest.mark.parametrize("mistake", list(BAD_PACKAGES))
def test_a_package_that_does_not_start_is_reported_alike(
    core: Roscore, bags: dict[str, Path], tmp_path: Path, mistake: str
) -> None:
    old, new = BAD_PACKAGES[mistake]
    source = (SUBMISSIONS / "perray_walk.py").read_text()
    assert old in source
    broken = tmp_path / "occupancy_grid_2d.py"
    broken.write_text(source.replace(old, new, 1))
    real = run_real(core, broken, bags["scenarios"], scenarios.SCENARIO_OVERRIDES)
    done = subprocess.run(
        [sys.executable, "-m", "occugrid", "run", "berkeley", str(bags["scenarios"]),
         "--solution", str(broken), "--out", str(tmp_path / "out"),
         *(f"{k}:={v}" for k, v in scenarios.SCENARIO_OVERRIDES.items())],
        capture_output=True, text=True, check=False, timeout=300,
    )  # fmt: skip
    assert real.exit_code == 1 and real.handled == 0
    # the exception and the line of the student's file, as Python reports them under ROS
    error = {"syntax_error": "SyntaxError", "missing_import": "ModuleNotFoundError"}[mistake]
    found = re.search(rf'occupancy_grid_2d\.py", line (\d+)[\s\S]*?\n({error}: [^\n]*)', real.log)
    assert found, real.log[-3000:]
    line, message = found.groups()
    assert done.returncode != 0 and done.stdout == ""
    kit_error = done.stderr.strip()
    assert len(kit_error.splitlines()) == 1  # one line, no traceback
    assert f"occupancy_grid_2d.py:{line}" in kit_error
    assert message.split(": ", 1)[1] in kit_error


def test_a_harness_that_cannot_start_roscore_says_why(tmp_path: Path, core: Roscore) -> None:
    # roscore cannot make its ROS_HOME under a file
    (tmp_path / "file").write_text("")
    broken = Roscore(tmp_path / "core")
    broken.env["ROS_HOME"] = str(tmp_path / "file" / "ros_home")
    broken.env["ROS_LOG_DIR"] = str(tmp_path / "file" / "ros_log")
    with pytest.raises(HarnessError) as raised, broken:
        pass
    message = str(raised.value)
    assert "\n" not in message
    assert message.startswith(f"roscore on port {broken.port} exited (1): NotADirectoryError")
    assert message.endswith(f"Not a directory: '{tmp_path / 'file' / 'ros_home'}'")


# What each API node prints on lab_room.bag's first 5 scans (tests/conformance/api/).
API_LINES = {"params": 12, "names": 8, "tf_lookups": 24, "clock": 12, "logging_calls": 0}
API_LOG = {
    "logging_calls": [
        ("INFO", "1697036426.693210", "first scan 0"),
        ("WARN", "1697036426.693210", "scan 0"),
        ("ERROR", "1697036426.693210", "seq 0 of base_scan"),
        ("ERROR", "1697036427.495318", "seq 4 of base_scan"),
    ]
}


@pytest.mark.parametrize("node", list(API_LINES))
def test_api_node_does_the_same_under_real_ros1(
    core: Roscore, bags: dict[str, Path], tmp_path: Path, node: str
) -> None:
    package = api_package(node, tmp_path / "mapping")
    real, kit = both(core, package, bags["lab_room"], {"x_num": "30"})
    assert kit.error is None
    assert real.stopped is None and real.exit_code is None, real.log[-3000:]
    real_lines, kit_lines = api_lines(real.log), api_lines(kit.output)
    if node == "clock":
        # A Rate's sleep ends at the first /clock at or past its deadline and the woken thread
        # races the player's next messages: real ROS prints a later time, by how much depends
        # on the machine; the kit wakes it at the deadline (docs/conformance-ros1.md).
        real_ticks = [int(line.split()[2]) for line in real_lines if line.startswith("API tick")]
        kit_ticks = [int(line.split()[2]) for line in kit_lines if line.startswith("API tick")]
        assert kit_ticks == [1697036426893210393, 1697036427093210393, 1697036427293210393]
        # the real loop can also start late and the bag's clock end before its last deadlines
        # (seen: 2 ticks with both cores busy, none once), so the real side has at most 3
        assert len(real_ticks) <= 3 and real_ticks == sorted(real_ticks)
        assert all(k <= r for k, r in zip(kit_ticks, real_ticks, strict=False))
        real_lines = [line for line in real_lines if not line.startswith("API tick")]
        kit_lines = [line for line in kit_lines if not line.startswith("API tick")]
        assert "API wait_for_message 0" in kit_lines
        # wait_for_message returns in the main thread while the subscriber's callback prints in
        # another: real ROS orders those lines differently from run to run; their values agree
        real_lines, kit_lines = sorted(real_lines), sorted(kit_lines)
    assert real_lines == kit_lines
    assert len(kit_lines) + 3 * (node == "clock") == API_LINES[node]
    # the log calls: level, sim time and text (stdout and stderr interleave on the real side)
    assert sorted(log_records(real.log, real=True)) == sorted(log_records(kit.log, real=False))
    assert sorted(log_records(kit.log, real=False)) == sorted(API_LOG.get(node, []))
