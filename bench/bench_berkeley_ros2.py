"""Benchmark: the ROS 2 form of the Berkeley lab against its ROS 1 form, and the ROS 2 reference
against the per-ray walk, side by side in one run.

    python bench/bench_berkeley_ros2.py [--repeat 3] [--drive lab_room]

1. The whole `occugrid run berkeley` (bag reading, the node, the outputs) of one drive, the same
   per-ray walk with the lab's own visualize in both forms: the ROS 2 package
   (tests/submissions/berkeley_ros2/perray_walk, rclpy, rosidl-style messages) on
   bags/berkeley_ros2/DRIVE (sqlite3) and the ROS 1 node (tests/submissions/berkeley/
   perray_walk.py, rospy) on bags/berkeley/DRIVE.bag, interleaved `--repeat` times. Prints per
   form the median CPU time of the process and wall time of the whole command, the CPU time
   inside the scan callback and in visualize, their ROS 2 / ROS 1 ratios (the ROS 2 runtime
   should cost no more than the ROS 1 one), and whether both maps are equal.
2. The ROS 2 reference (reference_solution/berkeley_ros2/mapping) against the same per-ray walk
   on bags/berkeley_ros2/DRIVE with random_downsample:=1.0, interleaved: the CPU time of each in
   sensor_callback (its visualize included) per scan and their ratio (the issue asks >= 20x),
   the wall time of the walk alone (the callback without visualize), and how far the two maps
   are apart.
3. The whole `occugrid run berkeley` of each shipped ROS 2 bag with the reference, as a user
   types it (a fresh process: interpreter start, imports, bag, node, outputs): median wall and
   CPU seconds (the issue asks under 3 s).

A measurement, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import os
import statistics
import subprocess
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


REFERENCE = ROOT / "reference_solution" / "berkeley_ros2" / "mapping"
ALL_RAYS = {"random_downsample": "1.0"}


def reference_against_walk(drive: str, repeat: int) -> None:
    """Part 2: the ROS 2 reference's sensor_callback against the per-ray walk's, interleaved."""
    from occugrid.assignments.berkeley_ros2 import run_berkeley_ros2  # noqa: PLC0415

    bag = BAG_FOLDERS["ROS 2"] / drive
    walk_package = FORMS["ROS 2"][0]
    quiet = contextlib.redirect_stderr(io.StringIO())
    with quiet:
        run_berkeley_ros2(bag, REFERENCE, overrides=ALL_RAYS)  # warm up numpy and the reader
    cpu: dict[str, list[float]] = {"reference": [], "per-ray walk": []}
    walk_wall: dict[str, list[float]] = {"reference": [], "per-ray walk": []}
    for _ in range(repeat):
        for name, solution in (("reference", REFERENCE), ("per-ray walk", walk_package)):
            with contextlib.redirect_stderr(io.StringIO()):
                run = run_berkeley_ros2(bag, solution, overrides=ALL_RAYS)
            cpu[name].append(run.callback_cpu_seconds)
            walk_wall[name].append(run.callback_seconds - run.visualize_seconds)
            if name == "reference":
                ours = run.grid
            else:
                theirs = run.grid
    med = {name: statistics.median(values) for name, values in cpu.items()}
    walk = {name: statistics.median(values) for name, values in walk_wall.items()}
    n = run.scans
    print(f"\nROS 2 sensor_callback on {drive}, {n} scans, every ray, median of {repeat}")
    for name in cpu:
        print(
            f"  {name:13} CPU {med[name] / n * 1e3:7.3f} ms/scan (visualize included), walk "
            f"alone {walk[name] / n * 1e3:7.3f} ms/scan wall"
        )
    print(
        f"  per-ray walk / reference: {med['per-ray walk'] / med['reference']:.1f}x CPU, "
        f"{walk['per-ray walk'] / walk['reference']:.1f}x wall of the walk alone"
    )
    assert ours is not None and theirs is not None
    touched = (ours != 0) | (theirs != 0)
    sign = (np.sign(np.round(ours, 9)) != np.sign(np.round(theirs, 9)))[touched]
    print(f"  maps: {touched.sum()} voxels touched, {sign.mean():.1%} of another sign")


def whole_runs(repeat: int) -> None:
    """Part 3: `occugrid run berkeley BAG --solution REFERENCE` of every shipped ROS 2 bag, each
    in a fresh process."""
    command = [sys.executable, "-m", "occugrid", "run", "berkeley"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    print(f"\noccugrid run berkeley BAG --solution {REFERENCE.relative_to(ROOT)}, a fresh process")
    with tempfile.TemporaryDirectory() as tmp:
        for bag, extra in itertools.product(
            sorted(p for p in BAG_FOLDERS["ROS 2"].iterdir() if p.is_dir()),
            ([], ["random_downsample:=1.0"]),
        ):
            wall, cpu = [], []
            for _ in range(repeat):
                before = os.times()
                started = time.perf_counter()
                subprocess.run(
                    [*command, str(bag), "--solution", str(REFERENCE), "--out", tmp, *extra],
                    env=env, check=True, capture_output=True,
                )  # fmt: skip
                wall.append(time.perf_counter() - started)
                after = os.times()
                cpu.append(
                    after.children_user - before.children_user
                    + after.children_system - before.children_system
                )  # fmt: skip
            rays = " ".join(extra) or "(the launch's random_downsample 0.1)"
            print(
                f"  {bag.name:20} {rays:37} wall {statistics.median(wall):5.2f} s, "
                f"CPU {statistics.median(cpu):5.2f} s (median of {repeat})"
            )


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
    reference_against_walk(args.drive, args.repeat)
    whole_runs(args.repeat)


if __name__ == "__main__":
    main()
