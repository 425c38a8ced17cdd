"""Benchmark: the Berkeley reference vs the handout's per-ray Python walk, side by side in one run.

    python bench/bench_berkeley.py [--bag bags/berkeley/lab_room.bag] [--repeat 3]

Both run the same bag through `occugrid run berkeley`'s runner with random_downsample:=1.0,
interleaved. Prints the time each spends in SensorCallback, as CPU time (steady on a busy
machine) and wall time, and in the walk alone (without Visualize); their ratio (the issue asks
>= 20x); the share of the TF lookup both pay; how far the two maps are apart; and the time of one
Visualize per scan on the default 25 x 25 grid and on a 200 x 200 grid, for the reference and for
the lab's given Visualize. A measurement, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from occugrid.assignments.berkeley import run_berkeley  # noqa: E402
from occugrid.ros import SITE_DIR, node  # noqa: E402
from occugrid.ros.launch import load_launch  # noqa: E402

REFERENCE = ROOT / "reference_solution" / "berkeley" / "mapping"
TEMPLATE = ROOT / "student_template" / "berkeley" / "mapping"
PER_RAY = ROOT / "tests" / "submissions" / "berkeley" / "perray_walk.py"
ALL_RAYS = {"random_downsample": "1.0"}


def synthetic_bag(folder: Path) -> Path:
    """The tests' hand-made drive through a 4 m room, when the kit's bags are not there."""
    sys.path.insert(0, str(ROOT / "tests"))
    import berkeley_bags  # noqa: PLC0415

    return berkeley_bags.write(folder / "drive.bag", berkeley_bags.drive_records(steps=150))


def pose_only(folder: Path) -> Path:
    """The reference cut short after its TF lookup and checks: what every solution pays."""
    path = folder / "pose_only" / "occupancy_grid_2d.py"
    if not path.exists():
        path.parent.mkdir()
        source = (REFERENCE / "src" / "occupancy_grid_2d.py").read_text()
        cut = "        # Update every voxel each kept ray passes"
        path.write_text(source.replace(cut, "        return\n" + cut, 1))
        shutil.copy(REFERENCE / "src" / "ray_updates.py", path.parent)  # the core it imports
    return path


def load_class(path: Path, name: str) -> type:
    if SITE_DIR not in sys.path:
        sys.path.insert(0, SITE_DIR)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(path.parent))  # as rosrun has it: the reference imports ray_updates
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(path.parent))
    return module.OccupancyGrid2d


def visualize_seconds(size: int, grid: np.ndarray, calls: int, lab: bool) -> float:
    """CPU seconds per Visualize of the reference (or, with `lab`, of the lab's given Visualize run
    on the same object) on a size x size grid whose map changes where a scan would change it
    (the voxels `grid`, scaled to this size, holds as touched, a few at a time)."""
    import rospy  # noqa: PLC0415  # from SITE_DIR

    overrides = {"x_num": str(size), "y_num": str(size)}
    master = node.reset()
    master.params.update(load_launch(TEMPLATE / "launch" / "demo.launch", overrides).params)
    master.configure_node("/mapper")
    master.record_published = False  # as the runner: no copy of every cube list
    rospy.init_node("mapping_node")
    mapper = load_class(REFERENCE / "src" / "occupancy_grid_2d.py", f"bench_ref_{size}")()
    assert mapper.Initialize()
    visualize = load_class(TEMPLATE / "src" / "occupancy_grid_2d.py", "bench_lab").Visualize
    rng = np.random.default_rng(0)
    touched = np.flatnonzero(np.kron(grid != 0, np.ones((size // grid.shape[0],) * 2)))
    per_scan = max(1, touched.size // 20)
    (visualize if lab else type(mapper).Visualize)(mapper)  # warm up: builds the cubes once
    total = 0.0
    for _ in range(calls):
        cells = rng.choice(touched, per_scan)
        mapper._map.reshape(-1)[cells] += rng.choice([-0.85, 0.85], per_scan)
        t0 = time.thread_time()
        (visualize if lab else type(mapper).Visualize)(mapper)
        total += time.thread_time() - t0
    return total / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bag", type=Path, default=ROOT / "bags" / "berkeley" / "lab_room.bag")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        bag = args.bag if args.bag.exists() else synthetic_bag(Path(tmp))
        run_berkeley(bag, REFERENCE, overrides=ALL_RAYS)  # warm up numpy and the bag reader
        ref_cb, ref_walk, ray_cb, ray_walk, ref_cpu, ray_cpu, pose = [], [], [], [], [], [], []
        for _ in range(args.repeat):
            ref = run_berkeley(bag, REFERENCE, overrides=ALL_RAYS)
            ray = run_berkeley(bag, PER_RAY, overrides=ALL_RAYS)
            only_pose = run_berkeley(bag, pose_only(Path(tmp)), overrides=ALL_RAYS)
            ref_cb.append(ref.callback_seconds)
            ref_walk.append(ref.callback_seconds - ref.visualize_seconds)
            ray_cb.append(ray.callback_seconds)
            ray_walk.append(ray.callback_seconds - ray.visualize_seconds)
            ref_cpu.append(ref.callback_cpu_seconds)
            ray_cpu.append(ray.callback_cpu_seconds)
            pose.append(only_pose.callback_cpu_seconds)
        fine = run_berkeley(bag, REFERENCE, overrides={**ALL_RAYS, "x_num": "200", "y_num": "200"})
    assert ref.grid is not None and ray.grid is not None and fine.grid is not None
    med = statistics.median
    n = ref.scans
    print(f"bag: {bag.name}, {n} scans, random_downsample 1.0, median of {args.repeat}")
    print(
        f"CPU time in SensorCallback: reference {med(ref_cpu) / n * 1e3:.3f} ms/scan, per-ray "
        f"walk {med(ray_cpu) / n * 1e3:.3f} ms/scan: {med(ray_cpu) / med(ref_cpu):.1f}x; of it "
        f"the TF lookup and the checks before the rays: {med(pose) / n * 1e3:.3f} ms/scan"
    )
    print(
        f"reference SensorCallback: {med(ref_cb):.3f} s ({med(ref_cb) / n * 1e3:.2f} ms/scan), "
        f"walk alone {med(ref_walk) / n * 1e3:.2f} ms/scan"
    )
    print(
        f"per-ray   SensorCallback: {med(ray_cb):.3f} s ({med(ray_cb) / n * 1e3:.2f} ms/scan), "
        f"walk alone {med(ray_walk) / n * 1e3:.2f} ms/scan"
    )
    print(
        f"wall-time ratio: {med(ray_cb) / med(ref_cb):.1f}x whole SensorCallback, "
        f"{med(ray_walk) / med(ref_walk):.1f}x walk alone"
    )
    touched = (ref.grid != 0) | (ray.grid != 0)
    diff = np.abs(ref.grid - ray.grid)[touched]
    sign = (np.sign(np.round(ref.grid, 9)) != np.sign(np.round(ray.grid, 9)))[touched]
    print(
        f"maps: {touched.sum()} voxels touched, {np.mean(diff > 1e-9):.1%} differ, "
        f"{sign.mean():.1%} of another sign, mean |difference| {diff.mean():.3f}"
    )
    print(
        f"reference on a 200 x 200 grid: SensorCallback {fine.callback_cpu_seconds / n * 1e3:.2f} "
        f"ms/scan CPU, Visualize {fine.visualize_seconds / n * 1e3:.2f} ms/scan wall"
    )
    for size in (25, 200):
        ours = visualize_seconds(size, ref.grid, 50, lab=False)
        lab = visualize_seconds(size, ref.grid, 50 if size == 25 else 3, lab=True)
        print(
            f"Visualize {size} x {size} (CPU): reference {ours * 1e3:.3f} ms/scan, "
            f"the lab's {lab * 1e3:.1f} ms/scan ({lab / ours:.0f}x)"
        )


if __name__ == "__main__":
    main()
