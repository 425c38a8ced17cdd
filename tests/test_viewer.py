"""The scan-by-scan replay viewer: its data survives the page's bound and validation, and in a real
browser (Debian's chromium, driven by selenium) the page opens at its #scan=N, its buttons land on
the grader's scans, and its canvases are the captured maps cell by cell, offline from file://."""

from __future__ import annotations

import base64
import io
import json
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from grader.capture_validation import CaptureError, Ragged, load_scan_changes
from grader.kth.grade import BagGrade, KthGrade, ReferenceRuns, grade_kth
from grader.kth.runs import partial_changes
from grader.kth.viewer import kth_geometry, kth_view, timeline, write_kth_viewers
from grader.report import kth_report_html
from grader.sandbox import Limits
from grader.viewer import (
    MapTimeline,
    ScanTrack,
    ViewerError,
    ViewerRun,
    _subsample,
    kept_scans,
    viewer_html,
    write_viewer,
)
from grader.viewer_mcap import write_replay_mcap
from occugrid import bags, paths
from occugrid.assignments.kth import COURSE, new_map
from occugrid.cli import main
from occugrid.commands.maps import make_kth_maps
from occugrid.render import kth_diff_rgb, kth_rgb
from occugrid.sandbox_capture import PARTIAL_FILE, KthRecorder

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ROOT / "tests" / "submissions" / "kth"
CRASHES = ROOT / "tests" / "submissions" / "kth_hostile" / "crashes_midrun.py"
CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
SHAPE = COURSE.shape


def _ragged(parts: list[list[int]], dtype: type) -> Ragged:
    offsets = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.int64)
    flat = np.array([v for p in parts for v in p], dtype=dtype)
    return Ragged(offsets, flat)


def _timeline(cells: list[list[int]], values: list[list[int]]) -> MapTimeline:
    return MapTimeline(-1, _ragged(cells, np.int32), _ragged(values, np.int8))


def _empty_track(scans: int) -> ScanTrack:
    return ScanTrack(
        stamps=np.arange(scans, dtype=np.int64) * 10**8,
        poses=np.zeros((scans, 3)),
        angles=np.zeros((scans, 2)),
        limits=np.tile([0.1, 3.5], (scans, 1)),
        range_offsets=np.zeros(scans + 1, dtype=np.int64),
        ranges=np.zeros(0, dtype=np.float32),
    )


# -- the data: bounded, subsampled faithfully, validated as hostile -----------------------------


def test_kept_scans_are_every_nth_the_last_and_those_the_buttons_point_at() -> None:
    assert kept_scans(10, 4, [5, None, 99]).tolist() == [0, 4, 5, 8, 9]
    assert kept_scans(0, 4, [0]).tolist() == []


def test_a_subsampled_timeline_rebuilds_each_kept_scans_map_exactly() -> None:
    full = _timeline([[0, 1], [1], [2, 3], [0], [3]], [[0, -2], [0], [-2, 0], [-128], [-1]])
    kept = np.array([0, 2, 4])
    sub = _subsample(full, kept, 4)
    assert [sub.state_after(i, 4).tolist() for i in range(3)] == [
        full.state_after(int(k), 4).tolist() for k in kept
    ]
    assert sub.state_after(2, 4).tolist() == [-128, 0, -2, -1]
    # kept scan 2 (scan 4) changed cell 0 at scan 3 and cell 3 at scan 4
    assert sub.changes.part(2).tolist() == [0, 3]


def test_a_page_over_its_bound_keeps_every_nth_scan_and_says_so() -> None:
    # each scan rewrites a window of 400 cells that slides on by 10 cells a scan, as a robot's
    # scans overlap: a page of one scan in N holds far less than N times fewer changes
    rng = np.random.default_rng(0)
    cells = [list(range(10 * k, 10 * k + 400)) for k in range(300)]
    values = [rng.choice([0, -2, -128], 400).tolist() for k in range(300)]
    view = ViewerRun(
        lab="kth",
        run="long",
        title="long",
        geometry=kth_geometry(COURSE),
        track=_empty_track(300),
        mine=_timeline(cells, values),
        right=None,
        first_divergence=123,
    )
    whole = viewer_html(view)
    bound = len(whole) * 6 // 10
    bounded = viewer_html(view, max_bytes=bound)
    assert len(bounded.encode()) <= bound
    # every 8th scan (38), the last (299) and the first divergence (123)
    assert "This run has 300 scans, too many for one page: it shows one scan in 8 (40 scans" in (
        bounded
    )
    assert "too many for one page" not in whole


def _write_changes(path: Path, **arrays: np.ndarray) -> Path:
    np.savez(path, allow_pickle=False, **arrays)
    return path


def test_scan_changes_outside_the_map_or_of_another_dtype_are_refused(tmp_path: Path) -> None:
    good = {
        "diff_offsets": np.array([0, 2, 3], dtype=np.int64),
        "diff_cells": np.array([5, 6, 7], dtype=np.int32),
        "diff_values": np.array([0, -2, 0], dtype=np.int8),
    }
    diffs, values = load_scan_changes(_write_changes(tmp_path / "ok.npz", **good), SHAPE)
    assert len(diffs) == 2 and values.part(0).tolist() == [0, -2]
    outside = good | {"diff_cells": np.array([5, 6, 90_000], dtype=np.int32)}
    with pytest.raises(CaptureError, match="cells outside the map"):
        load_scan_changes(_write_changes(tmp_path / "outside.npz", **outside), SHAPE)
    wide = good | {"diff_values": np.array([0, -2, 0], dtype=np.int64)}
    with pytest.raises(CaptureError, match="diff_values is int64, expected int8"):
        load_scan_changes(_write_changes(tmp_path / "wide.npz", **wide), SHAPE)
    overrun = good | {"diff_offsets": np.array([0, 2, 4], dtype=np.int64)}
    with pytest.raises(CaptureError, match="diff_offsets does not index diff_cells"):
        load_scan_changes(_write_changes(tmp_path / "overrun.npz", **overrun), SHAPE)
    odd = good | {"diff_values": np.array([0, 3, 0], dtype=np.int8)}
    with pytest.raises(CaptureError, match="not one cell value per changed cell"):
        load_scan_changes(_write_changes(tmp_path / "odd.npz", **odd), SHAPE, cell_values=True)


def test_a_pickled_partial_capture_gives_no_replay(tmp_path: Path) -> None:
    np.save(tmp_path / "x.npy", np.array([object()], dtype=object), allow_pickle=True)
    (tmp_path / "x.npy").rename(tmp_path / PARTIAL_FILE)
    assert partial_changes(tmp_path, SHAPE) is None


def test_a_run_whose_capture_failed_validation_gets_no_viewer_and_the_report_says_why(
    tmp_path: Path,
) -> None:
    problem = "its output could not be used: capture.npz: diff_cells holds cells outside the map"
    grade = KthGrade(tmp_path / "mapping.py", [BagGrade("stage_1", False, problem)], 0, "", "")
    entries, missing = write_kth_viewers(grade, [tmp_path / "stage_1.bag"], tmp_path)
    assert entries == []
    assert not (tmp_path / "viewers").exists()
    assert missing == {
        "stage_1": f"the run left no map to replay ({problem})",
    }
    report = kth_report_html(grade, entries, missing)
    assert "No replay viewer for this run: the run left no map to replay (its output" in report


def test_a_viewer_is_never_written_outside_the_viewers_folder(tmp_path: Path) -> None:
    view = ViewerRun(
        "kth", "../x", "t", kth_geometry(COURSE), _empty_track(0), _timeline([], []), None, None
    )
    with pytest.raises(ViewerError, match="cannot name a viewer page"):
        write_viewer(view, tmp_path)


# -- in a real browser ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three seconds of stage 4 (28 scans)."""
    bag = tmp_path_factory.mktemp("bags") / "stage_4_short.bag"
    assert main(["sim", "kth", "--stage", "4", "--duration", "3", "--out", str(bag)]) == 0
    return bag


@pytest.fixture(scope="module")
def graded(
    short_bag: Path, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, tuple[KthGrade, Path]]:
    """e_only and a submission that crashes in its fifth scan, graded in the sandbox, each with
    its viewers written."""
    references = ReferenceRuns(
        paths.reference_solution("kth"), tmp_path_factory.mktemp("cache"), Limits()
    )
    found = {}
    for name, solution in (("e_only", KNOWN / "e_only.py"), ("crash", CRASHES)):
        out = tmp_path_factory.mktemp(name)
        grade = grade_kth(solution, [short_bag], references)
        entries, missing = write_kth_viewers(grade, [short_bag], out)
        assert missing == {}
        assert entries[0]["path"] == "viewers/stage_4_short.html"
        found[name] = (grade, out)
    return found


@pytest.fixture(scope="module")
def browser():
    """Debian's chromium through its chromedriver, headless, with the network off (DevTools'
    offline emulation); never a browser or driver selenium would download."""
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.options import Options  # noqa: PLC0415
    from selenium.webdriver.chrome.service import Service  # noqa: PLC0415

    if not (CHROMIUM.is_file() and CHROMEDRIVER.is_file()):
        pytest.skip("needs Debian's chromium and chromium-driver (apt-get install them)")
    options = Options()
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1000"):
        options.add_argument(argument)
    options.binary_location = str(CHROMIUM)
    driver = webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
    offline = {"offline": True, "latency": 0, "downloadThroughput": 0, "uploadThroughput": 0}
    driver.execute_cdp_cmd("Network.enable", {})
    driver.execute_cdp_cmd("Network.emulateNetworkConditions", offline)
    yield driver
    driver.quit()


def _open(driver, page: Path, scan: int | None = None) -> None:
    from selenium.webdriver.support.ui import WebDriverWait  # noqa: PLC0415

    driver.get(page.as_uri() + ("" if scan is None else f"#scan={scan}"))
    driver.refresh()  # a new fragment on the same page only fires hashchange; start afresh
    WebDriverWait(driver, 60).until(
        lambda d: d.find_element("id", "viewer").get_attribute("data-ready") != "false"
    )
    assert driver.find_element("id", "viewer").get_attribute("data-ready") == "true"


def _shown(driver) -> str:
    return driver.find_element("id", "viewer").get_attribute("data-scan")


def _canvas(driver, key: str) -> np.ndarray:
    url = driver.execute_script(f"return document.getElementById('map-{key}').toDataURL()")
    png = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def test_the_page_opens_at_the_scan_its_fragment_names(graded, browser) -> None:
    _, out = graded["e_only"]
    _open(browser, out / "viewers" / "stage_4_short.html", 11)
    assert _shown(browser) == "11"
    info = browser.find_element("id", "info").text
    assert info.startswith("scan 11 of 28 (index from 0) · stamp ")
    assert browser.find_element("id", "frames").text == (
        "map frame: odom · odometry: odom → base_footprint · laser: base_scan"
    )


def test_arrow_keys_step_one_scan_each_way(graded, browser) -> None:
    from selenium.webdriver.common.keys import Keys  # noqa: PLC0415

    _, out = graded["e_only"]
    _open(browser, out / "viewers" / "stage_4_short.html", 11)
    body = browser.find_element("tag name", "body")
    body.send_keys(Keys.ARROW_RIGHT, Keys.ARROW_RIGHT)
    assert _shown(browser) == "13"
    body.send_keys(Keys.ARROW_LEFT)
    assert _shown(browser) == "12"
    assert browser.execute_script("return location.hash") == "#scan=12"


def test_the_first_divergence_button_lands_on_the_graders_scan(graded, browser) -> None:
    grade, out = graded["e_only"]
    comparison = grade.bags[0].comparison
    assert grade.grade == "E"
    first = comparison.c_map.first_scan
    assert first is not None
    _open(browser, out / "viewers" / "stage_4_short.html", 20)
    root = browser.find_element("id", "viewer")
    assert root.get_attribute("data-first-divergence") == str(first)
    browser.find_element("id", "first-divergence").click()
    assert _shown(browser) == str(first)
    browser.find_element("id", "first-wrong-update").click()
    assert _shown(browser) == str(comparison.updates.first_scan)


def test_the_canvases_are_the_captured_maps_cell_by_cell(graded, browser) -> None:
    grade, out = graded["e_only"]
    bag = grade.bags[0]
    scan = 17
    _open(browser, out / "viewers" / "stage_4_short.html", scan)
    assert _shown(browser) == str(scan)
    size = SHAPE[0] * SHAPE[1]
    mine = timeline(bag.mine).state_after(scan, size).reshape(SHAPE)
    right = timeline(bag.right).state_after(scan, size).reshape(SHAPE)
    assert np.count_nonzero(mine != right) > 1000  # an E solution: no free space
    assert np.array_equal(_canvas(browser, "mine"), kth_rgb(mine))
    assert np.array_equal(_canvas(browser, "right"), kth_rgb(right))
    assert np.array_equal(_canvas(browser, "diff"), kth_diff_rgb(mine, right))
    # the last scan's maps are the captures' final maps
    _open(browser, out / "viewers" / "stage_4_short.html", 27)
    assert np.array_equal(_canvas(browser, "mine"), kth_rgb(bag.mine.final))
    assert np.array_equal(_canvas(browser, "right"), kth_rgb(bag.right.final))


def test_the_page_fetches_nothing_with_the_network_off(graded, browser) -> None:
    _, out = graded["e_only"]
    page = out / "viewers" / "stage_4_short.html"
    _open(browser, page, 3)
    assert browser.execute_script("return performance.getEntriesByType('resource').length") == 0
    text = page.read_text()
    assert "http://" not in text and "https://" not in text
    assert "@font-face" not in text


def test_a_crashed_run_is_replayed_up_to_its_crash(graded, browser) -> None:
    grade, out = graded["crash"]
    assert grade.bags[0].partial is not None
    _open(browser, out / "viewers" / "stage_4_short.html", 20)
    # the fifth scan (index 4) raised: the page ends there, with the map of scan 3
    assert _shown(browser) == "4"
    assert browser.find_element("id", "scan-slider").get_attribute("max") == "4"
    message = browser.find_element("id", "crash-message").text
    assert message.startswith("The run crashed in scan 4:")
    assert "RuntimeError: the fifth scan broke me" in message
    mine = timeline_of_partial(grade.bags[0]).state_after(3, SHAPE[0] * SHAPE[1])
    assert np.array_equal(_canvas(browser, "mine"), kth_rgb(mine.reshape(SHAPE)))


def timeline_of_partial(bag: BagGrade) -> MapTimeline:
    assert bag.partial is not None
    return MapTimeline(-1, *bag.partial)


def test_a_run_with_no_scans_says_so(tmp_path: Path, browser) -> None:
    view = ViewerRun(
        "kth",
        "empty",
        "empty",
        kth_geometry(COURSE),
        _empty_track(0),
        _timeline([], []),
        None,
        None,
    )
    _open(browser, write_viewer(view, tmp_path))
    assert "This run has no scans" in browser.find_element("id", "empty").text
    assert browser.find_element("id", "viewer").get_attribute("data-first-divergence") == "none"


def test_check_writes_viewers_whose_first_divergence_is_the_graders(
    graded, short_bag: Path, tmp_path: Path, browser
) -> None:
    """`occugrid check` (no reference: the shipped replay.npz) of the E-only submission."""
    grade, _ = graded["e_only"]
    maps = tmp_path / "maps"
    # what `occugrid maps kth` ships but the known mistakes' maps, which these pages never read
    make_kth_maps(short_bag, paths.reference_solution("kth"), maps / short_bag.stem, mistakes=False)
    out = tmp_path / "check"
    args = ["check", "kth", "--solution", str(KNOWN / "e_only.py"), "--out", str(out)]
    with redirect_stdout(io.StringIO()) as printed:
        assert main([*args, "--bags", str(short_bag), "--maps", str(maps), "--export", "mcap"]) == 0
    page = out / "viewers" / "stage_4_short.html"
    assert bags.message_counts(out / "viewers" / "stage_4_short_replay")["/reference/map"] == 28
    assert f"wrote {page}: your map beside the correct one" in printed.getvalue()
    first = grade.bags[0].comparison.c_map.first_scan
    assert f"(first wrong after scan {first})" in printed.getvalue()
    report = (out / "report.html").read_text()
    assert f"href='viewers/stage_4_short.html#scan={first}'" in report
    _open(browser, page, 9)
    browser.find_element("id", "first-divergence").click()
    assert _shown(browser) == str(first)


def test_grade_lists_its_viewers_in_results_and_links_them_from_the_report(
    short_bag: Path, tmp_path: Path
) -> None:
    out = tmp_path / "graded"
    args = ["grade", "kth", str(KNOWN / "e_only.py"), "--out", str(out), "--bags", str(short_bag)]
    with redirect_stdout(io.StringIO()):
        assert main(args) == 0
    results = json.loads((out / "results.json").read_text())
    entries = results["extra_data"]["viewers"]
    assert entries == [
        {"run": "stage_4_short", "path": "viewers/stage_4_short.html", "first_divergence": 0}
    ]
    assert (out / entries[0]["path"]).is_file()
    assert "href='viewers/stage_4_short.html#scan=0'" in (out / "report.html").read_text()
    failed = [t for t in results["tests"] if t["status"] == "failed"]
    assert failed and all(
        "run `occugrid check kth` on your solution and open check/viewers/stage_4_short.html"
        in t["output"]
        for t in failed
    )


def test_the_mcap_export_reads_back_as_the_replay(graded, short_bag: Path, tmp_path: Path) -> None:
    grade, _ = graded["e_only"]
    bag = grade.bags[0]
    view = kth_view(short_bag, bag, title="e_only")
    replay = write_replay_mcap(view, tmp_path)
    assert replay == tmp_path / "viewers" / "stage_4_short_replay"
    assert bags.message_counts(replay) == {
        "/tf": 28,
        "/scan": 28,
        "/student/map": 28,
        "/reference/map": 28,
        "/student/map_updates": 28,
    }
    records = list(bags.read_messages(replay))
    maps = [r.msg for r in records if r.topic == "/student/map"]
    reference = [r.msg for r in records if r.topic == "/reference/map"]
    assert maps[-1].info.width == 300 and maps[-1].info.origin.position.x == -3.75
    assert np.array_equal(np.array(maps[-1].data, dtype=np.int8), bag.mine.final.reshape(-1))
    assert np.array_equal(np.array(reference[-1].data, dtype=np.int8), bag.right.final.reshape(-1))
    size = SHAPE[0] * SHAPE[1]
    assert np.array_equal(np.array(maps[9].data), timeline(bag.mine).state_after(9, size))
    updates = [r.msg for r in records if r.topic == "/student/map_updates"]
    assert [[u.x, u.y, u.width, u.height] for u in updates] == bag.mine.update_rects.tolist()
    scans = [r.msg for r in records if r.topic == "/scan"]
    assert scans[3].header.frame_id == "base_scan"
    assert len(scans[3].ranges) == 90
    tf = [r.msg for r in records if r.topic == "/tf"][3].transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_scan")
    assert tf.transform.translation.x == pytest.approx(view.track.poses[3][0])


def test_the_recorder_keeps_every_occupied_write_of_a_per_cell_solution() -> None:
    """Its scalar free writes are skipped unread (they cost a per-cell solution's capture 3x);
    an occupied one, as a Python int or a numpy int8, and any array write are still read."""
    grid_map = new_map()
    recorder = KthRecorder()
    for x, y, value in ((1, 0, 0), (2, 0, -2), (3, 0, np.int8(-2)), (4, 0, -1), (5, 0, True)):
        grid_map[x, y] = value
        recorder.on_write(grid_map, x, y, value)
    grid_map[[6, 7], 0] = np.array([-2, 0], dtype=np.int8)
    recorder.on_write(grid_map, [6, 7], 0, np.array([-2, 0], dtype=np.int8))
    recorder.after_scan(0, grid_map)
    assert recorder.occupied_cells[0].tolist() == [2, 3, 6]
    assert recorder.diff_cells[0].tolist() == [1, 2, 3, 5, 6, 7]
