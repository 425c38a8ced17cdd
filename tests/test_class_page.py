"""grade-all's class.html and the gradebooks of one graded class (five known kth submissions on
a short bag, with a Canvas roster): the roster's rows, the tables of the class's numbers, the
Canvas file, and the page in a real browser (headless Chromium driven by selenium: sort by a
column, filter, follow a link; skipped where Chromium or its driver is not installed)."""

from __future__ import annotations

import csv
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from grader.classwork.class_page import (
    GRADE_ORDER,
    class_report_html,
    first_wrong_scans,
    grade_distribution,
    hint_counts,
    histogram,
    load_results,
    pass_rates,
    slowest,
)
from occugrid.cli import main

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "kth"
CLASS = {
    "ann": KNOWN / "percell_c.py",
    "ben": KNOWN / "e_only.py",
    "cat": KNOWN / "yaw_ignored.py",
    "dan": KNOWN / "percell_c.py",  # a copy of ann's
    "eve": ROOT / "student_template" / "kth" / "mapping.py",
}
YAW_HINT = "leaves out the robot's yaw"
# Canvas's gradebook export of the class: fay handed nothing in; eve is not on it
ROSTER = """Student,ID,SIS User ID,SIS Login ID,Section,Mapping (101),Current Score
    Points Possible,,,,,4,
"Andersson, Ann",11,s11,ann,A,,
"Berg, Ben",12,s12,ben,A,,
"Carlsson, Cat",13,s13,cat,B,,
"Dahl, Dan",14,s14,dan,B,,
"Fors, Fay",16,s16,fay,B,,
"""


@pytest.fixture(scope="module")
def graded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("class_report")
    bag = base / "stage_4_short.bag"
    assert main(["sim", "kth", "--stage", "4", "--duration", "3", "--out", str(bag)]) == 0
    folder = base / "class"
    folder.mkdir()
    for name, source in CLASS.items():
        shutil.copy(source, folder / f"{name}.py")
    out = base / "out"
    roster = base / "roster.csv"
    roster.write_text(ROSTER, encoding="utf-8")
    args = ["grade-all", "kth", str(folder), "--out", str(out), "--bags", str(bag)]
    assert main([*args, "--jobs", "2", "--similarity", "--roster", str(roster)]) == 0
    return out


def _results(out: Path) -> dict:
    return load_results(out, list(CLASS))


def test_grade_distribution_counts_each_grade(graded: Path) -> None:
    assert grade_distribution("kth", _results(graded)) == [("C", 2), ("E", 1), ("F", 2)]


def test_pass_rates_count_each_bag_criterion(graded: Path) -> None:
    assert pass_rates(_results(graded)) == [
        ("stage_4_short: occupied cells (E)", 3, 5),
        ("stage_4_short: map with free space (C)", 2, 5),
        ("stage_4_short: map updates (C)", 4, 5),  # only e_only's empty updates are wrong
        ("stage_4_short: inflated map (C)", 2, 5),
    ]


def test_hints_are_counted_per_student(graded: Path) -> None:
    counts = dict(hint_counts(_results(graded)))
    assert sum(c for h, c in counts.items() if YAW_HINT in h) == 1
    assert sum(c for h, c in counts.items() if "no free space" in h) == 2  # ben and eve


def test_first_wrong_scan_is_recorded_for_each_failing_student(graded: Path) -> None:
    results = _results(graded)
    assert first_wrong_scans(results) == {"stage_4_short": [0, 0, 0]}  # ben, cat, eve
    per_student = {s: r["extra_data"]["first_wrong_scan"] for s, r in results.items()}
    assert per_student["ann"] == per_student["dan"] == {"stage_4_short": None}


def test_histogram_bins_cover_zero_to_the_last_scan() -> None:
    assert histogram([0, 0, 3]) == [("0", 2), ("1", 0), ("2", 0), ("3", 1)]
    assert histogram([0, 5, 19, 25], bins=10) == [
        ("0-2", 1),
        ("3-5", 1),
        ("6-8", 0),
        ("9-11", 0),
        ("12-14", 0),
        ("15-17", 0),
        ("18-20", 1),
        ("21-23", 0),
        ("24-26", 1),
    ]


def test_slowest_lists_callback_time_highest_first(graded: Path) -> None:
    results = _results(graded)
    rows = slowest(results, n=5)
    assert [t for _, t in rows] == sorted((t for _, t in rows), reverse=True)
    assert {s for s, _ in rows[:3]} == {"ann", "cat", "dan"}  # the per-cell C solutions
    assert [s for s, _ in rows[3:]] == ["ben", "eve"]  # endpoints only; the template's stubs
    assert all(t == results[s]["extra_data"]["callback_seconds"] for s, t in rows)


def test_class_html_shows_tables_and_the_copied_pair(graded: Path) -> None:
    page = (graded / "class.html").read_text()
    assert "<p>5 students graded.</p>" in page
    assert "<tr><td>C</td><td class='n'>2</td></tr>" in page
    row = "<tr><td>stage_4_short: occupied cells (E)</td><td class='n'>3</td><td class='n'>5</td>"
    assert row in page
    assert page.count("<figure role='img'") == 3  # grades, pass rates, one bag's histogram
    assert "<tr><td>0</td><td class='n'>3</td></tr>" in page  # the histogram's table
    # dan copied ann; cat's yaw_ignored is percell_c with one mistake: the same lineage
    assert "'>ann</a></td><td>dan</td><td>1.00</td><td>1.00</td></tr>" in page
    assert page.count("<a href='similarity.html#pair-") == 3
    with (graded / "similarity.csv").open() as handle:
        pairs = {(r["student_a"], r["student_b"]) for r in csv.DictReader(handle)}
    assert pairs == {("ann", "dan"), ("ann", "cat"), ("cat", "dan")}


def test_berkeley_class_report_rates_each_checkpoint_test() -> None:
    def results(cp1: bool, cp2: bool, hints: list[str]) -> dict:
        tests = [
            {
                "name": "Checkpoint 1: parameters (launch defaults)",
                "status": "passed" if cp1 else "failed",
            },
            {
                "name": "Checkpoint 2: lab_room.bag: map within tolerance",
                "status": "passed" if cp2 else "failed",
            },
        ]
        extra = {"checkpoints": {"1": cp1, "2": cp2}, "hints": hints, "callback_seconds": 1.0}
        return {"tests": tests, "extra_data": extra}

    klass = {
        "a": results(True, True, []),
        "b": results(True, False, ["clamp", "clamp"]),
        "c": results(False, False, ["clamp"]),
    }
    assert grade_distribution("berkeley", klass) == [
        ("both checkpoints", 1),
        ("checkpoint 1 only", 1),
        ("checkpoint 2 only", 0),
        ("neither checkpoint", 1),
    ]
    assert pass_rates(klass) == [
        ("Checkpoint 1: parameters (launch defaults)", 2, 3),
        ("Checkpoint 2: lab_room.bag: map within tolerance", 1, 3),
    ]
    page = class_report_html("berkeley", klass)
    assert "<tr><td>clamp</td><td class='n'>2</td></tr>" in page
    assert "compares each bag's final map, not scan by scan" in page


def test_grade_all_names_the_missing_student_and_the_unlisted_submission(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the same roster against the class's folder, as grade-all checks it before any work
    folder = tmp_path / "class"
    folder.mkdir()
    for name in CLASS:
        (folder / f"{name}.py").write_text("")
    roster = tmp_path / "roster.csv"
    roster.write_text(ROSTER, encoding="utf-8")
    out = tmp_path / "out"
    args = ["grade-all", "kth", str(folder), "--out", str(out), "--roster", str(roster)]
    # an unknown bag stops it after the roster check and before any grading
    assert main([*args, "--bags", str(tmp_path / "none.bag")]) == 2
    printed = capsys.readouterr().out.splitlines()
    assert printed[:2] == [
        "1 students of roster.csv handed nothing in: fay",
        "1 submissions match no 'SIS Login ID' of roster.csv: eve",
    ]


def _roster_cells(page: str, student: str) -> str:
    start = page.index(f"<td data-sort='{student}'>")
    return page[start : page.index("</tr>", start)]


def test_class_page_roster_has_a_row_per_student_in_the_rosters_order(graded: Path) -> None:
    page = (graded / "class.html").read_text()
    order = [
        page.index(f"<td data-sort='{s}'>") for s in ("ann", "ben", "cat", "dan", "fay", "eve")
    ]
    assert order == sorted(order)  # the roster's order, then the submission it lacks
    assert "<p>6 students (1 missing).</p>" in page
    ann = _roster_cells(page, "ann")
    # the report, then the bag's replay viewer: a C solution's opens at its first scan
    assert ann.startswith(
        "<td data-sort='ann'><a href='ann/report.html'>ann</a> "
        "<small><a href='ann/viewers/stage_4_short.html'>stage_4_short</a></small></td>"
    )
    assert "<td>Andersson, Ann</td>" in ann
    assert f"<td data-sort='{GRADE_ORDER['C']}'>C</td>" in ann
    assert ann.count("class='passed'") == 4  # the bag's four criteria
    assert "dan (1.00)" in ann  # the similarity flag
    fay = _roster_cells(page, "fay")
    criteria = [
        "occupied cells (E)",
        "map with free space (C)",
        "map updates (C)",
        "inflated map (C)",
    ]
    no_test = "".join(f"<td data-sort='' title='stage_4_short: {c}'></td>" for c in criteria)
    assert fay == (
        "<td data-sort='fay'>fay</td><td>Fors, Fay</td><td data-sort=''></td>"
        f"<td data-sort=''></td><td>missing</td>{no_test}"
        "<td data-sort='0'></td><td data-sort=''></td><td data-sort='0'></td>"
    )
    cat = _roster_cells(page, "cat")
    assert f"<td data-sort='{GRADE_ORDER['F']}'>F</td>" in cat
    assert "<td>Carlsson, Cat</td>" in cat


def test_canvas_export_of_the_graded_class_has_canvas_header_and_the_known_scores(
    graded: Path, tmp_path: Path
) -> None:
    roster = tmp_path / "roster.csv"
    roster.write_text(ROSTER, encoding="utf-8")
    target = tmp_path / "canvas.csv"
    args = ["export", "canvas", str(graded), "--out", str(target), "--roster", str(roster)]
    assert main([*args, "--assignment", "Mapping (101)"]) == 0
    scores = {s: r["score"] for s, r in _results(graded).items()}
    assert scores["ann"] == scores["dan"] > scores["ben"] > 0  # C, C, E
    assert target.read_text(encoding="utf-8").splitlines() == [
        "Student,ID,SIS User ID,SIS Login ID,Section,Mapping (101)",
        f"    Points Possible,,,,,{scores['ann']:g}",
        f'"Andersson, Ann",11,s11,ann,A,{scores["ann"]:g}',
        f'"Berg, Ben",12,s12,ben,A,{scores["ben"]:g}',
        f'"Carlsson, Cat",13,s13,cat,B,{scores["cat"]:g}',
        f'"Dahl, Dan",14,s14,dan,B,{scores["dan"]:g}',
        '"Fors, Fay",16,s16,fay,B,',  # on the roster, nothing handed in: no score
    ]


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """Headless Chromium driven by selenium, with Debian's browser and driver: nothing is
    downloaded (selenium-manager is told it is offline and is given both paths)."""
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium (the dev extra)")
    if CHROMIUM is None or CHROMEDRIVER is None:
        pytest.skip("no Chromium or chromedriver (apt-get install chromium chromium-driver)")
    from selenium.webdriver.chrome.options import Options  # noqa: PLC0415
    from selenium.webdriver.chrome.service import Service  # noqa: PLC0415

    options = Options()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1600,1200"):
        options.add_argument(flag)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SE_OFFLINE", "true")  # selenium-manager, were it asked, must not download
        driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    driver.set_page_load_timeout(120)
    try:
        yield driver
    finally:
        driver.quit()


def _shown_students(browser: Any) -> list[str]:
    return browser.execute_script(
        "return Array.from(document.querySelectorAll('#roster tbody tr'))"
        ".filter((r) => !r.hidden).map((r) => r.cells[0].dataset.sort);"
    )


def _header(browser: Any, name: str) -> Any:
    from selenium.webdriver.common.by import By  # noqa: PLC0415

    return next(
        th for th in browser.find_elements(By.CSS_SELECTOR, "#roster th") if th.text == name
    )


def test_roster_sorts_by_grade_both_ways_in_chromium(graded: Path, browser: Any) -> None:
    browser.get((graded / "class.html").as_uri())
    assert _shown_students(browser) == ["ann", "ben", "cat", "dan", "fay", "eve"]
    _header(browser, "grade").click()  # worst first; fay has none; ties keep the roster's order
    assert _shown_students(browser) == ["fay", "cat", "eve", "ben", "ann", "dan"]
    _header(browser, "grade").click()
    assert _shown_students(browser) == ["ann", "dan", "ben", "cat", "eve", "fay"]
    _header(browser, "student").click()
    assert _shown_students(browser) == ["ann", "ben", "cat", "dan", "eve", "fay"]


def test_roster_filter_keeps_the_matching_rows_in_chromium(graded: Path, browser: Any) -> None:
    from selenium.webdriver.common.by import By  # noqa: PLC0415

    browser.get((graded / "class.html").as_uri())
    browser.find_element(By.ID, "filter").send_keys("missing")
    assert _shown_students(browser) == ["fay"]
    assert browser.find_element(By.ID, "shown").text == "1 of 6 students shown"


def test_a_students_name_opens_their_report_in_chromium(graded: Path, browser: Any) -> None:
    from selenium.webdriver.common.by import By  # noqa: PLC0415

    browser.get((graded / "class.html").as_uri())
    browser.find_element(By.LINK_TEXT, "cat").click()
    assert browser.current_url == (graded / "cat" / "report.html").as_uri()
    assert browser.title == "DD2410 Mapping: cat.py"


def test_grade_all_writes_each_students_viewer_and_the_class_page_opens_it_where_maps_part(
    graded: Path, browser: Any
) -> None:
    import json  # noqa: PLC0415

    from selenium.webdriver.common.by import By  # noqa: PLC0415
    from selenium.webdriver.support.ui import WebDriverWait  # noqa: PLC0415

    def viewers(student: str) -> list[dict]:
        return json.loads((graded / student / "results.json").read_text())["extra_data"]["viewers"]

    ann, ben = viewers("ann"), viewers("ben")
    assert [v["path"] for v in ann] == ["viewers/stage_4_short.html"]
    assert ann[0]["first_divergence"] is None  # a C solution's map never parts from the reference's
    first = ben[0]["first_divergence"]  # E only: no free space from the first scan with any
    assert [v["run"] for v in ben] == ["stage_4_short"] and isinstance(first, int)
    assert (graded / "ben" / ben[0]["path"]).is_file()
    browser.get((graded / "class.html").as_uri())
    row = next(
        r
        for r in browser.find_elements(By.CSS_SELECTOR, "#roster tbody tr")
        if r.find_elements(By.LINK_TEXT, "ben")
    )
    row.find_element(By.LINK_TEXT, "stage_4_short").click()
    assert browser.current_url == (graded / "ben" / ben[0]["path"]).as_uri() + f"#scan={first}"
    WebDriverWait(browser, 60).until(
        lambda d: d.find_element(By.ID, "viewer").get_attribute("data-ready") != "false"
    )
    root = browser.find_element(By.ID, "viewer")
    assert root.get_attribute("data-first-divergence") == str(first)
    assert root.get_attribute("data-scan") == str(first)


def test_the_charts_are_inline_svg_with_whole_labels_drawn_in_chromium(
    graded: Path, browser: Any
) -> None:
    page = (graded / "class.html").read_text()
    assert page.count("<svg ") == 3  # grades, pass rates, one bag's histogram
    assert "data:image/png" not in page
    browser.get((graded / "class.html").as_uri())
    sizes = browser.execute_script(
        "return Array.from(document.querySelectorAll('figure svg'))"
        ".map((s) => [s.getBoundingClientRect().width, s.getBoundingClientRect().height]);"
    )
    assert len(sizes) == 3 and all(w > 300 and h > 100 for w, h in sizes), sizes
    texts = browser.execute_script(
        "return Array.from(document.querySelectorAll('figure svg text')).map((t) => t.textContent);"
    )
    assert "stage_4_short: map with free space (C)" in texts  # whole, not cut
