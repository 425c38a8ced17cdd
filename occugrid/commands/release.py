"""`occugrid release`: build the student bundle of a lab from an instructor's checkout.

It needs the reference solution only to prove that none of it is in the bundle; it never copies
it, the hidden bags or the tests.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from occugrid import paths


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "release",
        help="build the student bundle of a lab (instructors)",
        description=(
            "Write the folder to hand to students: the template, the public bags, their correct "
            "maps, the notebooks that run without the reference, a README (docs/students.md, "
            "docs/students_berkeley.md, docs/students_berkeley_ros2.md) "
            "and the kit itself, installable with `pip install -e .` from the folder alone, "
            "with `occugrid check`. Nothing of the reference solution, no hidden bags, no "
            "tests: the bundle is searched for every reference function students must write "
            "(also with renamed variables) and its distinctive lines, and not written if one "
            "is found."
        ),
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    described = {
        "kth": (
            "DD2410 Mapping: mapping.py, bags/kth, correct_maps/kth",
            "Write the DD2410 bundle: student_template/kth, bags/kth, correct_maps/kth, the "
            "runnable notebooks, docs/students.md as README.md with its pictures, "
            "pyproject.toml, occugrid/ and the grader modules `occugrid check` imports. Lists "
            "what it left out.",
        ),
        "berkeley": (
            "Berkeley lab 6: the mapping package, bags/berkeley, correct_maps/berkeley",
            "Write the Berkeley lab 6 bundle: student_template/berkeley (the mapping package), "
            "bags/berkeley (ROS1 and mcap), correct_maps/berkeley (the bags' maps and the "
            "targeted scans' maps `occugrid check berkeley` compares with), the runnable "
            "notebooks, docs/students_berkeley.md as README.md, pyproject.toml, occugrid/ and "
            "the grader modules `occugrid check` imports. Lists what it left out.",
        ),
        "berkeley_ros2": (
            "Berkeley lab 6, ROS 2 Humble: the ament_python package, bags/berkeley_ros2",
            "Write the bundle of lab 6's ROS 2 form: student_template/berkeley_ros2 (the "
            "ament_python mapping package), bags/berkeley_ros2 (rosbag2 folders), "
            "correct_maps/berkeley_ros2, the targeted scans' and the known mistakes' maps "
            "`occugrid check berkeley` compares with (correct_maps/berkeley/scenarios and "
            "mistakes), the runnable notebooks, docs/students_berkeley_ros2.md as README.md, "
            "pyproject.toml, occugrid/ and the grader modules `occugrid check` imports. Checked "
            "for both forms' references. Lists what it left out.",
        ),
    }
    for lab, (summary, description) in described.items():
        sub = labs.add_parser(lab, help=summary, description=description)
        sub.add_argument(
            "--out", type=Path, required=True, help="the bundle folder to write; must not exist"
        )
        sub.set_defaults(func=release_command)


def release_command(args: argparse.Namespace) -> int:
    paths.reference_solution(args.lab)  # a student's copy of the kit has none: say so plainly
    from grader.release import build_bundle  # noqa: PLC0415  # keeps --help fast

    bundle = build_bundle(paths.kit_root(), args.lab, args.out)
    size = sum((bundle.path / name).stat().st_size for name in bundle.files)
    print(f"wrote {bundle.path}: {len(bundle.files)} files, {size / 1e6:.1f} MB")
    for name, why in bundle.left_out.items():
        print(f"  left out {name}: {why}")
    print(
        f"checked: none of the reference's {bundle.checked_functions} functions students write, "
        f"nor any of its {bundle.checked_lines} distinctive lines, is in the bundle"
    )
    check = "berkeley" if args.lab == "berkeley_ros2" else args.lab  # one check, both forms
    print(f"students: cd {bundle.path} && pip install -e . && occugrid check {check}")
    return 0
