"""Benchmark: what the replay viewer costs, side by side in one run.

    python bench/bench_viewer.py [--bag bags/kth/stage_4.bag] [--repeat 3] [--no-browser]

1. The capture: a DD2410 replay (the reference, and a per-cell solution written the way students
   write it) with and without the recorder that keeps the map's changes after every scan,
   interleaved; the CPU seconds of each and their ratio (the issue asks at most +10 %).
2. The page: its size for the bag (the bound is 5 MB) and the seconds to build it.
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


from grader.kth.grade import BagGrade  # noqa: E402
from grader.kth.viewer import capture_of_run, kth_view  # noqa: E402
from grader.viewer import viewer_html, write_viewer  # noqa: E402
from occugrid.assignments.kth import run_kth  # noqa: E402
from occugrid.sandbox_capture import KthRecorder  # noqa: E402

REFERENCE = ROOT / "reference_solution" / "kth" / "mapping.py"
PER_CELL = ROOT / "tests" / "submissions" / "kth" / "percell_c.py"
E_ONLY = ROOT / "tests" / "submissions" / "kth" / "e_only.py"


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
    parser.add_argument("--bag", type=Path, default=ROOT / "bags" / "kth" / "stage_4.bag")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-browser", action="store_true")
    args = parser.parse_args()

    capture_cost(args.bag, args.repeat)
    mine_recorder, right_recorder = KthRecorder(), KthRecorder()
    mine = run_kth(args.bag, E_ONLY, recorder=mine_recorder)
    right = run_kth(args.bag, REFERENCE, recorder=right_recorder)
    result = BagGrade(
        args.bag.stem,
        False,
        mine=capture_of_run(mine, mine_recorder),
        right=capture_of_run(right, right_recorder),
    )
    t0 = time.perf_counter()
    view = kth_view(args.bag, result, title=f"bench: e_only on {args.bag.stem}")
    page = viewer_html(view)
    built = time.perf_counter() - t0
    print(
        f"page of {args.bag.name} ({view.track.scans} scans, both maps and their diff): "
        f"{len(page.encode()) / 1e6:.2f} MB, built in {built:.2f} s"
    )
    if args.no_browser:
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = write_viewer(view, Path(tmp))
        slider_latency(path, view.track.scans)


if __name__ == "__main__":
    main()
