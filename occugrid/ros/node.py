"""The in-process ROS graph of one student node: parameter server, names, topics, clock, log.

A `Master` stands in for roscore, for the node's rospy client library and for `rosbag play` at
once; the `rospy` and `tf2_ros` of `occugrid/ros/site` are thin functions over `current()`. It
never grades and never reads a bag itself: a runner hands it the messages.

Runner protocol (the whole contract)::

    from occugrid.ros import node
    master = node.reset()                           # a fresh graph for this run
    master.params.update(config.params)             # launch parameters: full name -> value
    master.configure_node("/mapper", remaps=...)    # roslaunch's name for the node, and remaps
    master.replay(records)                          # (topic, time_ns or Time, msg), time order
    master.add_publish_listener(fn)                 # optional: fn(topic, time_ns, msg) per publish
    sys.path[:0] = [script_dir, SITE_DIR]           # `from occupancy_grid_2d import ...` works
    sys.argv = [script, *launch_node.argv()]        # optional: what roslaunch passes
    try:
        runpy.run_path(script, run_name="__main__") # rospy.spin() replays the bag, then returns
    except rospy.ROSInterruptException:             # a sleep / Rate loop outlived the bag
        pass                                        # (SystemExit: the node exited on its own)
    master.shutdown("end of replay")                # runs on_shutdown hooks once, prints counts
    master.published, master.log, master.callback_errors

Replay happens inside the node's own calls, on its own thread, so a run is deterministic:

- `rospy.spin()` delivers every remaining message, shuts the node down and returns.
- `rospy.sleep(d)` and `Rate.sleep()` deliver the messages stamped up to now + d and set the clock
  there (at time 0 they first wait for the bag's first message, as rospy waits for /clock); a
  sleep that would outlast the bag shuts down and raises `ROSInterruptException`, as rospy does
  when ROS shuts down during a sleep.
- `rospy.is_shutdown()` is True once shut down. Called again with no replay since its previous
  call (a busy loop), it first delivers the next message; so `while not rospy.is_shutdown():`
  loops, with or without a sleep, end with the bag. A single call never consumes a message.
- `rospy.wait_for_message()` delivers until one arrives on its topic; its timeout counts bag time
  from the call, or from the bag's first message when called before it (rospy counts wall time
  while the bag plays).
- These work inside callbacks too; a subscriber still inside its callback gets its new messages
  queued (at most `queue_size`, oldest dropped) as its rospy thread would. Otherwise every message
  is delivered: a slow callback never loses messages, unlike real ROS.
- `rospy.Timer` callbacks fire when replay moves the clock past their deadline, at that deadline.
- Without a replay the bag is empty: `spin()` returns at once; the runner can still feed
  messages one by one with `deliver(topic, msg, time)`.

Publications are kept in `published` as copies (`snapshot`; rospy serializes in `publish()`, so
later changes to the object are not seen) unless `record_published` is False; a listener gets the
node's own object and must copy or convert it at once. A publication on a topic the node
subscribes reaches it after the current callback returns. Names, parameters and remaps follow
rospy and rosmaster.
"""

from __future__ import annotations

import copy
import heapq
import itertools
import os
import sys
import time as _walltime
import traceback
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from occugrid.msgs import Duration, Message, Time

SEP = "/"
PRIVATE = "~"
UNNAMED = "/unnamed"

DEBUG, INFO, WARN, ERROR, FATAL = 1, 2, 4, 8, 16
LEVEL_NAMES = {DEBUG: "DEBUG", INFO: "INFO", WARN: "WARN", ERROR: "ERROR", FATAL: "FATAL"}

REPEATS_PRINTED = 3
"""Identical warnings and errors are printed this many times, then only counted."""
LOG_RECORDS_KEPT = 100_000
"""Log records kept per run; later ones are counted in `log_dropped`."""


class ROSException(Exception):  # noqa: N818  # rospy's names
    """rospy.ROSException: base of rospy's errors."""


class ROSInitException(ROSException):
    """rospy.ROSInitException: the node is used before init_node, or initialised twice."""


class ROSInterruptException(ROSException, KeyboardInterrupt):
    """rospy.ROSInterruptException: a sleep or wait cut short by shutdown (here: the end of the
    bag). Like rospy's, it is both an Exception and a KeyboardInterrupt."""


class ROSTimeMovedBackwardsException(ROSInterruptException):
    """rospy.ROSTimeMovedBackwardsException: the clock jumped back during a sleep."""

    def __init__(self, time: float = 0.0) -> None:
        self.time = time
        super().__init__("ROS time moved backwards")


class ROSSerializationException(ROSException):
    """rospy.ROSSerializationException: a message cannot be serialized."""


class ROSInternalException(Exception):  # noqa: N818
    """rospy.ROSInternalException: a failure of the client library itself."""


# -- names, as rospy.names and rosgraph.names ------------------------------------------------------


def canonicalize(name: str) -> str:
    """`name` without repeated or trailing slashes ('' and '/' stay as they are)."""
    if not name or name == SEP:
        return name
    parts = [p for p in name.split(SEP) if p]
    return (SEP if name[0] == SEP else "") + SEP.join(parts)


def namespace_of(name: str) -> str:
    """The namespace of a global name, with a trailing slash: '/a/b' -> '/a/', '/a' -> '/'."""
    name = canonicalize(name)
    if name == SEP:
        return SEP
    parent = name.rsplit(SEP, 1)[0]
    return parent + SEP if parent else SEP


def ns_join(ns: str, name: str) -> str:
    """`name` inside namespace `ns`, unless `name` is global or private."""
    if not ns or name.startswith((SEP, PRIVATE)):
        return name
    return ns + name if ns.endswith(SEP) else ns + SEP + name


def resolve(name: str, caller_id: str, mappings: Mapping[str, str] | None = None) -> str:
    """rospy.names.resolve_name: '~x' -> caller_id/x, 'x' -> namespace/x, '/x' stays; then the
    node's remappings (already resolved) apply."""
    if not isinstance(name, str):
        msg = f"name must be a string, got {type(name).__name__}"
        raise TypeError(msg)
    if not name:
        return namespace_of(caller_id)
    if name.startswith(SEP):
        resolved = canonicalize(name)
    elif name.startswith(PRIVATE):
        resolved = canonicalize(caller_id + SEP + name[1:])
    else:
        resolved = canonicalize(namespace_of(caller_id) + name)
    if mappings and resolved in mappings:
        return mappings[resolved]
    return resolved


def parse_mappings(argv: Iterable[str]) -> dict[str, str]:
    """The `from:=to` arguments of a command line (rospy.names.load_mappings)."""
    mappings = {}
    for arg in argv:
        if ":=" in arg:
            src, dst = arg.split(":=", 1)
            if src and dst:
                mappings[src] = dst
    return mappings


def strip_mappings(argv: Iterable[str]) -> list[str]:
    """rospy.myargv: the command line without its remapping arguments."""
    return [a for a in argv if ":=" not in a]


def auto_type(text: str) -> Any:
    """A parameter value typed as roslaunch's 'auto' type: int, float, bool, else the string."""
    try:
        return float(text) if "." in text else int(text)
    except ValueError:
        pass
    if text.strip().lower() in ("true", "false"):
        return text.strip().lower() == "true"
    return text


# -- parameter server, as rosmaster's -------------------------------------------------------------


class ParamServer:
    """A tree of parameters: namespaces are dicts, so `/a/b` set makes `/a` a dict; getting a
    namespace returns (a copy of) its dict. Keys are global names."""

    def __init__(self) -> None:
        self._tree: dict[str, Any] = {}

    @staticmethod
    def _parts(key: str) -> list[str]:
        if not key.startswith(SEP):
            msg = f"parameter key must be a global name, got {key!r}"
            raise ValueError(msg)
        return [p for p in key.split(SEP) if p]

    def set(self, key: str, value: Any) -> None:
        parts = self._parts(key)
        value = copy.deepcopy(value)
        if not parts:
            if not isinstance(value, dict):
                msg = "cannot set root of parameter tree to non-dictionary"
                raise TypeError(msg)
            self._tree = value
            return
        tree = self._tree
        for part in parts[:-1]:
            if not isinstance(tree.get(part), dict):
                tree[part] = {}
            tree = tree[part]
        tree[parts[-1]] = value

    def get(self, key: str) -> Any:
        """The value at `key` (KeyError when unset)."""
        value: Any = self._tree
        for part in self._parts(key):
            if not isinstance(value, dict) or part not in value:
                raise KeyError(key)
            value = value[part]
        return copy.deepcopy(value)

    def has(self, key: str) -> bool:
        try:
            self.get(key)
        except KeyError:
            return False
        return True

    def delete(self, key: str) -> None:
        parts = self._parts(key)
        if not parts:
            msg = "cannot delete root of parameter tree"
            raise KeyError(msg)
        tree: Any = self._tree
        for part in parts[:-1]:
            if not isinstance(tree, dict) or part not in tree:
                raise KeyError(key)
            tree = tree[part]
        if not isinstance(tree, dict) or parts[-1] not in tree:
            raise KeyError(key)
        del tree[parts[-1]]

    def search(self, ns: str, key: str) -> str | None:
        """rosmaster's searchParam: the first `key` found from `ns` up to the root, matching on
        the key's first namespace; its full name, or None."""
        if key.startswith(PRIVATE):
            msg = "private keys cannot be used for searching"
            raise ValueError(msg)
        if key.startswith(SEP):
            msg = "Search keys must not be global"
            raise ValueError(msg)
        first = next((p for p in key.split(SEP) if p), None)
        if first is None:
            return None
        namespaces = [p for p in ns.split(SEP) if p]
        for depth in range(len(namespaces), -1, -1):
            prefix = SEP + SEP.join(namespaces[:depth])
            if self.has(ns_join(prefix, first)):
                return canonicalize(ns_join(prefix, key))
        return None

    def names(self) -> list[str]:
        """Every leaf parameter's full name."""
        out: list[str] = []

        def walk(prefix: str, tree: dict[str, Any]) -> None:
            for key, value in tree.items():
                name = f"{prefix}{SEP}{key}"
                if isinstance(value, dict):
                    walk(name, value)
                else:
                    out.append(name)

        walk("", self._tree)
        return out

    def update(self, values: Mapping[str, Any]) -> None:
        """Set every `full name -> value` of `values` (a launch file's parameters)."""
        for key, value in values.items():
            self.set(key, value)


# -- topics ----------------------------------------------------------------------------------------


@dataclass
class Publication:
    """One message the node published: the resolved topic, the replay time, a copy of it."""

    topic: str
    stamp: int
    msg: Any


@dataclass
class LogRecord:
    """One rospy.log* call: level name, replay time (ns), the node's name, the formatted text."""

    level: str
    stamp: int
    node: str
    text: str


@dataclass(eq=False)
class Subscription:
    """A subscriber's registration: rospy.Subscriber holds one."""

    topic: str
    msgtype: str
    callback: Callable[..., Any] | None
    callback_args: Any = None
    has_args: bool = False
    queue_size: int | None = None
    active: bool = True
    busy: bool = False
    backlog: deque[Any] = field(default_factory=deque)
    type_error_logged: bool = False


@dataclass(eq=False)
class Advertisement:
    """A publisher's registration: rospy.Publisher holds one."""

    topic: str
    msgtype: str
    latch: bool = False
    latched: Any = None
    active: bool = True


@dataclass(order=True)
class _TimerEntry:
    deadline: int
    seq: int
    period: int = field(compare=False)
    callback: Callable[[int], None] = field(compare=False)
    oneshot: bool = field(compare=False)
    active: bool = field(default=True, compare=False)


_IMMUTABLE = (int, float, str, bytes, bool, type(None))


def snapshot(value: Any) -> Any:
    """A deep copy of a message, about four times faster than copy.deepcopy for a Marker of
    thousands of cubes (rospy serializes at publish; this is what stands in for it)."""
    if isinstance(value, _IMMUTABLE):
        return value
    if isinstance(value, Message):
        cls = type(value)
        out = cls.__new__(cls)
        for name in cls.__slots__:
            item = getattr(value, name)
            setattr(out, name, item if isinstance(item, _IMMUTABLE) else snapshot(item))
        return out
    if isinstance(value, list):
        return [v if isinstance(v, _IMMUTABLE) else snapshot(v) for v in value]
    if isinstance(value, Time | Duration):
        return type(value)(0, value.to_nsec())
    return copy.deepcopy(value)


def type_name(msg: Any) -> str:
    """A message's type as rospy names it (`pkg/Name`), for ROS 1 and ROS 2 classes alike (a ROS 2
    class cannot carry `_type`: Marker has a field `type`, stored in the slot `_type`)."""
    msgtype = getattr(type(msg), "__msgtype__", None)
    if isinstance(msgtype, str):
        return msgtype.replace("/msg/", "/")
    return str(getattr(msg, "_type", ""))


def _namespace(ns: str) -> str:
    """A namespace as rospy keeps it: global, with a trailing slash ('/' for none)."""
    ns = canonicalize(SEP + ns.strip(SEP))
    return ns if ns == SEP else ns + SEP


def _nsec(stamp: Any) -> int:
    """Integer nanoseconds of an int or of a Time-like object."""
    return int(stamp) if isinstance(stamp, int) else int(stamp.to_nsec())


class Master:
    """The ROS graph of the student's process (see the module docstring for the protocol)."""

    def __init__(self) -> None:
        self.params = ParamServer()
        # names get_param was asked for and did not have, with the default it answered
        self.defaulted: dict[str, Any] = {}
        self.node_name: str | None = None
        self.namespace = SEP
        self.assigned_name: str | None = None
        self.remaps: dict[str, str] = {}
        self._resolved_remaps: dict[str, str] = {}
        self.init_args: tuple[Any, ...] | None = None
        self.log_level = INFO

        self.now = 0
        self.published: list[Publication] = []
        self.record_published = True
        self._publish_listeners: list[Callable[[str, int, Any], None]] = []
        self.topic_types: dict[str, str] = {}
        self._subscriptions: dict[str, list[Subscription]] = {}
        self._advertisements: dict[str, list[Advertisement]] = {}
        self._latched_topics: set[str] = set()
        self._latched: dict[str, list[Any]] = {}
        self._pending: deque[tuple[Subscription | None, str, Any]] = deque()
        self._timers: list[_TimerEntry] = []
        self._timer_seq = itertools.count()

        self._source: Iterator[tuple[str, Any, Any]] | None = None
        self._next: tuple[str, int, Any] | None = None
        self._pumps = 0
        self._pumps_at_check: int | None = None
        self._depth = 0

        self.log: list[LogRecord] = []
        self.log_counts: Counter[tuple[str, str]] = Counter()
        self.log_dropped = 0
        self._printed: Counter[Any] = Counter()
        self._once: set[Any] = set()
        self._throttle: dict[Any, int] = {}
        self.callback_errors: list[str] = []

        self._preshutdown_hooks: list[Callable[[str], Any]] = []
        self._shutdown_hooks: list[Callable[[], Any]] = []
        self.shutdown_reason: str | None = None
        self._closing = False
        self._closed = False

    # -- the node's identity -----------------------------------------------------------------------

    @property
    def caller_id(self) -> str:
        """The node's full name ('unnamed' in its namespace before init_node)."""
        return self.node_name or self.namespace + UNNAMED[1:]

    def configure_node(
        self,
        name: str | None = None,
        namespace: str = SEP,
        remaps: Mapping[str, str] | None = None,
    ) -> None:
        """What roslaunch decides for the node: its name (overrides init_node's, a base or full
        name), its namespace and its remappings (`from -> to`, resolved as rospy resolves them)."""
        self.namespace = _namespace(namespace)
        if name is not None and name.startswith(SEP):
            self.namespace = namespace_of(name)
            name = name.rsplit(SEP, 1)[1]
        self.assigned_name = name
        self.remaps = dict(remaps or {})
        self._resolve_remaps()

    def _resolve_remaps(self) -> None:
        self._resolved_remaps = {
            resolve(src, self.caller_id): resolve(dst, self.caller_id)
            for src, dst in self.remaps.items()
            if not src.startswith("__")
        }

    def init_node(self, name: str, argv: list[str] | None, anonymous: bool) -> str:
        """rospy.init_node: fixes the node's full name (the launch-assigned name wins, as does a
        `__name:=` argument), applies `__ns:=`, `from:=to` and `_param:=value` arguments."""
        args = (name, anonymous)
        if self.init_args is not None:
            if args != self.init_args:
                msg = (
                    "rospy.init_node() has already been called with different arguments: "
                    f"{self.init_args}"
                )
                raise ROSException(msg)
            return self.caller_id
        if not name:
            msg = "name must not be empty"
            raise ValueError(msg)
        if SEP in name:
            msg = "namespaces are not allowed in node names"
            raise ValueError(msg)
        mappings = parse_mappings(sys.argv if argv is None else argv)
        if "__ns" in mappings:
            self.namespace = _namespace(mappings["__ns"])
        assigned = mappings.get("__name", self.assigned_name)
        if assigned:
            name = assigned
        elif anonymous:
            name = f"{name}_{os.getpid()}_{int(_walltime.time() * 1000)}"
        self.init_args = args
        self.node_name = canonicalize(self.namespace + name)
        self.remaps.update({k: v for k, v in mappings.items() if not k.startswith("_")})
        self._resolve_remaps()
        for key, value in mappings.items():
            if key.startswith("_") and not key.startswith("__"):
                self.params.set(self.resolve(PRIVATE + key[1:]), auto_type(value))
        return self.node_name

    def resolve(self, name: str) -> str:
        return resolve(name, self.caller_id, self._resolved_remaps)

    # -- clock and replay ------------------------------------------------------------------------

    def set_time(self, stamp: Any) -> None:
        """Move the replay clock, firing the timers whose deadline it passes. Timers started
        before the clock had a time fire first at the first time it gets (rospy's Rate resets
        after a jump forward), then every period from there."""
        target = _nsec(stamp)
        if self.now == 0 and target > 0:
            for entry in self._timers:
                entry.deadline = target
        while self._timers and self._timers[0].deadline <= target and not self._closed:
            entry = heapq.heappop(self._timers)
            if not entry.active:
                continue
            self.now = max(self.now, entry.deadline)
            if not entry.oneshot:
                entry.deadline += entry.period
                heapq.heappush(self._timers, entry)
            self._run_timer(entry)
        self.now = target

    def _run_timer(self, entry: _TimerEntry) -> None:
        try:
            entry.callback(self.now)
        except Exception:
            entry.active = False
            if self._closed or self._closing:
                return
            text = f"Timer callback failed, the timer stops:\n{traceback.format_exc()}"
            self.callback_errors.append(text)
            self.write_log(ERROR, text)
        self._flush()

    def add_timer(self, period_ns: int, callback: Callable[[int], None], oneshot: bool) -> Any:
        """Call `callback(deadline_ns)` every `period_ns` of replay time; returns a handle for
        `cancel_timer`."""
        if period_ns <= 0 and not oneshot:
            msg = "a periodic timer needs a positive period"
            raise ValueError(msg)
        entry = _TimerEntry(
            self.now + period_ns, next(self._timer_seq), period_ns, callback, oneshot
        )
        heapq.heappush(self._timers, entry)
        return entry

    @staticmethod
    def cancel_timer(handle: Any) -> None:
        handle.active = False

    def replay(self, records: Iterable[Any], latched: Iterable[str] = ("/tf_static",)) -> None:
        """Install the bag: `(topic, time, msg)` tuples (or objects with `topic`, `timestamp`,
        `msg`, as occugrid.bags.BagMessage) in time order, delivered as the node spins or
        sleeps. Messages of `latched` topics also reach subscribers that register after they
        went by, as `rosbag play` latches /tf_static."""
        self._source = iter(records)
        self._next = None
        self._latched_topics.update(latched)

    def _peek(self) -> tuple[str, int, Any] | None:
        if self._next is None and self._source is not None:
            record = next(self._source, None)
            if record is None:
                self._source = None
                return None
            if isinstance(record, tuple):
                topic, stamp, msg = record
            else:
                topic, stamp, msg = record.topic, record.timestamp, record.msg
            self._next = (topic, _nsec(stamp), msg)
        return self._next

    def step(self) -> bool:
        """Deliver the next bag message; False when the bag is over (or the node shut down)."""
        self._pumps += 1
        record = None if self._closed else self._peek()
        if record is None:
            return False
        self._next = None
        topic, stamp, msg = record
        self.deliver(topic, msg, stamp, latch=topic in self._latched_topics)
        return True

    def advance(self, until: int | None = None) -> bool:
        """Deliver the bag messages stamped up to `until` (None: all); True while more remain."""
        self._pumps += 1
        self._flush()
        while not self._closed:
            record = self._peek()
            if record is None:
                return False
            if until is not None and record[1] > until:
                return True
            self.step()
        return False

    def has_more(self) -> bool:
        return not self._closed and self._peek() is not None

    def spin(self) -> None:
        """rospy.spin: replay the whole bag, then shut down."""
        self.advance(None)
        self.shutdown("end of the bag")

    def sleep(self, duration_ns: int) -> None:
        """rospy.sleep on the replay clock: first wait for the clock to have a time (the bag's
        first message), then replay up to now + duration; ROSInterruptException when the bag
        ends first (or the node was shut down)."""
        self._pumps += 1
        if self.now == 0 and not self._closed:
            while self.now == 0 and self.step():
                pass
            if self.now == 0:
                self.shutdown("end of the bag")
        if not self._closed and duration_ns > 0:
            target = self.now + duration_ns
            if not self.advance(target) and self.now < target:
                self.shutdown("end of the bag")
            elif not self._closed:
                self.set_time(target)
        if self._closed:
            msg = "ROS shutdown request"
            raise ROSInterruptException(msg)

    def is_shutdown(self) -> bool:
        """rospy.is_shutdown; a busy loop of calls replays one message per call."""
        if self._closed or self._closing:
            return True
        if self._pumps_at_check == self._pumps and self._depth == 0 and not self.step():
            self.shutdown("end of the bag")
        self._pumps_at_check = self._pumps
        return self._closed or self._closing

    def wait_for(self, topic: str, msgtype: str, timeout_ns: int | None) -> Any:
        """rospy.wait_for_message: replay until a message arrives on `topic`."""
        got: list[Any] = []
        sub = self.subscribe(topic, msgtype, got.append)
        # rospy counts the timeout in wall-clock time from the call, while the bag plays at its
        # own rate: here bag time from now, or, before the bag's first message (a node waiting
        # at start-up, with no clock yet), from that message, as the wait outlasts the bag's
        # start under rosbag play (real ROS 1 gave the first scan where time 0 + timeout failed)
        deadline = None
        if timeout_ns is not None:
            first = None if self.now or self._closed else self._peek()
            deadline = (first[1] if first is not None else self.now) + timeout_ns
        try:
            self._flush()
            while not got:
                record = None if self._closed else self._peek()
                if deadline is not None and (record is None or record[1] > deadline):
                    if not self._closed:
                        self.set_time(max(self.now, deadline))
                    msg = f"timeout exceeded while waiting for message on topic {topic}"
                    raise ROSException(msg)
                if record is None or not self.step():
                    self.shutdown("end of the bag")
                    msg = "rospy shutdown"
                    raise ROSInterruptException(msg)
            return got[0]
        finally:
            self.unsubscribe(sub)

    # -- topics ------------------------------------------------------------------------------------

    def subscribe(
        self,
        topic: str,
        msgtype: str,
        callback: Callable[..., Any] | None,
        *,
        callback_args: Any = None,
        has_args: bool = False,
        queue_size: int | None = None,
    ) -> Subscription:
        """Register a subscriber of the resolved `topic`; latched messages follow it."""
        sub = Subscription(topic, msgtype, callback, callback_args, has_args, queue_size)
        if queue_size:
            sub.backlog = deque(maxlen=queue_size)
        self._subscriptions.setdefault(topic, []).append(sub)
        for msg in self._latched.get(topic, []):
            self._pending.append((sub, topic, msg))
        for adv in self._advertisements.get(topic, []):
            if adv.latched is not None:
                self._pending.append((sub, topic, adv.latched))
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        sub.active = False
        subs = self._subscriptions.get(sub.topic, [])
        if sub in subs:
            subs.remove(sub)

    def advertise(self, topic: str, msgtype: str, latch: bool = False) -> Advertisement:
        adv = Advertisement(topic, msgtype, latch)
        self._advertisements.setdefault(topic, []).append(adv)
        self.topic_types.setdefault(topic, msgtype)
        return adv

    def unadvertise(self, adv: Advertisement) -> None:
        adv.active = False
        advs = self._advertisements.get(adv.topic, [])
        if adv in advs:
            advs.remove(adv)

    def num_subscribers(self, topic: str) -> int:
        """In-process subscribers, plus one for the recorder while publications are recorded
        (the grader listens the way rviz would)."""
        recording = self.record_published or bool(self._publish_listeners)
        return len(self._subscriptions.get(topic, [])) + int(recording)

    def num_publishers(self, topic: str) -> int:
        """Publishers of `topic` in this process (the bag is not counted)."""
        return len(self._advertisements.get(topic, []))

    def add_publish_listener(self, listener: Callable[[str, int, Any], None]) -> None:
        self._publish_listeners.append(listener)

    def publish(self, adv: Advertisement, msg: Any) -> bool:
        """Record a publication; False when the node has shut down (rospy drops it silently)."""
        if self._closed or not adv.active:
            return False
        copied = snapshot(msg) if adv.latch or self.record_published else None
        if adv.latch:
            adv.latched = copied
        if self.record_published:
            self.published.append(Publication(adv.topic, self.now, copied))
        for listener in self._publish_listeners:
            listener(adv.topic, self.now, msg)
        if self._subscriptions.get(adv.topic):
            self._pending.append((None, adv.topic, snapshot(msg)))
            if self._depth == 0:
                self._flush()
        return True

    def deliver(self, topic: str, msg: Any, stamp: Any = None, latch: bool = False) -> int:
        """Hand `msg` to the subscribers of `topic` at replay time `stamp` (default: now);
        returns how many callbacks ran."""
        if self._closed:
            return 0
        self._flush()
        if stamp is not None:
            self.set_time(stamp)
        self.topic_types.setdefault(topic, type_name(msg) or type(msg).__name__)
        if latch:
            self._latched.setdefault(topic, []).append(msg)
        ran = self._dispatch(None, topic, msg)
        self._flush()
        return ran

    def _flush(self) -> None:
        if self._depth:
            return
        while self._pending and not self._closed:
            target, topic, msg = self._pending.popleft()
            self._dispatch(target, topic, msg)

    def _dispatch(self, target: Subscription | None, topic: str, msg: Any) -> int:
        subs = [target] if target is not None else list(self._subscriptions.get(topic, []))
        ran = 0
        for sub in subs:
            if not sub.active or self._closed:
                continue
            msgtype = type_name(msg)
            if msgtype != sub.msgtype:
                if not sub.type_error_logged:
                    sub.type_error_logged = True
                    self.write_log(
                        ERROR,
                        f"subscriber of {topic} wants type [{sub.msgtype}] but the topic carries "
                        f"[{msgtype}]: its messages are not delivered",
                    )
                continue
            if sub.busy:
                sub.backlog.append(msg)
                continue
            ran += self._invoke(sub, msg)
        return ran

    def _invoke(self, sub: Subscription, msg: Any) -> int:
        if sub.callback is None:
            return 0
        sub.busy = True
        self._depth += 1
        ran = 0
        try:
            while True:
                ran += 1
                try:
                    if sub.has_args:
                        sub.callback(msg, sub.callback_args)
                    else:
                        sub.callback(msg)
                except Exception as exc:
                    if self._closed or self._closing:
                        break
                    text = f"bad callback: {sub.callback!r}\n{traceback.format_exc()}"
                    self.callback_errors.append(text)
                    where = traceback.extract_tb(exc.__traceback__)[-1]
                    key = ("callback", type(exc).__name__, where.filename, where.lineno)
                    self.write_log(ERROR, text, print_key=key)
                if not sub.backlog or self._closed or not sub.active:
                    break
                msg = sub.backlog.popleft()
        finally:
            sub.busy = False
            self._depth -= 1
        self._flush()
        return ran

    # -- log ---------------------------------------------------------------------------------------

    def write_log(
        self, level: int, text: str, print_key: Any = None, logger: str | None = None
    ) -> None:
        """Keep one rospy.log* call (or one of the named `logger`'s) and print it to stderr;
        identical warnings and errors past REPEATS_PRINTED are counted instead of printed."""
        name = LEVEL_NAMES[level]
        if len(self.log) < LOG_RECORDS_KEPT:
            self.log.append(LogRecord(name, self.now, logger or self.caller_id, text))
        else:
            self.log_dropped += 1
        self.log_counts[(name, text)] += 1
        if level < self.log_level:
            return
        key = print_key if print_key is not None else (name, text)
        if level >= WARN:
            self._printed[key] += 1
            seen = self._printed[key]
            if seen > REPEATS_PRINTED:
                return
            if seen == REPEATS_PRINTED:
                text += "\n(occugrid: further repeats of this message are counted, not printed)"
        print(self.console_line(name, text, logger), file=sys.stderr, flush=True)

    def console_line(self, level_name: str, text: str, logger: str | None) -> str:
        """How the client library prints a log call (rospy: level and time in seconds)."""
        return f"[{level_name}] [{self.now / 1e9:.6f}]: {text}"

    def suppressed(self) -> int:
        """How many warnings and errors were counted without being printed."""
        return sum(n - REPEATS_PRINTED for n in self._printed.values() if n > REPEATS_PRINTED)

    def log_once(self, key: Any) -> bool:
        """True the first time `key` (a caller's location) logs in this run."""
        if key in self._once:
            return False
        self._once.add(key)
        return True

    def log_throttled(self, key: Any, period_ns: int) -> bool:
        """True when `key` has not logged within the last `period_ns` of replay time."""
        last = self._throttle.get(key)
        if last is None or self.now - last > period_ns or self.now < last:
            self._throttle[key] = self.now
            return True
        return False

    # -- shutdown ----------------------------------------------------------------------------------

    def on_shutdown(self, hook: Callable[[], Any]) -> None:
        self._shutdown_hooks.append(hook)

    def add_preshutdown_hook(self, hook: Callable[[str], Any]) -> None:
        self._preshutdown_hooks.append(hook)

    @property
    def closed(self) -> bool:
        return self._closed

    def shutdown(self, reason: str = "") -> None:
        """rospy.signal_shutdown: run the hooks once (publishing still works in them), then
        close; print how many repeated warnings and errors were not printed."""
        if self._closing or self._closed:
            return
        self._closing = True
        self.shutdown_reason = reason
        for pre in self._preshutdown_hooks:
            self._call_hook(pre, reason)
        for hook in self._shutdown_hooks:
            self._call_hook(hook)
        self._closed = True
        self._closing = False
        hidden = self.suppressed()
        if hidden:
            repeated = sum(1 for n in self._printed.values() if n > REPEATS_PRINTED)
            print(
                f"[occugrid] {hidden} repeats of {repeated} warning/error message(s) were not "
                "printed (each was printed the first "
                f"{REPEATS_PRINTED} times)",
                file=sys.stderr,
                flush=True,
            )

    def _call_hook(self, hook: Callable[..., Any], *args: Any) -> None:
        try:
            hook(*args)
        except Exception:
            text = f"signal_shutdown hook error:\n{traceback.format_exc()}"
            self.callback_errors.append(text)
            self.write_log(ERROR, text)


class _Holder:
    master = Master()


def current() -> Master:
    """The graph of this process."""
    return _Holder.master


def reset() -> Master:
    """Start a fresh graph (a new run) and return it."""
    _Holder.master = Master()
    return _Holder.master
