"""Benchmark: what the replay viewer costs, side by side in one run.

    python bench/bench_viewer.py [--lab kth|berkeley] [--bag BAG] [--repeat 3] [--no-browser]

1. The capture: a replay (DD2410: the reference and a per-cell solution written the way students
   write it, on stage_4.bag; Berkeley: the reference and the handout's per-ray walk, on the
   517-scan lab_room.bag with random_downsample 1.0) with and without the recorder that keeps
   the map's changes after every scan, interleaved; the CPU seconds of each and their ratio
   (the issue asks at most +10 %).
2. The page: its size for the bag (the bound is 5 MB) and the seconds to build it (Berkeley:
   bug_pose_ignored beside the reference).
3. In Chromium (Debian's, headless): the time from the slider's input event to the scan drawn,
   over every scan in random order (target: under 50 ms at stage 4).
A measurement, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


import grader.berkeley.viewer as berkeley_viewer  # noqa: E402
from grader.berkeley.grade import ReplayRun  # noqa: E402
from grader.kth.grade import BagGrade  # noqa: E402
from grader.kth.viewer import capture_of_run, kth_view  # noqa: E402
from grader.viewer import viewer_html, write_viewer  # noqa: E402
from occugrid.assignments.berkeley import run_berkeley  # noqa: E402
from occugrid.assignments.kth import run_kth  # noqa: E402
from occugrid.sandbox_capture import BerkeleyRecorder, KthRecorder  # noqa: E402

REFERENCE = ROOT / "reference_solution" / "kth" / "mapping.py"
PER_CELL = ROOT / "tests" / "submissions" / "kth" / "percell_c.py"
E_ONLY = ROOT / "tests" / "submissions" / "kth" / "e_only.py"
BERKELEY_REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"
BERKELEY_WALK = ROOT / "tests" / "submissions" / "berkeley" / "perray_walk.py"
BERKELEY_BUG = ROOT / "tests" / "submissions" / "berkeley" / "bug_pose_ignored.py"
EVERY_RAY = {"random_downsample": "1.0"}


def cpu_of_run(bag: Path, solution: Path, recorded: bool) -> float:
    t0 = time.process_time()
    run_kth(bag, solution, recorder=KthRecorder() if recorded else None)
    return time.process_time() - t0


def capture_cost(bag: Path, repeat: int) -> None:
    for solution in (REFERENCE, PER_CELL):
        bare, recorded = [], []
        for _ in range(repeat):
            bare.append(cpu_of_run(bag, solution, False))
            recorded.append(cpu_of_run(bag, solution, True))
        b, r = statistics.median(bare), statistics.median(recorded)
        print(
            f"capture of {solution.name}: {b:.3f} s CPU without per-scan maps, {r:.3f} s with "
            f"(+{100 * (r / b - 1):.1f} %), median of {repeat}"
        )


def cpu_of_berkeley_run(bag: Path, solution: Path, recorded: bool) -> float:
    recorder = BerkeleyRecorder() if recorded else None
    t0 = time.process_time()
    run_berkeley(bag, solution, overrides=EVERY_RAY, after_scan=recorder and recorder.after_scan)
    return time.process_time() - t0


def berkeley_capture_cost(bag: Path, repeat: int) -> None:
    for solution in (BERKELEY_REFERENCE, BERKELEY_WALK):
        bare, recorded = [], []
        for _ in range(repeat):
            bare.append(cpu_of_berkeley_run(bag, solution, False))
            recorded.append(cpu_of_berkeley_run(bag, solution, True))
        b, r = statistics.median(bare), statistics.median(recorded)
        print(
            f"capture of {solution.name} on {bag.name}: {b:.3f} s CPU without per-scan maps, "
            f"{r:.3f} s with ({100 * (r / b - 1):+.1f} %), median of {repeat}; fastest "
            f"{min(bare):.3f} s and {min(recorded):.3f} s "
            f"({100 * (min(recorded) / min(bare) - 1):+.1f} %: a busy machine slows, never speeds)"
        )
        # the recorder's own CPU time, which a busy machine's noise does not hide
        recorder, spent = BerkeleyRecorder(), [0.0]

        def timed(
            owner: object, scan: object, recorder: BerkeleyRecorder = recorder, spent=spent
        ) -> None:
            t0 = time.process_time()
            recorder.after_scan(owner, scan)
            spent[0] += time.process_time() - t0

        run_berkeley(bag, solution, overrides=EVERY_RAY, after_scan=timed)
        print(
            f"  the recorder itself: {1000 * spent[0]:.1f} ms CPU over {len(recorder.cells)} "
            f"scans ({100 * spent[0] / b:.2f} % of the run without it)"
        )


def berkeley_page(bag: Path) -> tuple[Path, object]:
    """The page of bug_pose_ignored beside the reference on `bag`: its view."""
    captures = []
    for solution in (BERKELEY_BUG, BERKELEY_REFERENCE):
        recorder = BerkeleyRecorder()
        run = run_berkeley(bag, solution, overrides=EVERY_RAY, after_scan=recorder.after_scan)
        captures.append(berkeley_viewer.capture_of_run(run, recorder))
    replay = ReplayRun(
        name=bag.stem,
        test="bench",
        bag=bag,
        mine=captures[0],
        right=captures[1],
        problem="",
        exact=False,
        bounds=(-10.0, 10.0, -10.0, 10.0),
    )
    t0 = time.perf_counter()
    view = berkeley_viewer.berkeley_view(replay, title=f"bench: bug_pose_ignored on {bag.stem}")
    page = viewer_html(view)
    built = time.perf_counter() - t0
    print(
        f"page of {bag.name} ({view.track.scans} scans, both maps and their diff, first "
        f"divergence {view.first_divergence}): {len(page.encode()) / 1e6:.2f} MB, built in "
        f"{built:.2f} s"
    )
    return bag, view


def slider_latency(page: Path, scans: int) -> None:
    from selenium import webdriver  # noqa: PLC0415
    from selenium.webdriver.chrome.options import Options  # noqa: PLC0415
    from selenium.webdriver.chrome.service import Service  # noqa: PLC0415
    from selenium.webdriver.support.ui import WebDriverWait  # noqa: PLC0415

    options = Options()
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1000"):
        options.add_argument(argument)
    options.binary_location = "/usr/bin/chromium"
    driver = webdriver.Chrome(options=options, service=Service("/usr/bin/chromedriver"))
    try:
        t0 = time.perf_counter()
        driver.get(page.as_uri())
        WebDriverWait(driver, 120).until(
            lambda d: d.find_element("id", "viewer").get_attribute("data-ready") == "true"
        )
        print(
            f"page ready (decoded, keyframes built, scan 0 drawn): {time.perf_counter() - t0:.2f} s"
        )
        order = list(range(scans))
        random.Random(0).shuffle(order)
        # the input event's handler draws synchronously; a forced layout read ends the frame's work
        times = driver.execute_script(
            """
            const slider = document.getElementById('scan-slider');
            const out = [];
            for (const i of arguments[0]) {
              const t0 = performance.now();
              slider.value = String(i);
              slider.dispatchEvent(new Event('input'));
              document.getElementById('map-mine').getContext('2d').getImageData(0, 0, 1, 1);
              out.push(performance.now() - t0);
            }
            return out;
            """,
            order,
        )
    finally:
        driver.quit()
    times.sort()
    median, p95 = statistics.median(times), times[int(0.95 * len(times))]
    print(
        f"slider to scan drawn, {len(times)} scans in random order: median {median:.1f} ms, "
        f"95th percentile {p95:.1f} ms, max {times[-1]:.1f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lab", choices=("kth", "berkeley"), default="kth")
    parser.add_argument("--bag", type=Path, default=None)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-browser", action="store_true")
    args = parser.parse_args()

    if args.lab == "berkeley":
        bag = args.bag or ROOT / "bags" / "berkeley" / "lab_room.bag"
        berkeley_capture_cost(bag, args.repeat)
        _, view = berkeley_page(bag)
    else:
        bag = args.bag or ROOT / "bags" / "kth" / "stage_4.bag"
        capture_cost(bag, args.repeat)
        view = kth_page(bag)
    if args.no_browser:
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = write_viewer(view, Path(tmp))
        slider_latency(path, view.track.scans)


def kth_page(bag: Path) -> object:
    """The page of e_only beside the reference on `bag`: its view."""
    mine_recorder, right_recorder = KthRecorder(), KthRecorder()
    mine = run_kth(bag, E_ONLY, recorder=mine_recorder)
    right = run_kth(bag, REFERENCE, recorder=right_recorder)
    result = BagGrade(
        bag.stem,
        False,
        mine=capture_of_run(mine, mine_recorder),
        right=capture_of_run(right, right_recorder),
    )
    t0 = time.perf_counter()
    view = kth_view(bag, result, title=f"bench: e_only on {bag.stem}")
    page = viewer_html(view)
    built = time.perf_counter() - t0
    print(
        f"page of {bag.name} ({view.track.scans} scans, both maps and their diff): "
        f"{len(page.encode()) / 1e6:.2f} MB, built in {built:.2f} s"
    )
    return view


if __name__ == "__main__":
    main()
