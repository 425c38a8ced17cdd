"""`occugrid run`: replay a bag through a solution and write its maps, like the course's runner."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from occugrid import paths
from occugrid.render import save_kth_map


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run",
        help="replay a bag through a solution and write its maps",
        description="Replay a bag through a lab solution and write the maps it builds.",
    )
    labs = parser.add_subparsers(dest="lab", metavar="LAB", required=True)
    kth = labs.add_parser(
        "kth",
        help="DD2410 Mapping: Mapping.update_map / inflate_map",
        description=(
            "Replay BAG through Mapping.update_map of a DD2410 mapping.py, as the course's node "
            "did: each /scan with the nearest /odom (none within 0.01 s: skipped), then "
            "inflate_map on a copy of the final map. Writes map.png and map.npy (int8, "
            "shape (height, width), row = y), inflated_map.png/.npy when inflation changes the "
            "map, and stats.json."
        ),
    )
    kth.add_argument("bag", type=Path, help="a ROS1 .bag or ROS2 bag with /scan and /odom")
    kth.add_argument(
        "--solution",
        type=Path,
        default=None,
        help="the mapping.py to run (default: the student template)",
    )
    kth.add_argument("--out", type=Path, required=True, help="folder to write the maps to")
    kth.add_argument(
        "--class",
        dest="class_name",
        default="Mapping",
        help="the class to use (default: Mapping; the reference's MappingE gives E-level maps)",
    )
    kth.set_defaults(func=run_kth_command)


def run_kth_command(args: argparse.Namespace) -> int:
    from occugrid.assignments.kth import run_kth  # noqa: PLC0415  # keeps --help fast

    solution = args.solution or paths.template_solution("kth")
    result = run_kth(args.bag, solution, args.class_name)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    written = _save(result.grid, out / "map")
    for stale in ("inflated_map.png", "inflated_map.npy"):
        (out / stale).unlink(missing_ok=True)
    if result.inflation_changed_map:
        assert result.inflated is not None
        written += _save(result.inflated, out / "inflated_map")
    stats = result.stats() | {"bag": str(args.bag), "solution": str(solution)}
    (out / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    print(
        f"{args.bag}: {result.scans} scans ({result.skipped_scans} skipped: no /odom within "
        f"0.01 s), {result.callback_seconds:.3f} s in the solution's callbacks"
    )
    for path in written:
        print(f"wrote {path}")
    print(f"wrote {out / 'stats.json'}")
    return 0


def _save(grid: np.ndarray, stem: Path) -> list[Path]:
    npy = stem.with_suffix(".npy")
    np.save(npy, grid.astype(np.int8), allow_pickle=False)
    return [save_kth_map(grid, stem.with_suffix(".png")), npy]
