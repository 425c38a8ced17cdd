"""The in-process ROS 2 graph of one student process: rcl's arguments, the context, the executor.

`Ros2Graph` is the `node.Master` of a ROS 2 run (the same topics, bag replay, timers on bag time,
copies at publish and log), plus what rcl and rclpy add: the `--ros-args` of the command line
(`-r`, `-p`, `--params-file`, `--log-level`), the context `rclpy.init` opens, and the executor
that `rclpy.spin` drives. The `rclpy` and `tf2_ros` of `occugrid/ros/site_ros2` are thin classes
over `current()`. It never grades and never reads a bag itself: a runner hands it the messages.

Runner protocol (the whole contract)::

    from occugrid.ros import graph_ros2
    graph = graph_ros2.reset()                      # a fresh graph for this run
    graph.replay(records)                           # (topic, time_ns, msg): ROS 2 messages
    graph.add_publish_listener(fn)                  # optional: fn(topic, time_ns, msg) per publish
    sys.path[:0] = [*package_paths, SITE_DIR_ROS2]  # `import rclpy`, `import mapping` work
    sys.argv = [executable, *launch_node.ros_argv()]  # what launch_ros passes the executable
    main()                                          # the console_scripts entry point
    graph.shutdown("end of replay")
    graph.nodes, graph.log, graph.callback_errors

What the node sees, as on Humble (facts berkeley-lab6-ros2.md §2):

- `rclpy.init(args=None)` parses `sys.argv`'s `--ros-args ... [--]` section; a node takes the
  name `-r __node:=NAME` gives it, and as parameter overrides the `-p` values and the
  `--params-file` entries whose node key (`/**`, `NAME`, `/ns/NAME`, with `*` and `**`) matches
  it, in command-line order (later wins). Values are YAML-typed.
- `rclpy.spin(node)` delivers every remaining message, one callback at a time in bag-time
  order, then returns with `rclpy.ok()` False. The context itself stays initialized (the end of
  the bag is not a Ctrl-C, after which Humble's `rclpy.shutdown()` would raise), so the lab's
  `rclpy.shutdown()` after spin works, once.
- `rclpy.spin_once(node, timeout_sec=T)` delivers the next message when it is stamped within T
  of the clock (None: whenever it is), else moves the clock on by T (firing timers).
- `rclpy.ok()` called again with no replay since its previous call (a loop that never spins)
  lets the bag play one message past the node, undelivered, as a real bag plays past a node that
  does not spin: such loops end with the bag instead of hanging.
- A subscription or timer callback that raises ends the spin it ran in with that exception, as
  rclpy's executor re-raises it (the replay stops there): the runner sees the node's traceback.
- The runner hands over every `/tf_static` message before the first scan (rosbag2 may offer it
  volatile, facts §3); `/tf_static` is latched for subscriptions made later.
- Log calls print `[SEVERITY] [sec.nanosec] [logger]: message` on stderr, with bag time.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occugrid.errors import LaunchError
from occugrid.ros import node
from occugrid.ros.launch_description import WILDCARD, read_parameter_file, typed_value

SEVERITIES = {"DEBUG": 10, "INFO": 20, "WARN": 30, "ERROR": 40, "FATAL": 50}
"""rcutils' severities by name (rclpy.logging.LoggingSeverity)."""
MASTER_LEVEL = {10: node.DEBUG, 20: node.INFO, 30: node.WARN, 40: node.ERROR, 50: node.FATAL}
DEFAULT_SEVERITY = SEVERITIES["INFO"]


class RCLError(RuntimeError):
    """rclpy's `_rclpy.RCLError`: rcl refused the arguments (a params file it cannot parse)."""


class UnknownROSArgsError(RuntimeError):
    """rclpy's `_rclpy.UnknownROSArgsError`: `--ros-args` holds a flag rcl does not know."""


class CallbackRaised(BaseException):  # carries the callback's own exception
    """A node's callback raised `error`: it leaves the replay (which must not log and go on, as
    `node.Master` does for rospy) and `rclpy.spin` re-raises `error` itself."""

    def __init__(self, error: BaseException) -> None:
        super().__init__(error)
        self.error = error


@dataclass
class RosArgs:
    """The `--ros-args` of one command line, as rcl parses them."""

    remaps: list[tuple[str | None, str, str]] = field(default_factory=list)  # (node, from, to)
    params: list[tuple[str, str, Any]] = field(default_factory=list)  # (node key, name, value)
    log_levels: dict[str, int] = field(default_factory=dict)  # logger ('' = default) -> severity
    other: list[str] = field(default_factory=list)  # the non-ROS arguments


def parse_ros_args(argv: Sequence[str]) -> RosArgs:
    """rcl_parse_arguments: the remaps, parameter overrides and log levels of every
    `--ros-args ... [--]` section of `argv`; the rest are the program's own arguments."""
    out = RosArgs()
    i, in_ros = 0, False
    while i < len(argv):
        arg = argv[i]
        if arg == "--ros-args":
            in_ros = True
        elif in_ros and arg == "--":
            in_ros = False
        elif not in_ros:
            out.other.append(arg)
        elif arg in ("-r", "--remap", "-p", "--param", "--params-file", "--log-level"):
            if i + 1 >= len(argv):
                msg = f"Couldn't parse trailing {arg} flag. No argument given."
                raise RCLError(msg)
            _ros_flag(out, arg, argv[i + 1])
            i += 1
        elif arg in ("-e", "--enclave"):
            i += 1
        elif arg not in ("--disable-rosout-logs", "--disable-stdout-logs", "--enable-stdout-logs",
                         "--disable-external-lib-logs", "--enable-rosout-logs"):  # fmt: skip
            msg = f"Found unknown ROS arguments: ['{arg}']"
            raise UnknownROSArgsError(msg)
        i += 1
    return out


def _ros_flag(out: RosArgs, flag: str, value: str) -> None:
    if flag == "--params-file":
        out.params.extend(load_params_file(Path(value)))
        return
    if ":=" not in value and flag != "--log-level":
        msg = f"Couldn't parse {flag} argument '{value}': expected name:=value"
        raise RCLError(msg)
    if flag in ("-r", "--remap"):
        src, dst = value.split(":=", 1)
        who, _, src = src.rpartition(":")  # `[node:]from:=to`: names hold no ':'
        out.remaps.append((who or None, src, dst))
    elif flag in ("-p", "--param"):
        name, text = value.split(":=", 1)
        who, _, name = name.rpartition(":")
        try:
            typed = typed_value(text)
        except ValueError as exc:
            msg = f"Couldn't parse parameter override rule: '{flag} {value}' ({exc})"
            raise RCLError(msg) from None
        out.params.append((who or "/**", name, typed))
    else:
        logger, _, level = value.rpartition(":=")
        severity = SEVERITIES.get(level.upper())
        if severity is None:
            msg = f"Argument --log-level {value}: unknown severity {level!r}"
            raise RCLError(msg)
        out.log_levels[logger] = severity


def load_params_file(path: Path) -> list[tuple[str, str, Any]]:
    """(node key, full parameter name, value) of a ROS 2 parameters file, node keys made absolute
    and nested names joined with '.' (rcl_yaml_param_parser), read by launch's own reader."""
    try:
        nodes = read_parameter_file(path)
    except LaunchError as exc:
        reason = str(exc).removeprefix(f"{path}: ")
        msg = f"Failed to parse parameters file {path}: {reason}"
        raise RCLError(msg) from None
    return [(key, name, value) for key, params in nodes.items() for name, value in params.items()]


def node_overrides(entries: Iterable[tuple[str, str, Any]], fq_name: str) -> dict[str, Any]:
    """The parameter overrides a node named `fq_name` (`/mapper`) takes from the command line's
    `-p` rules and `--params-file`s in order: as Humble's rclpy applies them, the `/**` entries
    first, then those under its own full name (so its own key wins whichever came first); no
    other wildcard is matched (rclpy's `_rclpy_node.cpp`: "implement further wildcard
    matching" is a TODO there)."""
    out: dict[str, Any] = {}
    for wanted in (WILDCARD, fq_name):
        for key, name, value in entries:
            if (key if key.startswith("/") else "/" + key) == wanted:
                out[name] = value
    return out


class Ros2Graph(node.Master):
    """The ROS 2 graph of the student's process (see the module docstring for the protocol)."""

    def __init__(self) -> None:
        super().__init__()
        self.log_level = node.DEBUG  # rcutils decides what is printed; the graph prints it all
        self.initialized = False
        self.context_shut_down = False
        self.bag_over = False
        self.ros_args = RosArgs()
        self.logger_levels: dict[str, int] = {}
        self.nodes: list[Any] = []
        self.subscribed: dict[str, tuple[str, int]] = {}  # topic -> (type, reliability policy)
        self.callback_raised = False  # a callback's exception ended a spin
        self._pumps_at_ok: int | None = None

    # -- the context ---------------------------------------------------------------------------

    def init(self, args: Sequence[str]) -> None:
        """rclpy.init: parse the command line's ROS arguments once."""
        if self.initialized:
            msg = "Context.init() must only be called once"
            raise RuntimeError(msg)
        self.ros_args = parse_ros_args(list(args))
        self.logger_levels = dict(self.ros_args.log_levels)
        self.initialized = True

    def ok(self) -> bool:
        """rclpy.ok: initialized, not shut down, and the bag not over (see the docstring for a
        loop that never spins)."""
        if not self.initialized or self.context_shut_down or self.bag_over or self.closed:
            return False
        if self._pumps_at_ok == self._pumps and self._depth == 0 and not self.skip():
            self.bag_over = True
        self._pumps_at_ok = self._pumps
        return not self.bag_over

    def shutdown_context(self, *, strict: bool) -> None:
        """rclpy.shutdown (`strict`: a second call raises) and rclpy.try_shutdown."""
        if not self.initialized or self.context_shut_down:
            if strict:
                msg = "Context must be initialized before it can be shutdown"
                raise RuntimeError(msg)
            return
        self.context_shut_down = True

    # -- the executor --------------------------------------------------------------------------

    def spin_all(self) -> None:
        """rclpy.spin: the rest of the bag, then the context is no longer ok."""
        self._pumps += 1
        try:
            self.advance(None)
        except CallbackRaised as raised:
            self.callback_raised = True
            raise raised.error from None
        self.bag_over = True

    def spin_one(self, timeout_ns: int | None) -> None:
        """rclpy.spin_once: the next message within the timeout, else the clock moves on."""
        self._pumps += 1
        stamp = self.next_stamp()
        try:
            if self._pending:  # latched messages for a new subscription, a node's own publish
                self._flush()
            elif stamp is None:
                self.bag_over = True
            elif timeout_ns is None or stamp <= self.now + timeout_ns:
                self.step()
            else:
                self.set_time(self.now + timeout_ns)
        except CallbackRaised as raised:
            self.callback_raised = True
            raise raised.error from None

    def next_stamp(self) -> int | None:
        """The time of the next bag message, None when the bag is over."""
        record = None if self.closed else self._peek()
        return None if record is None else record[1]

    def skip(self, served: Iterable[Any] = ()) -> bool:
        """Let the next bag message go by (its time passes) undelivered but to the `served`
        subscriptions of its topic (those a spin thread of their own serves); False at the
        end of the bag."""
        self._pumps += 1
        record = None if self.closed else self._peek()
        if record is None:
            return False
        self._next = None
        topic, stamp, msg = record
        self.set_time(stamp)
        if topic in self._latched_topics:
            self._latched.setdefault(topic, []).append(msg)
        for sub in served:
            if sub.topic == topic:
                self._dispatch(sub, topic, msg)
        return True

    def spin_threads(self, served: Iterable[Any]) -> bool:
        """A query that waits on what spin threads deliver (tf2 with `spin_thread=True`) while
        the node's own executor does not spin: the bag plays one message, only the `served`
        subscriptions get it; False at the end of the bag or inside a callback (the replay
        runs one callback at a time)."""
        if self._depth or self.closed:
            return False
        try:
            return self.skip(served)
        except CallbackRaised as raised:
            self.callback_raised = True
            raise raised.error from None

    # -- logging -------------------------------------------------------------------------------

    def effective_severity(self, logger: str) -> int:
        """The level of `logger`: its own, else its nearest dotted ancestor's, else the
        default (`--log-level LEVEL`, INFO)."""
        name = logger
        while name:
            if name in self.logger_levels:
                return self.logger_levels[name]
            name = name.rpartition(".")[0]
        return self.logger_levels.get("", DEFAULT_SEVERITY)

    def console_line(self, level_name: str, text: str, logger: str | None) -> str:
        secs, nsecs = divmod(self.now, 1_000_000_000)
        return f"[{level_name}] [{secs}.{nsecs:09d}] [{logger or ''}]: {text}"


def current() -> Ros2Graph:
    """The ROS 2 graph of this process (a fresh one if the process has a ROS 1 master)."""
    master = node.current()
    if not isinstance(master, Ros2Graph):
        return reset()
    return master


def reset() -> Ros2Graph:
    """Start a fresh ROS 2 graph (a new run) and return it."""
    graph = Ros2Graph()
    node._Holder.master = graph
    return graph
