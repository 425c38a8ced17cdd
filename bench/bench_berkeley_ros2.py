"""Benchmark: the ROS 2 form of the Berkeley lab against its ROS 1 form, side by side in one run.

    python bench/bench_berkeley_ros2.py [--repeat 3] [--drive lab_room]

The whole `occugrid run berkeley` (bag reading, the node, the outputs) of one drive, the same
per-ray walk with the lab's own visualize in both forms: the ROS 2 package
(tests/submissions/berkeley_ros2/perray_walk, rclpy, rosidl-style messages) on
bags/berkeley_ros2/DRIVE (sqlite3) and the ROS 1 node (tests/submissions/berkeley/
perray_walk.py, rospy) on bags/berkeley/DRIVE.bag, interleaved `--repeat` times. Prints per form
the median CPU time of the process and wall time of the whole command, the CPU time inside the
scan callback and in visualize, their ROS 2 / ROS 1 ratios (the issue asks the ROS 2 runtime to
cost no more than the ROS 1 one), and whether both maps are equal. A measurement, not a test:
nothing here asserts.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from occugrid.cli import main as occugrid  # noqa: E402

FORMS = {
    "ROS 2": (ROOT / "tests" / "submissions" / "berkeley_ros2" / "perray_walk", "{drive}", "2"),
    "ROS 1": (ROOT / "tests" / "submissions" / "berkeley" / "perray_walk.py", "{drive}.bag", "1"),
}
BAG_FOLDERS = {"ROS 2": ROOT / "bags" / "berkeley_ros2", "ROS 1": ROOT / "bags" / "berkeley"}


def run_once(form: str, drive: str, out: Path) -> dict[str, float]:
    """One `occugrid run berkeley` in this process: its CPU and wall seconds and its stats."""
    solution, bag_name, ros = FORMS[form]
    bag = BAG_FOLDERS[form] / bag_name.format(drive=drive)
    argv = ["run", "berkeley", str(bag), "--solution", str(solution), "--out", str(out),
            "--ros", ros]  # fmt: skip
    cpu, wall = time.process_time(), time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        status = occugrid(argv)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    if status != 0:
        msg = f"{form}: occugrid exited {status}"
        raise SystemExit(msg)
    stats = json.loads((out / "stats.json").read_text())
    return {
        "cpu": cpu,
        "wall": wall,
        "callback_cpu": stats["callback_cpu_seconds"],
        "visualize": stats["visualize_seconds"],
        "scans": stats["scans"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of each form (default 3)")
    parser.add_argument("--drive", default="lab_room", help="lab_room or lab_room_nodrift")
    args = parser.parse_args()
    results: dict[str, list[dict[str, float]]] = {form: [] for form in FORMS}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeat):
            for form in FORMS:  # interleaved, so both see the same machine load
                out = Path(tmp) / f"{form[-1]}_{rep}"
                results[form].append(run_once(form, args.drive, out))
        maps = {f: np.load(Path(tmp) / f"{f[-1]}_0" / "map.npy") for f in FORMS}
    print(f"drive {args.drive}, {results['ROS 2'][0]['scans']:.0f} scans, {args.repeat} runs each")
    print(f"{'form':7} {'cpu s':>8} {'wall s':>8} {'callback cpu s':>15} {'visualize s':>12}")
    medians = {}
    for form, runs in results.items():
        medians[form] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        m = medians[form]
        print(
            f"{form:7} {m['cpu']:8.2f} {m['wall']:8.2f} {m['callback_cpu']:15.2f} "
            f"{m['visualize']:12.2f}"
        )
    ratio = {k: medians["ROS 2"][k] / medians["ROS 1"][k] for k in ("cpu", "wall", "callback_cpu")}
    print(
        f"ROS 2 / ROS 1: cpu {ratio['cpu']:.2f}, wall {ratio['wall']:.2f}, "
        f"callback cpu {ratio['callback_cpu']:.2f}"
    )
    print(f"maps equal: {bool(np.array_equal(maps['ROS 2'], maps['ROS 1']))}")


if __name__ == "__main__":
    main()
