"""Drives a bag's messages into a lab's node in time order: scan/odometry pairing and timing.

The replay only feeds and times; it never judges what the node does with the messages.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

import numpy as np
from tqdm import tqdm

T = TypeVar("T")


def stamp_ns(msg: Any) -> int:
    """A stamped message's header stamp in nanoseconds."""
    return int(msg.header.stamp.to_nsec())


def nearest_within(targets: np.ndarray, queries: np.ndarray, tolerance_ns: int) -> np.ndarray:
    """For each query stamp, the index of the nearest target stamp, or -1 when none lies within
    `tolerance_ns` (inclusive). `targets` must be sorted; ties go to the earlier target."""
    targets = np.asarray(targets, dtype=np.int64)
    queries = np.asarray(queries, dtype=np.int64)
    if targets.size == 0:
        return np.full(queries.shape, -1, dtype=np.int64)
    right = np.clip(np.searchsorted(targets, queries, side="left"), 0, targets.size - 1)
    left = np.clip(right - 1, 0, targets.size - 1)
    use_left = np.abs(queries - targets[left]) <= np.abs(targets[right] - queries)
    best = np.where(use_left, left, right)
    best[np.abs(targets[best] - queries) > tolerance_ns] = -1
    return best


def progress(items: Iterable[T], total: int, label: str, unit: str = "scan") -> Iterator[T]:
    """`items` with a progress bar on stderr when stderr is a terminal, silently otherwise."""
    yield from tqdm(
        items,
        total=total,
        desc=label,
        unit=unit,
        leave=False,
        disable=not sys.stderr.isatty(),
    )
