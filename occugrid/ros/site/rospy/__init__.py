"""rospy for code written for ROS1, running on occugrid's in-process master (occugrid.ros.node).

Same names, signatures and errors as rospy; the graph is the process itself: parameters come
from the launch file, subscribers receive the replayed bag, publications are recorded. Time is
the bag's clock. It never opens a socket or starts a thread; see occugrid.ros.node for when
callbacks run and how spin(), sleep() and is_shutdown() end with the bag.
"""

from __future__ import annotations

import inspect
import sys
from collections.abc import Callable
from typing import Any

from rospy.exceptions import (
    ROSException,
    ROSInitException,
    ROSInternalException,
    ROSInterruptException,
    ROSSerializationException,
    ROSTimeMovedBackwardsException,
)
from rospy.rostime import Duration, Time, get_rostime, get_time

from occugrid import msgs
from occugrid.ros import node
from occugrid.ros.node import DEBUG, ERROR, FATAL, INFO, WARN

Message = msgs.Message
Header = msgs.msg_class("std_msgs/msg/Header")

_unspecified: Any = object()


def _seconds_to_ns(value: Any) -> int:
    if isinstance(value, msgs.Duration | msgs.Time):
        return value.to_nsec()
    return round(float(value) * 1e9)


# -- node ------------------------------------------------------------------------------------------


def init_node(  # noqa: PLR0917  # rospy's signature
    name: str,
    argv: list[str] | None = None,
    anonymous: bool = False,
    log_level: int | None = None,
    disable_rostime: bool = False,
    disable_rosout: bool = False,
    disable_signals: bool = False,
    xmlrpc_port: int = 0,
    tcpros_port: int = 0,
) -> None:
    """Name the node; a name given by the launch file (or `__name:=`) wins, as in roslaunch."""
    master = node.current()
    master.init_node(name, argv, anonymous)
    if log_level is not None:
        master.log_level = log_level


def get_name() -> str:
    """The node's full name, e.g. '/mapper'."""
    return node.current().caller_id


get_caller_id = get_name


def get_namespace() -> str:
    """The node's namespace, with a trailing slash ('/' at the top)."""
    return node.current().namespace


def resolve_name(name: str, caller_id: str | None = None) -> str:
    """The global name `name` stands for in this node (private, relative, remapped)."""
    master = node.current()
    if caller_id is None:
        return master.resolve(name)
    return node.resolve(name, caller_id)


def myargv(argv: list[str] | None = None) -> list[str]:
    """The command line without ROS remapping arguments (`name:=value`)."""
    return node.strip_mappings(sys.argv if argv is None else argv)


def get_published_topics(namespace: str = "/") -> list[list[str]]:
    """[topic, type] of every topic the bag or the node has carried so far."""
    types = node.current().topic_types
    return [[t, types[t]] for t in sorted(types) if t.startswith(namespace)]


def is_shutdown() -> bool:
    """True once the node is shut down (at the latest when the bag ends)."""
    return node.current().is_shutdown()


def spin() -> None:
    """Deliver the rest of the bag to the subscribers, then shut down and return."""
    master = node.current()
    if master.node_name is None:
        msg = "client code must call rospy.init_node() first"
        raise ROSInitException(msg)
    master.spin()


def signal_shutdown(reason: str) -> None:
    node.current().shutdown(reason)


def on_shutdown(h: Callable[[], Any]) -> None:
    """Call `h()` once when the node shuts down (end of the bag, or signal_shutdown)."""
    node.current().on_shutdown(h)


def sleep(duration: Any) -> None:
    """Sleep on the bag's clock; ROSInterruptException if the bag ends first."""
    node.current().sleep(_seconds_to_ns(duration))


class Rate:
    """rospy.Rate on the bag's clock."""

    def __init__(self, hz: float, reset: bool = False) -> None:
        self.last_time = get_rostime()
        self.sleep_dur = Duration(0, round(1e9 / hz))
        self._reset = reset

    def _remaining(self, curr_time: Time) -> Duration:
        self.last_time = min(self.last_time, curr_time)
        elapsed = curr_time - self.last_time
        return self.sleep_dur - elapsed

    def remaining(self) -> Duration:
        return self._remaining(get_rostime())

    def sleep(self) -> None:
        curr_time = get_rostime()
        sleep(self._remaining(curr_time))
        self.last_time = self.last_time + self.sleep_dur
        if curr_time - self.last_time > self.sleep_dur * 2:
            self.last_time = curr_time


class TimerEvent:
    """What a Timer callback receives (times on the bag's clock)."""

    def __init__(
        self,
        last_expected: Time | None,
        last_real: Time | None,
        current_expected: Time,
        current_real: Time,
        last_duration: float | None,
    ) -> None:
        self.last_expected = last_expected
        self.last_real = last_real
        self.current_expected = current_expected
        self.current_real = current_real
        self.last_duration = last_duration


class Timer:
    """rospy.Timer: `callback(TimerEvent)` every `period` of bag time, as replay passes it."""

    def __init__(
        self,
        period: Duration,
        callback: Callable[[TimerEvent], Any],
        oneshot: bool = False,
        reset: bool = False,
    ) -> None:
        self._period = period
        self._callback = callback
        self._oneshot = oneshot
        self._last: Time | None = None
        self._master = node.current()
        self._handle = self._master.add_timer(_seconds_to_ns(period), self._fire, oneshot)
        self._alive = True

    def _fire(self, now_ns: int) -> None:
        now = Time(0, now_ns)
        if self._oneshot:
            self._alive = False
        event = TimerEvent(self._last, self._last, now, now, 0.0 if self._last else None)
        self._last = now
        self._callback(event)

    def shutdown(self) -> None:
        self._alive = False
        self._master.cancel_timer(self._handle)

    def is_alive(self) -> bool:
        return self._alive and not self._master.closed

    def join(self, timeout: float | None = None) -> None:
        """Nothing to wait for: timers run inside the replay."""


# -- parameters ------------------------------------------------------------------------------------


def get_param(param_name: str, default: Any = _unspecified) -> Any:
    """The parameter's value (a dict for a namespace); KeyError if unset and no default."""
    master = node.current()
    try:
        return master.params.get(master.resolve(param_name))
    except KeyError:
        if default is _unspecified:
            raise
        master.defaulted.setdefault(master.resolve(param_name), default)
        return default


get_param_cached = get_param


def has_param(param_name: str) -> bool:
    master = node.current()
    return master.params.has(master.resolve(param_name))


def set_param(param_name: str, param_value: Any) -> None:
    master = node.current()
    master.params.set(master.resolve(param_name), param_value)


def delete_param(param_name: str) -> None:
    """Remove a parameter; KeyError if it is not set."""
    master = node.current()
    master.params.delete(master.resolve(param_name))


def search_param(param_name: str) -> str | None:
    """The full name of the closest `param_name`, from the node's private namespace upwards."""
    master = node.current()
    return master.params.search(master.caller_id, param_name)


def get_param_names() -> list[str]:
    return node.current().params.names()


# -- topics ----------------------------------------------------------------------------------------


def _check_data_class(data_class: Any) -> str:
    if not inspect.isclass(data_class):
        msg = f"data_class [{data_class}] is not a class"
        raise ValueError(msg)
    msgtype = getattr(data_class, "_type", None)
    if not msgtype or not issubclass(data_class, Message):
        msg = f"data_class [{data_class}] is not a message data class"
        raise ValueError(msg)
    return str(msgtype)


def _caller() -> str:
    frame = sys._getframe(2)
    return f"{frame.f_code.co_filename}:{frame.f_lineno}"


class Publisher:
    """rospy.Publisher: what it publishes is recorded with the bag time it was published at."""

    def __init__(  # noqa: PLR0917  # rospy's signature
        self,
        name: str,
        data_class: type,
        subscriber_listener: Any = None,
        tcp_nodelay: bool = False,
        latch: bool = False,
        headers: Any = None,
        queue_size: int | None = None,
    ) -> None:
        self.type = _check_data_class(data_class)
        self.data_class = data_class
        self._master = node.current()
        self.name = self.resolved_name = self._master.resolve(name)
        self.md5sum = getattr(data_class, "_md5sum", "")
        if queue_size is None:
            logwarn(
                f"{_caller()}: The publisher should be created with an explicit keyword "
                "argument 'queue_size'. Please see "
                "http://wiki.ros.org/rospy/Overview/Publishers%20and%20Subscribers for more "
                "information."
            )
        self._adv = self._master.advertise(self.name, self.type, latch)

    def publish(self, *args: Any, **kwds: Any) -> None:
        """Publish a message, or build one from the fields given (all by position or by name)."""
        if self._master.node_name is None:
            msg = "ROS node has not been initialized yet. Please call init_node() first"
            raise ROSException(msg)
        if not self._adv.active:
            msg = "publish() to an unregistered() handle"
            raise ROSException(msg)
        if len(args) == 1 and not kwds and isinstance(args[0], Message):
            message = args[0]
            if message._type != self.type:
                text = f"expected [{self.type}] but got [{message._type}]"
                raise TypeError(text)
        elif args and kwds:
            msg = "publish() can be called with arguments or keywords, but not both."
            raise TypeError(msg)
        else:
            message = self.data_class(*args, **kwds)
        self._master.publish(self._adv, message)

    def get_num_connections(self) -> int:
        """Subscribers in this process, plus the recorder of the run."""
        return self._master.num_subscribers(self.name)

    def unregister(self) -> None:
        self._master.unadvertise(self._adv)


class Subscriber:
    """rospy.Subscriber: `callback(msg)`, or `callback(msg, callback_args)` when args are given."""

    def __init__(  # noqa: PLR0917  # rospy's signature
        self,
        name: str,
        data_class: type,
        callback: Callable[..., Any] | None = None,
        callback_args: Any = None,
        queue_size: int | None = None,
        buff_size: int = 65536,
        tcp_nodelay: bool = False,
    ) -> None:
        self.type = _check_data_class(data_class)
        self.data_class = data_class
        self.callback = callback
        self.callback_args = callback_args
        self._master = node.current()
        self.name = self.resolved_name = self._master.resolve(name)
        self._sub = self._master.subscribe(
            self.name,
            self.type,
            callback,
            callback_args=callback_args,
            has_args=callback_args is not None,
            queue_size=queue_size,
        )

    def get_num_connections(self) -> int:
        """Publishers of the topic in this process (the bag is not counted)."""
        return self._master.num_publishers(self.name)

    def unregister(self) -> None:
        self._master.unsubscribe(self._sub)


def wait_for_message(topic: str, topic_type: type, timeout: Any = None) -> Any:
    """Replay until the next message on `topic`; ROSException after `timeout` seconds of bag
    time, ROSInterruptException if the bag ends first."""
    _check_data_class(topic_type)
    master = node.current()
    timeout_ns = None if timeout is None else _seconds_to_ns(timeout)
    return master.wait_for(master.resolve(topic), topic_type._type, timeout_ns)  # type: ignore[attr-defined]


# -- logging ---------------------------------------------------------------------------------------


def _text(msg: Any, args: tuple[Any, ...]) -> str:
    return str(msg) % args if args else str(msg)


def _where() -> tuple[str, int]:
    frame = sys._getframe(2)
    return frame.f_code.co_filename, frame.f_lineno


def _plain(level: int) -> Callable[..., None]:
    def log(msg: Any, *args: Any, **kwargs: Any) -> None:
        node.current().write_log(level, _text(msg, args))

    return log


def _throttled(level: int) -> Callable[..., None]:
    def log(period: float, msg: Any, *args: Any, **kwargs: Any) -> None:
        master = node.current()
        if master.log_throttled((level, _where()), _seconds_to_ns(period)):
            master.write_log(level, _text(msg, args))

    return log


def _throttled_identical(level: int) -> Callable[..., None]:
    def log(period: float, msg: Any, *args: Any, **kwargs: Any) -> None:
        master = node.current()
        text = _text(msg, args)
        if master.log_throttled((level, _where(), text), _seconds_to_ns(period)):
            master.write_log(level, text)

    return log


def _once(level: int) -> Callable[..., None]:
    def log(msg: Any, *args: Any, **kwargs: Any) -> None:
        master = node.current()
        if master.log_once((level, _where())):
            master.write_log(level, _text(msg, args))

    return log


logdebug, loginfo, logwarn, logerr, logfatal = (
    _plain(lv) for lv in (DEBUG, INFO, WARN, ERROR, FATAL)
)
logdebug_throttle, loginfo_throttle, logwarn_throttle, logerr_throttle, logfatal_throttle = (
    _throttled(lv) for lv in (DEBUG, INFO, WARN, ERROR, FATAL)
)
(
    logdebug_throttle_identical,
    loginfo_throttle_identical,
    logwarn_throttle_identical,
    logerr_throttle_identical,
    logfatal_throttle_identical,
) = (_throttled_identical(lv) for lv in (DEBUG, INFO, WARN, ERROR, FATAL))
logdebug_once, loginfo_once, logwarn_once, logerr_once, logfatal_once = (
    _once(lv) for lv in (DEBUG, INFO, WARN, ERROR, FATAL)
)
logout = loginfo

__all__ = [
    "DEBUG",
    "ERROR",
    "FATAL",
    "INFO",
    "WARN",
    "Duration",
    "Header",
    "Message",
    "Publisher",
    "ROSException",
    "ROSInitException",
    "ROSInternalException",
    "ROSInterruptException",
    "ROSSerializationException",
    "ROSTimeMovedBackwardsException",
    "Rate",
    "Subscriber",
    "Time",
    "Timer",
    "TimerEvent",
    "delete_param",
    "get_caller_id",
    "get_name",
    "get_namespace",
    "get_param",
    "get_param_cached",
    "get_param_names",
    "get_published_topics",
    "get_rostime",
    "get_time",
    "has_param",
    "init_node",
    "is_shutdown",
    "logdebug",
    "logdebug_once",
    "logdebug_throttle",
    "logdebug_throttle_identical",
    "logerr",
    "logerr_once",
    "logerr_throttle",
    "logerr_throttle_identical",
    "logfatal",
    "logfatal_once",
    "logfatal_throttle",
    "logfatal_throttle_identical",
    "loginfo",
    "loginfo_once",
    "loginfo_throttle",
    "loginfo_throttle_identical",
    "logout",
    "logwarn",
    "logwarn_once",
    "logwarn_throttle",
    "logwarn_throttle_identical",
    "myargv",
    "on_shutdown",
    "resolve_name",
    "search_param",
    "set_param",
    "signal_shutdown",
    "sleep",
    "spin",
    "wait_for_message",
]
