"""`occugrid similarity`: a renamed, reordered copy is found, independent solutions are not, and
bad input gets one line. Scores pinned to the ranges measured on the kit's own solutions."""

from __future__ import annotations

import ast
import csv
import io
import itertools
import shutil
import tokenize
from pathlib import Path

import pytest

from grader.classwork.similarity import compare, html_report, sources
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
KTH = ROOT / "tests" / "submissions" / "kth"
BERKELEY = ROOT / "tests" / "submissions" / "berkeley"
KTH_REFERENCE = ROOT / "reference_solution" / "kth" / "mapping.py"
BERKELEY_REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping" / "src"
ROS2_WALK = ROOT / "tests" / "submissions" / "berkeley_ros2" / "perray_walk"
ROS2_TEMPLATE = ROOT / "student_template" / "berkeley_ros2" / "mapping"
ROS2_REFERENCE = ROOT / "reference_solution" / "berkeley_ros2" / "mapping"


def renamed(source: str) -> str:
    """Every variable and argument renamed (attributes after a dot and import lines kept), the
    layout unchanged."""
    tree = ast.parse(source)
    stored = {
        n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)
    }
    names = sorted((stored | {a.arg for a in ast.walk(tree) if isinstance(a, ast.arg)}) - {"self"})
    new = {name: f"my_{name[::-1]}_{k}" for k, name in enumerate(names)}
    lines = source.splitlines(keepends=True)
    hits, previous = [], None
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        after_dot = getattr(previous, "string", "") == "."
        imported = tok.line.lstrip().startswith(("import ", "from "))
        if tok.type == tokenize.NAME and tok.string in new and not after_dot and not imported:
            hits.append(tok)
        if tok.type not in (tokenize.NL, tokenize.COMMENT):
            previous = tok
    for tok in reversed(hits):
        row, col = tok.start
        line = lines[row - 1]
        lines[row - 1] = line[:col] + new[tok.string] + line[col + len(tok.string) :]
    return "".join(lines)


def methods_reversed(source: str) -> str:
    """The methods of the file's class in reverse order."""
    lines = source.splitlines(keepends=True)
    starts = [k for k, line in enumerate(lines) if line.startswith("    def ")]
    after = [
        k for k in range(starts[0], len(lines)) if lines[k].strip() and not lines[k][0].isspace()
    ]
    bounds = [*starts, after[0] if after else len(lines)]
    blocks = ["".join(lines[a:b]).rstrip("\n") + "\n\n" for a, b in itertools.pairwise(bounds)]
    return "".join(lines[: starts[0]]) + "".join(reversed(blocks)) + "".join(lines[bounds[-1] :])


def _pairs(out: Path) -> dict[tuple[str, str], tuple[float, float]]:
    with (out / "similarity.csv").open() as handle:
        return {
            (r["student_a"], r["student_b"]): (float(r["score_a"]), float(r["score_b"]))
            for r in csv.DictReader(handle)
        }


def test_disguise_keeps_the_code_valid_and_changes_every_name() -> None:
    original = (KTH / "percell_c.py").read_text()
    copy = methods_reversed(renamed(original))
    ast.parse(copy)
    assert "def update_map(self, my_pam_dirg_" in copy
    defs = [line.split("(")[0] for line in copy.splitlines() if line.startswith("    def ")]
    assert (
        defs
        == [line.split("(")[0] for line in original.splitlines() if line.startswith("    def ")][
            ::-1
        ]
    )


def test_renamed_reordered_kth_copy_is_found_and_independent_solutions_are_not(
    tmp_path: Path, capsys
) -> None:
    folder = tmp_path / "class"
    folder.mkdir()
    shutil.copy(KTH / "percell_c.py", folder / "alice.py")
    (folder / "bob").mkdir()
    (folder / "bob" / "mapping.py").write_text(
        methods_reversed(renamed((KTH / "percell_c.py").read_text()))
    )
    shutil.copy(KTH_REFERENCE, folder / "carol.py")  # written independently of percell_c
    shutil.copy(ROOT / "student_template" / "kth" / "mapping.py", folder / "dave.py")
    out = tmp_path / "out"
    assert main(["similarity", "kth", str(folder), "--out", str(out)]) == 0
    pairs = _pairs(out)
    assert list(pairs) == [("alice", "bob")]
    of_alice_in_bob, of_bob_in_alice = pairs["alice", "bob"]
    # measured: 0.992 of the original's own code is in the copy; the copy's moved methods make
    # new k-grams at their seams, so 0.843 of the copy's is in the original
    assert 0.95 <= of_alice_in_bob <= 1.0
    assert 0.75 <= of_bob_in_alice <= 0.9
    assert "1 of 6 pairs at or over 0.75" in capsys.readouterr().out
    page = (out / "similarity.html").read_text()
    assert page.count("<h2 id='pair-") == 1
    assert page.count("<mark>") >= 2
    assert "def update_map(self, my_pam_dirg_" in page


def test_renamed_reordered_berkeley_copy_is_found_and_the_reference_is_not(tmp_path: Path) -> None:
    folder = tmp_path / "class"
    folder.mkdir()
    shutil.copy(BERKELEY / "perray_walk.py", folder / "alice.py")
    (folder / "bob" / "src").mkdir(parents=True)
    copy = methods_reversed(renamed((BERKELEY / "perray_walk.py").read_text()))
    (folder / "bob" / "src" / "occupancy_grid_2d.py").write_text(copy)
    shutil.copytree(BERKELEY_REFERENCE, folder / "carol" / "src")
    out = tmp_path / "out"
    assert main(["similarity", "berkeley", str(folder), "--out", str(out)]) == 0
    pairs = _pairs(out)
    assert list(pairs) == [("alice", "bob")]
    of_alice_in_bob, of_bob_in_alice = pairs["alice", "bob"]
    assert 0.95 <= of_alice_in_bob <= 1.0  # measured 0.988
    assert 0.5 <= of_bob_in_alice <= 0.7  # measured 0.590: the seams of the moved methods


def test_ros2_packages_a_renamed_copy_is_found_the_starters_code_is_nobodys(tmp_path: Path) -> None:
    """A ROS 2 class: the packages as students hand them in. The starter's given code is left out
    as the ROS 1 template's is: two students who handed in the untouched starter, or the walk and
    the starter, are not a pair."""
    folder = tmp_path / "class"
    shutil.copytree(ROS2_WALK, folder / "alice")
    shutil.copytree(ROS2_WALK, folder / "bob")
    module = folder / "bob" / "src" / "mapping" / "mapping" / "occupancy_grid_2d.py"
    module.write_text(methods_reversed(renamed(module.read_text())))
    shutil.copytree(ROS2_REFERENCE, folder / "carol", symlinks=False)
    shutil.copytree(ROS2_TEMPLATE, folder / "dave")
    shutil.copytree(ROS2_TEMPLATE, folder / "erin")
    out = tmp_path / "out"
    assert main(["similarity", "berkeley", str(folder), "--out", str(out)]) == 0
    pairs = _pairs(out)
    assert list(pairs) == [("alice", "bob")]
    of_alice_in_bob, of_bob_in_alice = pairs["alice", "bob"]
    assert 0.95 <= of_alice_in_bob <= 1.0  # measured 0.987
    assert 0.5 <= of_bob_in_alice <= 0.8  # measured 0.683: the seams of the moved methods


def test_known_kth_variants_are_one_lineage_and_the_reference_stands_apart(tmp_path: Path) -> None:
    """The kit's DD2410 fixtures are each percell_c with one mistake: flagged with each other
    (they are one author's), never with the independently written reference."""
    folder = tmp_path / "class"
    folder.mkdir()
    for name in ("percell_c", "yaw_ignored", "round_instead_of_int"):
        shutil.copy(KTH / f"{name}.py", folder / f"{name}.py")
    shutil.copy(KTH_REFERENCE, folder / "reference.py")
    out = tmp_path / "out"
    assert main(["similarity", "kth", str(folder), "--out", str(out)]) == 0
    assert set(_pairs(out)) == {
        ("percell_c", "yaw_ignored"),
        ("percell_c", "round_instead_of_int"),
        ("round_instead_of_int", "yaw_ignored"),
    }


def test_against_folder_compares_with_the_class_only(tmp_path: Path) -> None:
    folder, earlier = tmp_path / "class", tmp_path / "fall2024"
    folder.mkdir()
    earlier.mkdir()
    shutil.copy(KTH / "percell_c.py", folder / "alice.py")
    shutil.copy(KTH_REFERENCE, folder / "carol.py")
    shutil.copy(KTH / "yaw_ignored.py", earlier / "old_1.py")
    shutil.copy(KTH / "stale_update.py", earlier / "old_2.py")  # like old_1: not reported
    out = tmp_path / "out"
    assert (
        main(["similarity", "kth", str(folder), "--out", str(out), "--against", str(earlier)]) == 0
    )
    assert set(_pairs(out)) == {("alice", "fall2024/old_1"), ("alice", "fall2024/old_2")}


def test_two_students_who_barely_left_the_template_are_not_flagged(tmp_path: Path) -> None:
    template = (ROOT / "student_template" / "kth" / "mapping.py").read_text()
    folder = tmp_path / "class"
    folder.mkdir()
    line = "        grid_map[0, 0] = self.occupied_space\n"
    written = template.replace(
        "        return grid_map, update\n", line + "        return grid_map, update\n", 1
    )
    assert written != template
    (folder / "a.py").write_text(written)
    (folder / "b.py").write_text(written)
    out = tmp_path / "out"
    assert main(["similarity", "kth", str(folder), "--out", str(out)]) == 0
    assert _pairs(out) == {}


def _error(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    return lines[0]


def test_empty_class_folder_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    (tmp_path / "class").mkdir()
    assert main(["similarity", "kth", str(tmp_path / "class"), "--out", str(tmp_path / "o")]) == 2
    assert _error(capsys) == (
        f"occugrid: error: {tmp_path / 'class'}: no submissions (expected one folder or .py "
        "file per student)"
    )
    assert not (tmp_path / "o").exists()


def test_submission_with_two_candidate_files_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    student = tmp_path / "class" / "alice"
    (student / "v1").mkdir(parents=True)
    (student / "v2").mkdir()
    shutil.copy(KTH / "percell_c.py", student / "v1" / "mapping.py")
    shutil.copy(KTH / "e_only.py", student / "v2" / "mapping.py")
    assert main(["similarity", "kth", str(tmp_path / "class"), "--out", str(tmp_path / "o")]) == 2
    assert _error(capsys) == (
        f"occugrid: error: {student}: several mapping.py files (v1/mapping.py, v2/mapping.py); "
        "keep one"
    )
    assert not (tmp_path / "o").exists()


def test_against_folder_without_code_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    folder, earlier = tmp_path / "class", tmp_path / "old"
    folder.mkdir()
    (earlier / "notes").mkdir(parents=True)
    (earlier / "notes" / "README.txt").write_text("solutions to come")
    shutil.copy(KTH / "percell_c.py", folder / "alice.py")
    args = [
        "similarity",
        "kth",
        str(folder),
        "--out",
        str(tmp_path / "o"),
        "--against",
        str(earlier),
    ]
    assert main(args) == 2
    assert _error(capsys) == (
        f"occugrid: error: --against {earlier}: no code to compare with (expected a folder with "
        "one folder or .py file per earlier submission)"
    )
    assert not (tmp_path / "o").exists()


def test_two_against_folders_of_one_name_are_refused(tmp_path: Path, capsys) -> None:
    for term in ("2023/public", "2024/public"):
        (tmp_path / term).mkdir(parents=True)
        shutil.copy(KTH / "percell_c.py", tmp_path / term / "x.py")
    args = ["similarity", "kth", str(KTH), "--out", str(tmp_path / "o")]
    args += ["--against", str(tmp_path / "2023/public"), "--against", str(tmp_path / "2024/public")]
    assert main(args) == 2
    assert _error(capsys) == (
        "occugrid: error: --against: several folders named public; give each earlier term its "
        "own name"
    )


def test_threshold_outside_zero_to_one_is_refused(tmp_path: Path, capsys) -> None:
    args = ["similarity", "kth", str(KTH), "--out", str(tmp_path / "o"), "--threshold", "75"]
    assert main(args) == 2
    assert (
        _error(capsys) == "occugrid: error: --threshold 75.0: give a fraction above 0 and at most 1"
    )


def test_help_names_the_outputs(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["similarity", "--help"])
    text = capsys.readouterr().out
    assert "similarity.csv" in text and "similarity.html" in text and "--against" in text


def test_student_text_is_escaped_in_similarity_html(tmp_path: Path) -> None:
    folder = tmp_path / "class"
    folder.mkdir()
    hostile = (KTH / "percell_c.py").read_text() + "\n# </pre><script>alert('x')</script>\n"
    (folder / "a.py").write_text(hostile)
    (folder / "b.py").write_text(hostile)
    out = tmp_path / "out"
    assert main(["similarity", "kth", str(folder), "--out", str(out)]) == 0
    page = (out / "similarity.html").read_text()
    assert "<script>alert" not in page
    assert "&lt;/pre&gt;&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt;" in page


def test_a_file_that_is_not_text_is_left_out_with_the_reason(tmp_path: Path, capsys) -> None:
    folder = tmp_path / "class"
    folder.mkdir()
    shutil.copy(KTH / "percell_c.py", folder / "a.py")
    shutil.copy(KTH / "yaw_ignored.py", folder / "b.py")
    (folder / "c.py").write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    out = tmp_path / "out"
    assert main(["similarity", "kth", str(folder), "--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == (
        f"left out c: {folder / 'c.py'}: not UTF-8 text (invalid start byte at byte 0); save it "
        "as UTF-8"
    )
    assert printed[1].startswith("1 of 1 pairs at or over 0.75")
    assert "<li>c: " in (out / "similarity.html").read_text()


def test_grade_all_leaves_out_a_student_whose_file_is_ambiguous(tmp_path: Path) -> None:
    """grade-all --similarity has graded everyone already: a student with two mapping.py files
    (an F from grading) is listed as left out instead of stopping the comparison."""
    student = tmp_path / "alice"
    (student / "v1").mkdir(parents=True)
    (student / "v2").mkdir()
    shutil.copy(KTH / "percell_c.py", student / "v1" / "mapping.py")
    shutil.copy(KTH / "e_only.py", student / "v2" / "mapping.py")
    found, skipped = sources(
        "kth", {"alice": student, "bob": KTH / "percell_c.py"}, earlier=False, strict=False
    )
    assert [s.name for s in found] == ["bob"]
    assert skipped == {
        "alice": f"{student}: several mapping.py files (v1/mapping.py, v2/mapping.py); keep one"
    }
    result = compare("kth", found, [], skipped=skipped)
    assert result.pairs == []
    assert "<li>alice: " in html_report(result)
