"""The Berkeley replay viewer: `occugrid check berkeley` on known buggy packages (ROS 1 and ROS 2)
writes a page per targeted scan and per bag, and in a real browser (Debian's chromium, driven by
selenium, offline from file://) the first-divergence button lands on the grader's scan, the
canvases are the captured log-odds maps voxel by voxel, the readout under the pointer is the
captured value, and a node that died in scan 4 has a page that ends there."""

from __future__ import annotations

import base64
import dataclasses
import gzip
import html
import io
import json
import shutil
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from test_viewer import _canvas, _open, _shown, browser  # noqa: F401  # the browser fixture

from grader.berkeley.check import check_berkeley, write_check_files
from grader.berkeley.checkpoint2 import (
    BAG_TOLERANCE,
    SIGN_TOLERANCE,
    bag_disagreement,
    bag_within,
)
from grader.berkeley.grade import BagResult, BerkeleyGrade
from grader.berkeley.viewer import STEP, berkeley_view, write_berkeley_viewers
from grader.capture_validation import Ragged
from grader.classwork.class_page import roster_rows
from grader.report import berkeley_diff_rgb, berkeley_report_html
from grader.results import berkeley_results
from occugrid.cli import main
from occugrid.commands.grade import write_berkeley_grade_files
from occugrid.commands.maps import make_berkeley_maps
from occugrid.render import berkeley_map_rgb

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "berkeley"
CRASHES = ROOT / "tests" / "submissions" / "berkeley_ros2_hostile" / "crashes_at_fifth_scan.py"
SCENARIO_MAPS = ROOT / "correct_maps" / "berkeley" / "scenarios"
BAG = "drive_short"
EXACT = 1e-9


def _kit_maps(tmp: Path, bag: Path, ros: int) -> Path:
    """Correct maps of `bag` as `occugrid maps berkeley` makes them (the map and its per-scan
    replay), beside the kit's shipped scenario maps; no known mistakes' maps (no hints)."""
    maps = tmp / f"maps{ros}"
    make_berkeley_maps(bag, ROOT / "reference_solution" / ("berkeley" if ros == 1 else
                       "berkeley_ros2") / "mapping", maps / BAG, ros=ros)  # fmt: skip
    if ros == 1:
        (maps / "scenarios").symlink_to(SCENARIO_MAPS)
    return maps


@pytest.fixture(scope="module")
def checked(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[BerkeleyGrade, Path]]:
    """bug_position_not_added (ROS 1: its rays start at the fixed frame's origin, right while the
    robot turns on the spot where it started) and a ROS 2 package that dies in scan 4, each
    checked on 8 s of the lab room drive (40 scans), its files written as `check` writes them."""
    tmp = tmp_path_factory.mktemp("berkeley-viewer")
    found = {}
    for name, solution, ros, fmt in (
        ("position", KNOWN / "bug_position_not_added.py", 1, "ros1"),
        ("crash", CRASHES, 2, "mcap"),
    ):
        bag = tmp / (f"{BAG}.bag" if fmt == "ros1" else BAG)
        args = ["sim", "berkeley", "--duration", "8", "--out", str(bag)]
        with redirect_stdout(io.StringIO()):
            assert main([*args, "--format", fmt]) == 0
        grade = check_berkeley(solution, [bag], _kit_maps(tmp, bag, ros), ros=ros)
        out = tmp / name
        write_check_files(grade, out)
        found[name] = (grade, out)
    return found


def _replay(grade: BerkeleyGrade, name: str):
    return next(r for r in grade.replays if r.name == name)


def _passes(mine, right, scan: int) -> bool:
    """Whether the bag test passes on the two records' maps after `scan`."""
    counts = bag_disagreement(mine.state_after(scan), right.state_after(scan))
    return bag_within(counts, BAG_TOLERANCE, SIGN_TOLERANCE)


def _first_apart(mine, right) -> int | None:
    """The scan from which the bag test fails after every scan, from the two records."""
    verdicts = [_passes(mine, right, k) for k in range(min(mine.scans, right.scans))]
    if verdicts[-1]:
        return None
    return len(verdicts) - next(i for i, ok in enumerate(reversed(verdicts)) if ok)


def test_check_writes_a_viewer_per_targeted_scan_and_bag_linked_from_the_report(checked) -> None:
    grade, out = checked["position"]
    names = sorted(p.stem for p in (out / "viewers").glob("*.html"))
    assert names == sorted([BAG, *(r.name for r in grade.replays if r.exact)])
    assert len(names) == 9  # eight targeted scans and the bag
    replay = _replay(grade, BAG)
    first = _first_apart(replay.mine.scan_changes, replay.right.scan_changes)
    # right while the robot turns where it started, wrong for good once it drives off
    assert first == 37
    assert _passes(replay.mine.scan_changes, replay.right.scan_changes, first - 1)
    report = (out / "report.html").read_text()
    assert f"href='viewers/{BAG}.html#scan={first}'" in report
    assert f"it opens at scan {first}, where your map first differs" in report


def test_the_first_divergence_button_lands_on_the_graders_scan(checked, browser) -> None:  # noqa: F811
    grade, out = checked["position"]
    replay = _replay(grade, BAG)
    first = _first_apart(replay.mine.scan_changes, replay.right.scan_changes)
    _open(browser, out / "viewers" / f"{BAG}.html", 39)
    root = browser.find_element("id", "viewer")
    assert root.get_attribute("data-first-divergence") == str(first)
    assert _shown(browser) == "39"
    browser.find_element("id", "first-divergence").click()
    assert _shown(browser) == str(first)
    assert browser.execute_script("return location.hash") == f"#scan={first}"


def test_the_canvases_are_the_captured_log_odds_maps_voxel_by_voxel(checked, browser) -> None:  # noqa: F811
    grade, out = checked["position"]
    replay = _replay(grade, BAG)
    mine, right = replay.mine.scan_changes, replay.right.scan_changes
    for scan in (5, 39):
        _open(browser, out / "viewers" / f"{BAG}.html", scan)
        a, b = mine.state_after(scan), right.state_after(scan)
        assert np.array_equal(_canvas(browser, "mine"), berkeley_map_rgb(a))
        assert np.array_equal(_canvas(browser, "right"), berkeley_map_rgb(b))
        assert np.array_equal(_canvas(browser, "diff"), berkeley_diff_rgb(a, b, STEP))
    # the last scan's maps are the graded ones
    (result,) = grade.of(BagResult)
    assert np.array_equal(a, result.mine) and np.array_equal(b, result.right)
    assert int((np.abs(a - b) > STEP + EXACT).sum()) == result.beyond_step > 0
    # a targeted scan's page: the 45-degree ray, after its one scan
    scenario = _replay(grade, "ray_at_45_degrees")
    _open(browser, out / "viewers" / "ray_at_45_degrees.html", 0)
    expected = scenario.right.scan_changes.state_after(0)
    assert np.array_equal(_canvas(browser, "right"), berkeley_map_rgb(expected))


def test_the_readout_under_the_pointer_is_the_captured_log_odds(checked, browser) -> None:  # noqa: F811
    from selenium.webdriver.common.action_chains import ActionChains  # noqa: PLC0415

    grade, out = checked["position"]
    replay = _replay(grade, BAG)
    scan = 39
    a = replay.mine.scan_changes.state_after(scan)
    b = replay.right.scan_changes.state_after(scan)
    ii, jj = (int(v) for v in np.argwhere(np.abs(a - b) > STEP)[0])  # a voxel where they part
    _open(browser, out / "viewers" / f"{BAG}.html", scan)
    overlay = browser.find_element("id", "overlay-mine")
    width, height = overlay.size["width"], overlay.size["height"]
    x_num, y_num = a.shape
    # the voxel's centre, from the overlay's centre (+y up on the page)
    dx = (ii + 0.5) / x_num * width - width / 2
    dy = (y_num - jj - 0.5) / y_num * height - height / 2
    ActionChains(browser).move_to_element_with_offset(overlay, int(dx), int(dy)).perform()
    root = browser.find_element("id", "viewer")
    assert root.get_attribute("data-pointer") == f"{ii},{jj}"
    assert float(root.get_attribute("data-pointer-mine")) == a[ii, jj]
    assert float(root.get_attribute("data-pointer-right")) == b[ii, jj]
    assert browser.find_element("id", "pointer").text == (
        f"cell ({ii}, {jj}) · yours log-odds {a[ii, jj]:.4f} · reference log-odds {b[ii, jj]:.4f}"
    )


def test_a_ros2_node_that_died_in_scan_4_has_a_page_that_ends_there(checked, browser) -> None:  # noqa: F811
    grade, out = checked["crash"]
    replay = _replay(grade, BAG)
    assert replay.mine.failure == "crashed" and replay.mine.scan_changes.scans == 5
    page = out / "viewers" / f"{BAG}.html"
    _open(browser, page, 30)  # past the crash: the page shows the last scan it has
    assert _shown(browser) == "4"
    slider = browser.find_element("id", "scan-slider")
    assert slider.get_attribute("max") == "4"
    browser.find_element("id", "crash").click()
    assert _shown(browser) == "4"
    message = browser.find_element("id", "crash-message").text
    assert message.startswith("The run crashed in scan 4:")
    assert "IndexError" in message
    info = browser.find_element("id", "info").text
    assert "your node crashed in this scan's callback" in info
    # the map as the dying callback left it, beside the reference's after scan 4
    mine = replay.mine.scan_changes.state_after(4)
    assert np.array_equal(_canvas(browser, "mine"), berkeley_map_rgb(mine))
    assert browser.find_element("tag name", "h1").text.startswith(
        "Berkeley lab 6 (ROS 2 form) replay: crashes_at_fifth_scan.py on"
    )


def test_a_record_that_failed_validation_gets_no_viewer_and_the_report_says_why(
    checked, tmp_path: Path
) -> None:
    grade, _ = checked["position"]
    problem = "scans.npz: scan_cells holds cells outside the map"
    replays = [
        dataclasses.replace(
            r, mine=dataclasses.replace(r.mine, scan_changes=None, scan_problem=problem)
        )
        if r.name == BAG
        else r
        for r in grade.replays
    ]
    broken = dataclasses.replace(grade, replays=replays)
    entries, missing = write_berkeley_viewers(broken, tmp_path)
    assert BAG not in {e["run"] for e in entries} and len(entries) == 8
    assert not (tmp_path / "viewers" / f"{BAG}.html").exists()
    assert missing == {BAG: f"the run's map after each scan cannot be shown: {problem}"}
    report = berkeley_report_html(broken, "self-check", entries, missing)
    why = html.escape(f"the run's map after each scan cannot be shown: {problem}")
    assert f"<p class='viewer'>No replay viewer for this run: {why}</p>" in report
    assert "href='viewers/ray_along_x.html" in report  # the targeted scans keep theirs


def test_each_failed_map_test_says_how_to_see_its_viewer_and_results_list_them(checked) -> None:
    grade, out = checked["position"]
    results = berkeley_results(grade)
    (bag_test,) = [t for t in results["tests"] if t["extra_data"]["id"] == f"bag/{BAG}"]
    assert bag_test["status"] == "failed"
    assert bag_test["output"].endswith(
        "run `occugrid check berkeley` on your solution and open "
        f"check/viewers/{BAG}.html in a browser."
    )
    passed = [t for t in results["tests"] if t["status"] == "passed"]
    assert passed and not any("occugrid check" in t["output"] for t in passed)
    entries, _ = write_berkeley_viewers(grade, out)
    entry = next(e for e in entries if e["run"] == BAG)
    assert entry == {
        "run": BAG,
        "path": f"viewers/{BAG}.html",
        "first_divergence": entry["first_divergence"],
    }
    assert isinstance(entry["first_divergence"], int)
    assert json.loads(json.dumps(entries)) == entries


def test_the_class_page_links_a_berkeley_students_viewers(checked, tmp_path: Path) -> None:
    grade, _ = checked["position"]
    student = tmp_path / "alice"
    write_berkeley_grade_files(grade, student)
    results = json.loads((student / "results.json").read_text())
    (row,) = roster_rows(tmp_path, ["alice"], {"alice": results})
    first = next(e for e in results["extra_data"]["viewers"] if e["run"] == BAG)
    assert (BAG, f"alice/viewers/{BAG}.html#scan={first['first_divergence']}") in row.viewers
    assert len(row.viewers) == 9


def _page_meta(page: Path) -> dict:
    """The meta of a page's embedded replay, decoded as the page's script decodes it."""
    text = page.read_text()
    start = text.index("<script id='viewer-data' type='application/octet-stream'>")
    blob = gzip.decompress(base64.b64decode(text[start:].split(">", 1)[1].split("<", 1)[0]))
    length = int.from_bytes(blob[:4], "little")
    return json.loads(blob[4 : 4 + length])["meta"]


def test_run_viewer_of_a_kit_bag_parts_where_the_check_does(
    checked, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a kit as a student has it: the template, and the correct maps of the drive
    grade, out = checked["position"]
    kit = tmp_path / "kit"
    shutil.copytree(ROOT / "student_template" / "berkeley", kit / "student_template" / "berkeley")
    (kit / "correct_maps").mkdir()
    (kit / "correct_maps" / "berkeley").symlink_to(out.parent / "maps1")
    monkeypatch.setenv("OCCUGRID_ROOT", str(kit))
    bag = _replay(grade, BAG).bag
    args = ["run", "berkeley", str(bag), "--solution", str(KNOWN / "bug_position_not_added.py")]
    with redirect_stdout(io.StringIO()) as printed:
        assert (
            main([*args, "--out", str(tmp_path / "run"), "--viewer", "random_downsample:=1.0"]) == 0
        )
    page = tmp_path / "run" / "viewers" / f"{BAG}.html"
    assert f"wrote {page}" in printed.getvalue()
    meta, checked_meta = _page_meta(page), _page_meta(out / "viewers" / f"{BAG}.html")
    assert meta["has_reference"] and meta["scans"] == checked_meta["scans"] == 40
    assert meta["first_divergence"] == checked_meta["first_divergence"] is not None
    assert "The correct map is the kit's for drive_short" in meta["notes"][0]
    # without the shipped maps: the run alone, and the page says why
    (kit / "correct_maps" / "berkeley").unlink()
    with redirect_stdout(io.StringIO()):
        assert main([*args, "--out", str(tmp_path / "alone"), "--viewer"]) == 0
    alone = _page_meta(tmp_path / "alone" / "viewers" / f"{BAG}.html")
    assert not alone["has_reference"] and alone["first_divergence"] is None
    assert alone["notes"][0].startswith("No per-scan reference for this run")


def test_a_node_that_stopped_early_without_failing_is_said_to(checked) -> None:
    # a hurried student's callback calls sys.exit() once it has "seen enough": status None
    grade, _ = checked["position"]
    replay = _replay(grade, BAG)
    full = replay.mine.scan_changes
    offsets = full.cells.offsets[:11]
    cells = Ragged(offsets, full.cells.flat[: offsets[-1]])
    early = dataclasses.replace(
        full, cells=cells, values=Ragged(offsets, full.values.flat[: offsets[-1]])
    )
    mine = dataclasses.replace(replay.mine, scan_changes=early, scans=10)
    view = berkeley_view(dataclasses.replace(replay, mine=mine), title="early")
    assert view.crash_scan is None and view.mine.scans == 10 and view.track.scans == 40
    assert view.notes[-1] == (
        "Your node's callback ran on 10 of the bag's 40 scans: after scan 9 your map stays as "
        "it was (did the node stop early, or subscribe to another topic?)."
    )


def test_export_mcap_writes_each_replay_as_a_ros2_bag_that_reads_back(
    checked, tmp_path: Path
) -> None:
    from rosbags.highlevel import AnyReader  # noqa: PLC0415

    grade, _ = checked["position"]
    entries, missing = write_berkeley_viewers(grade, tmp_path, mcap=True)
    assert len(entries) == 9
    assert missing == {}
    replays = sorted(p.name for p in (tmp_path / "viewers").glob("*_replay"))
    assert replays == sorted(f"{e['run']}_replay" for e in entries)
    replay = _replay(grade, BAG)
    mine, right = replay.mine.scan_changes, replay.right.scan_changes
    x_num, y_num = mine.shape
    maps: dict[str, list] = {"/student/map": [], "/reference/map": []}
    counts: dict[str, int] = {}
    with AnyReader([tmp_path / "viewers" / f"{BAG}_replay"]) as reader:
        for conn, _, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic in maps:
                maps[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    assert counts == {"/tf": 40, "/scan": 40, "/student/map": 40, "/reference/map": 40}
    last = maps["/student/map"][-1]
    assert (last.info.width, last.info.height) == (x_num, y_num)
    assert last.header.frame_id == "odom"
    # voxel (ii, jj) is the grid's cell x = ii, y = jj: P(occupied) in percent
    for side, record in (("/student/map", mine), ("/reference/map", right)):
        log_odds = record.state_after(39)
        data = np.asarray(maps[side][-1].data, dtype=np.int8).reshape(y_num, x_num)
        ii, jj = np.unravel_index(np.argmax(log_odds), log_odds.shape)
        assert log_odds[ii, jj] > 0
        assert data[jj, ii] == round(100 / (1 + np.exp(-log_odds[ii, jj])))
        assert np.all(data.T[log_odds == 0.0] == 50)
        assert np.array_equal(data.T, np.round(100 - 100 / (1 + np.exp(log_odds))))
