"""The launch files of a Berkeley grading (grader/berkeley/launches.py): the course's names read by
their words, a submission's own launch file found by name, and the values the reference is given
from what a submission's launch handed its node."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from grader.berkeley.checkpoint1 import expected_parameters
from grader.berkeley.launches import CourseLaunch, Handed, own_launch, pair_names
from grader.berkeley.scenarios import PARAMETER_OVERRIDES, SCENARIO_OVERRIDES
from grader.capture_validation import ReportedValue
from occugrid.assignments.ros2_package import resolve_ros2_package
from occugrid.errors import LaunchError

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_2026 = ROOT / "tests" / "fixtures" / "berkeley_ros2" / "demo_2026_03.launch.xml"
KNOWN = ROOT / "tests" / "submissions" / "berkeley_ros2"


def reported(value: object) -> ReportedValue:
    kind = type(value).__name__
    return ReportedValue(kind, value, f"builtins.{kind}")


def test_2026_03_names_pair_with_fall_2025_names_by_their_words() -> None:
    course = CourseLaunch(2, LAUNCH_2026)
    assert course.source("x/num") == "x_num_param"
    assert course.source("update/free") == "update/free"
    assert course.overrides({"x_num": "40", "sensor_topic": "/a"}) == {
        "x_num_arg": "40",
        "sensor_topic": "/a",
    }
    assert course.parameters({"x_num": "40"})["x/num"] == 40
    table = {e.attribute: e for e in expected_parameters(PARAMETER_OVERRIDES, 2, course)}
    assert (table["_x_num"].value, table["_x_num"].source) == (50, "x_num_param")
    assert table["_x_res"].source == "(x_max_param - x_min_param) / x_num_param"


def test_pairing_takes_the_same_name_first_and_each_name_once() -> None:
    assert pair_names(["x/num", "y/num"], ["x_num", "x/num", "y_num_param"]) == {
        "x/num": "x/num",
        "y/num": "y_num_param",
    }


def test_a_course_launch_without_a_grid_parameter_is_refused_naming_it(tmp_path: Path) -> None:
    text = LAUNCH_2026.read_text().replace(
        '    <param name="y_max_param" value="$(var y_max_arg)"/>\n', ""
    )
    launch = tmp_path / "demo.launch.xml"
    launch.write_text(text)
    with pytest.raises(LaunchError, match=r"demo.launch.xml: the mapper node gets no parameter for "
                       r"the lab's y/max \(nor one of the same words\)"):  # fmt: skip
        CourseLaunch(2, launch)


def test_own_launch_is_found_by_name_in_the_package_and_never_for_one_file() -> None:
    assert own_launch(KNOWN / "entry_point_mapper", 2) == (
        KNOWN / "entry_point_mapper" / "mapping" / "launch" / "demo.launch.xml"
    )
    assert own_launch(KNOWN / "no_launch_file", 2) is None
    assert own_launch(KNOWN / "declare_value.py", 2) is None
    ros1 = ROOT / "tests" / "submissions" / "berkeley" / "script_named_mapper" / "mapping"
    assert own_launch(ros1, 1) == ros1 / "launch" / "demo.launch"


def test_a_python_launch_file_is_the_packages_own_only_without_the_courses_xml(
    tmp_path: Path,
) -> None:
    launch_py = KNOWN / "launch_py" / "mapping" / "launch" / "demo.launch.py"
    assert own_launch(KNOWN / "launch_py", 2) == launch_py
    assert resolve_ros2_package(KNOWN / "launch_py").own_launch_name() == "demo.launch.py"
    # with both, `ros2 launch mapping demo.launch.xml` (the checkoff's command) runs the XML
    both = tmp_path / "both"
    shutil.copytree(KNOWN / "entry_point_mapper", both)
    shutil.copy(launch_py, both / "mapping" / "launch" / "demo.launch.py")
    assert own_launch(both, 2) == both / "mapping" / "launch" / "demo.launch.xml"
    assert resolve_ros2_package(both).own_launch_name() == "demo.launch.xml"
    assert resolve_ros2_package(None).own_launch_name() == "demo.launch.xml"
    assert "launch/demo.launch.xml" not in resolve_ros2_package(KNOWN / "launch_py").borrowed


def _handed(defaults: dict[str, object], overridden: dict[str, object]) -> Handed:
    course = CourseLaunch(2)
    base, over = course.parameters(), course.parameters(PARAMETER_OVERRIDES)
    return Handed.from_runs(
        course,
        {k: reported(defaults.get(k, v)) for k, v in base.items()},
        {k: reported(overridden.get(k, v)) for k, v in over.items()},
        PARAMETER_OVERRIDES,
    )


def test_a_changed_default_reaches_the_reference_only_where_no_override_sets_it() -> None:
    handed = _handed({"x/num": 40}, {})
    assert handed.changed_defaults() == {"x/num": (25, reported(40))}
    assert handed.reference_overrides({"random_downsample": "1.0"}) == {
        "random_downsample": "1.0",
        "x_num": "40",
    }
    # the targeted scans set x_num themselves, and the launch passes overrides on
    assert handed.reference_overrides(SCENARIO_OVERRIDES) == SCENARIO_OVERRIDES


def test_a_launch_that_hard_codes_a_value_hands_it_under_every_override() -> None:
    handed = _handed({"x/num": 30}, {"x/num": 30})
    assert handed.under(SCENARIO_OVERRIDES)["x/num"] == 30
    assert handed.reference_overrides(SCENARIO_OVERRIDES)["x_num"] == "30"


def test_the_courses_own_values_change_nothing() -> None:
    handed = _handed({}, {})
    assert handed.changed_defaults() == {}
    assert handed.reference_overrides(SCENARIO_OVERRIDES) == SCENARIO_OVERRIDES
