"""What a robot's recording holds that a lab's replay must know: malformed scans, no-returns, the
TF tree and its conflicts, and the report of what a replay skipped and why.

Real recordings differ from the kit's own: fixed links on /tf, frame ids with a leading '/', a
frame with two parents, scans whose ranges do not match their angles, a robot's own message types.
A runner that replays a whole bag into a node (berkeley, ROS1 or ROS2) reads it with
`read_for_replay`; one that reads chosen topics (kth) screens them with `screen_records`. Both
write the `ReplayReport` they get into node.log (`lines()`) and stats.json (`to_dict()`);
`occugrid info` describes the same things with the same functions.

This module only looks at messages; it never changes one and never grades.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from occugrid import bags
from occugrid.msgs import from_rosbags
from occugrid.replay import stamp_ns

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
TF_TOPICS = ("/tf", "/tf_static")
NAMED_SCANS = 5
"""Malformed scans named one by one in a report; the rest are counted."""


def scan_problem(scan: Any) -> str | None:
    """Why a LaserScan cannot be replayed (its ranges do not match its angles), or None.

    The beams are `angle_min + i * angle_increment` for each of the ranges; drivers disagree on
    whether `angle_max` is the last beam or one step past it, so one beam either way is sound. A
    scan of a single range (a targeted test's one ray) needs only its angle_min.
    """
    n = len(scan.ranges)
    lo, hi, step = float(scan.angle_min), float(scan.angle_max), float(scan.angle_increment)
    if n == 0:
        return "it has no ranges"
    if n == 1:  # one beam, at angle_min: its increment and angle_max say nothing
        return None if math.isfinite(lo) else f"its angle_min is {lo}"
    if not (math.isfinite(lo) and math.isfinite(hi) and math.isfinite(step)) or step == 0.0:
        return (
            f"its angles are not usable (angle_min {lo:.4f}, angle_max {hi:.4f}, increment "
            f"{step:g})"
        )
    beams = round((hi - lo) / step) + 1
    if beams < 1 or abs(n - beams) > 1:
        return (
            f"it has {n} ranges, but its angles ({lo:.4f} to {hi:.4f} rad by {step:.6f}) make "
            f"{beams} beams"
        )
    return None


@dataclass(frozen=True)
class NoReturns:
    """A census of a scan topic's ranges: the kinds of no-return and the returns outside the
    scan's limits (counts over every beam of every scan)."""

    beams: int = 0
    inf: int = 0
    nan: int = 0
    zero: int = 0
    below_min: int = 0  # finite, above 0.0 and below range_min
    above_max: int = 0  # finite and beyond range_max
    largest: float = 0.0  # the largest finite range

    @staticmethod
    def of(ranges: Any, range_min: float, range_max: float) -> NoReturns:
        r = np.asarray(ranges, dtype=np.float64)
        finite = r[np.isfinite(r)]
        return NoReturns(
            beams=int(r.size),
            inf=int(np.isinf(r).sum()),
            nan=int(np.isnan(r).sum()),
            zero=int((finite == 0.0).sum()),
            below_min=int(((finite > 0.0) & (finite < range_min)).sum()),
            above_max=int((finite > range_max).sum()),
            largest=float(finite.max()) if finite.size else 0.0,
        )

    @staticmethod
    def of_scans(scans: Iterable[Any]) -> NoReturns:
        """The census of LaserScans' ranges, each against its own limits."""
        by_limits: dict[tuple[float, float], list[Any]] = {}
        for scan in scans:
            by_limits.setdefault((scan.range_min, scan.range_max), []).append(scan.ranges)
        total = NoReturns()
        for (low, high), ranges in by_limits.items():
            flat = np.fromiter(itertools.chain.from_iterable(ranges), dtype=np.float64)
            total = total + NoReturns.of(flat, low, high)
        return total

    def __add__(self, other: NoReturns) -> NoReturns:
        return NoReturns(
            self.beams + other.beams,
            self.inf + other.inf,
            self.nan + other.nan,
            self.zero + other.zero,
            self.below_min + other.below_min,
            self.above_max + other.above_max,
            max(self.largest, other.largest),
        )

    @property
    def valid(self) -> int:
        """Beams within [range_min, range_max]: the returns a lab maps."""
        return self.beams - self.inf - self.nan - self.zero - self.below_min - self.above_max

    def to_dict(self) -> dict[str, Any]:
        return {
            "beams": self.beams,
            "valid": self.valid,
            "inf": self.inf,
            "nan": self.nan,
            "zero": self.zero,
            "below_range_min": self.below_min,
            "above_range_max": self.above_max,
            "largest_range": round(self.largest, 4),
        }


@dataclass
class TfLink:
    """One parent -> child link of a recording's TF tree, as its messages carry it."""

    parent: str  # as recorded (a leading '/' kept)
    child: str
    topic: str
    count: int = 0
    first_stamp: int = 0
    last_stamp: int = 0
    changes: bool = False  # the transform is not the same in every message

    @property
    def static(self) -> bool:
        return self.topic == "/tf_static"


def _transform_values(t: Any) -> tuple[float, ...]:
    tr, q = t.transform.translation, t.transform.rotation
    return (tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w)


@dataclass
class TfTree:
    """A recording's TF links and what is odd about them."""

    links: list[TfLink] = field(default_factory=list)

    @staticmethod
    def of(records: Iterable[Any]) -> TfTree:
        """The tree of the /tf and /tf_static messages among `records` (BagMessage-like)."""
        found: dict[tuple[str, str, str], TfLink] = {}
        first_values: dict[tuple[str, str, str], tuple[float, ...]] = {}
        for record in records:
            if record.topic not in TF_TOPICS:
                continue
            for t in record.msg.transforms:
                key = (t.header.frame_id, t.child_frame_id, record.topic)
                stamp = stamp_ns(t)
                link = found.get(key)
                values = _transform_values(t)
                if link is None:
                    link = found[key] = TfLink(*key, first_stamp=stamp, last_stamp=stamp)
                    first_values[key] = values
                link.count += 1
                link.first_stamp = min(link.first_stamp, stamp)
                link.last_stamp = max(link.last_stamp, stamp)
                link.changes = link.changes or values != first_values[key]
        return TfTree(sorted(found.values(), key=lambda k: (k.child, k.parent, k.topic)))

    def parents(self) -> dict[str, list[str]]:
        """Each child frame (leading '/' stripped, as tf2 stores it) and its parents."""
        out: dict[str, list[str]] = {}
        for link in self.links:
            names = out.setdefault(link.child.lstrip("/"), [])
            if link.parent.lstrip("/") not in names:
                names.append(link.parent.lstrip("/"))
        return out

    def frames(self) -> list[str]:
        """Every frame of the tree, leading '/' stripped."""
        names = {n.lstrip("/") for link in self.links for n in (link.parent, link.child)}
        return sorted(names)

    def conflicts(self) -> list[str]:
        """What tf2 copes with but a user should know: two parents, a leading '/', a frame on
        both topics, fixed links sent on /tf."""
        notes = []
        for child, parents in self.parents().items():
            if len(parents) > 1:
                counts = {
                    p: sum(k.count for k in self.links if k.child.lstrip("/") == child
                           and k.parent.lstrip("/") == p)
                    for p in parents
                }  # fmt: skip
                listed = ", ".join(f"{p} ({n} transforms)" for p, n in counts.items())
                notes.append(
                    f"frame {child} has {len(parents)} parents: {listed}; tf2 uses the parent "
                    "of the transform nearest the time looked up (the latest for time 0)"
                )
        slashed = sorted({n for k in self.links for n in (k.parent, k.child) if n.startswith("/")})
        if slashed:
            notes.append(
                f"frame ids with a leading '/' ({', '.join(slashed)}): tf2 strips it; name the "
                "frames without it"
            )
        topics: dict[str, set[str]] = {}
        for link in self.links:
            topics.setdefault(link.child.lstrip("/"), set()).add(link.topic)
        both = sorted(c for c, t in topics.items() if len(t) > 1)
        if both:
            notes.append(f"frames on both /tf and /tf_static: {', '.join(both)}")
        fixed = [k for k in self.links if not k.static and k.count > 1 and not k.changes]
        if fixed:
            listed = ", ".join(f"{k.parent.lstrip('/')} -> {k.child.lstrip('/')}" for k in fixed)
            notes.append(f"fixed links sent on /tf, not /tf_static (tf2 treats them as moving): "
                         f"{listed}")  # fmt: skip
        return notes

    def root_of(self, frame: str) -> str:
        """The root of `frame`'s tree, following each frame's latest-recorded parent."""
        parents = {k.child.lstrip("/"): k.parent.lstrip("/") for k in
                   sorted(self.links, key=lambda k: k.last_stamp)}  # fmt: skip
        seen = {frame}
        while frame in parents and parents[frame] not in seen:
            frame = parents[frame]
            seen.add(frame)
        return frame

    def connected(self, a: str, b: str) -> bool:
        return self.root_of(a.lstrip("/")) == self.root_of(b.lstrip("/"))

    def last_dynamic_stamp(self) -> int | None:
        stamps = [k.last_stamp for k in self.links if not k.static]
        return max(stamps) if stamps else None


def feed_tf(buffer: Any, msg: Any, static: bool) -> None:
    """Give a TFMessage's transforms to a `TransformBuffer` (what tf2's listener does)."""
    for t in msg.transforms:
        tr, q = t.transform.translation, t.transform.rotation
        buffer.set_transform(t.header.frame_id, t.child_frame_id, stamp_ns(t),
                             (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w), static=static)  # fmt: skip


@dataclass(frozen=True)
class SkippedScan:
    """A scan the replay did not deliver: its topic, its place on the topic, stamp, why."""

    topic: str
    index: int
    stamp: int
    reason: str


@dataclass
class ReplayReport:
    """What a replay of a recording skipped and why, and what it noticed on the way. The
    runners write `lines()` to node.log (or print them) and `to_dict()` into stats.json."""

    skipped_topics: dict[str, tuple[str, int]] = field(default_factory=dict)  # type, messages
    malformed_scans: list[SkippedScan] = field(default_factory=list)
    scans_after_last_tf: int = 0
    last_tf_stamp: int | None = None
    tf_conflicts: list[str] = field(default_factory=list)
    no_returns: dict[str, NoReturns] = field(default_factory=dict)  # per scan topic
    broken_index: str | None = None  # `bags.broken_index`: the bag was read with it rebuilt

    def lines(self) -> list[str]:
        """One line per thing skipped, odd or repaired, as a log or a terminal shows them (the
        census of no-returns, normal in every recording, is in `to_dict` only)."""
        out = [] if self.broken_index is None else [self.broken_index]
        for topic, (msgtype, count) in sorted(self.skipped_topics.items()):
            out.append(f"skipped topic {topic} ({msgtype}, {count} messages): not a type the "
                       "labs use")  # fmt: skip
        for skipped in self.malformed_scans[:NAMED_SCANS]:
            out.append(
                f"skipped scan {skipped.index} on {skipped.topic} (stamp "
                f"{skipped.stamp / 1e9:.6f}): {skipped.reason}"
            )
        if len(self.malformed_scans) > NAMED_SCANS:
            out.append(f"skipped {len(self.malformed_scans) - NAMED_SCANS} more malformed scans")
        if self.scans_after_last_tf:
            assert self.last_tf_stamp is not None
            n = self.scans_after_last_tf
            out.append(
                f"{n} {'scan is' if n == 1 else 'scans are'} stamped after the last /tf transform "
                f"(at {self.last_tf_stamp / 1e9:.6f} s): a lookup at time 0 gives "
                f"{'it' if n == 1 else 'them'} the last pose; one at the scan's stamp would raise "
                "tf2's ExtrapolationException"
            )
        out.extend(f"tf: {note}" for note in self.tf_conflicts)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "broken_index": self.broken_index,
            "skipped_topics": {
                t: {"type": ty, "messages": n} for t, (ty, n) in sorted(self.skipped_topics.items())
            },
            "malformed_scans": len(self.malformed_scans),
            "malformed_scan_list": [
                {"topic": s.topic, "index": s.index, "stamp": s.stamp, "reason": s.reason}
                for s in self.malformed_scans
            ],
            "scans_after_last_tf": self.scans_after_last_tf,
            "tf_conflicts": list(self.tf_conflicts),
            "no_returns": {t: c.to_dict() for t, c in sorted(self.no_returns.items())},
        }


def screen_records(
    records: Sequence[Any],
    scan_topics: Iterable[str],
    skipped_topics: Mapping[str, tuple[str, int]] | None = None,
) -> tuple[list[Any], ReplayReport]:
    """The records (BagMessage-like, in time order) without the malformed scans of
    `scan_topics`, and the report of the replay: those scans, `skipped_topics` (topics the
    runner did not read: {topic: (type, messages)}), scans stamped after the last /tf
    transform, the TF tree's conflicts and each scan topic's no-returns."""
    scan_topics = set(scan_topics)
    report = ReplayReport(skipped_topics=dict(skipped_topics or {}))
    tree = TfTree.of(records)
    report.tf_conflicts = tree.conflicts()
    report.last_tf_stamp = tree.last_dynamic_stamp()
    kept = []
    index: Counter[str] = Counter()
    sound: dict[str, list[Any]] = {}
    for record in records:
        if record.topic in scan_topics:
            scan = record.msg
            k = index[record.topic]
            index[record.topic] += 1
            problem = scan_problem(scan)
            if problem is not None:
                report.malformed_scans.append(SkippedScan(record.topic, k, stamp_ns(scan), problem))
                continue
            sound.setdefault(record.topic, []).append(scan)
            if report.last_tf_stamp is not None and stamp_ns(scan) > report.last_tf_stamp:
                report.scans_after_last_tf += 1
        kept.append(record)
    report.no_returns = {topic: NoReturns.of_scans(scans) for topic, scans in sound.items()}
    return kept, report


def read_for_replay(
    path: str | Path, convert: Callable[[Any, str], Any] = from_rosbags
) -> tuple[list[Any], ReplayReport]:
    """Every message of the bag at `path` a node can be given (the types occugrid knows), in
    time order, without malformed scans; and the report of the replay, the topics of other
    types (a robot's own) among what it skipped, and a broken index it read round. `convert`
    as `bags.read_messages` takes it (`occugrid.msgs_ros2.from_rosbags` for a ROS 2 node)."""
    present = bags.topics(path)
    counts = bags.message_counts(path)
    readable = [t for t, msgtype in present.items() if bags.readable(msgtype)]
    skipped = {t: (msgtype, counts[t]) for t, msgtype in present.items() if t not in readable}
    scan_topics = [t for t in readable if present[t] == SCAN_TYPE]
    records = list(bags.read_messages(path, readable, convert=convert))
    kept, report = screen_records(records, scan_topics, skipped)
    report.broken_index = bags.broken_index(path)
    return kept, report
