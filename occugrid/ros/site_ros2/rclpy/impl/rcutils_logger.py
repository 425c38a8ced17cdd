"""rclpy.impl.rcutils_logger.RcutilsLogger: rclpy's logger, printing through the graph.

As rclpy's: severities and the `warn` alias, the filters `throttle_duration_sec`, `skip_first`
and `once` kept per call site, `ValueError` when a call site changes its severity, logger name,
filters or their parameters between calls, False when a message is filtered. Unlike rclpy the
throttle measures bag time, not the steady clock, so that a run is the same on any machine.
"""

from __future__ import annotations

import os
import sys
from typing import Any

from occugrid.ros import graph_ros2

_THROTTLE = {"throttle_duration_sec": None, "throttle_time_source_type": "RCUTILS_STEADY_TIME"}
# rclpy's filters in the order it applies them, with their parameters and defaults
_FILTERS: dict[str, dict[str, Any]] = {
    "throttle": _THROTTLE,
    "skip_first": {"skip_first": None},
    "once": {"once": None},
}
_HERE = os.path.dirname(os.path.realpath(__file__))  # rclpy's own caller test


def _filters_of(kwargs: dict[str, Any]) -> list[str]:
    """rclpy's get_filters_from_kwargs: the filters the keyword arguments ask for."""
    detected = [n for n, params in _FILTERS.items() if any(kwargs.get(p) for p in params)]
    for name in detected:
        for param, default in _FILTERS[name].items():
            if param in kwargs:
                continue
            if default is None:
                msg = (
                    f'required parameter "{param}" not specified but is required for the the '
                    f'logging filter "{name}"'
                )
                raise TypeError(msg)
            kwargs[param] = default
    known = [p for params in _FILTERS.values() for p in params]
    for kwarg in kwargs:
        if kwarg not in known:
            msg = f'parameter "{kwarg}" is not one of the recognized logging options "{known}"'
            raise TypeError(msg)
    return detected


def _caller() -> tuple[str, str, int, int]:
    """The first frame outside rclpy's logging: its function, file, line and instruction."""
    frame = sys._getframe(1)
    rclpy_dir = os.path.dirname(_HERE)
    while frame.f_back is not None and os.path.realpath(frame.f_code.co_filename).startswith(
        rclpy_dir
    ):
        frame = frame.f_back
    return frame.f_code.co_name, frame.f_code.co_filename, frame.f_lineno, frame.f_lasti


class RcutilsLogger:
    """rclpy's logger: `get_logger().info(msg, once=True)` and the rest."""

    def __init__(self, name: str = "") -> None:
        self.name = name
        self.contexts: dict[tuple[str, str, int, int], dict[str, Any]] = {}

    def get_child(self, name: str) -> RcutilsLogger:
        if not name:
            msg = "Child logger name must not be empty."
            raise ValueError(msg)
        return RcutilsLogger(f"{self.name}.{name}" if self.name else name)

    def set_level(self, level: Any) -> None:
        from rclpy.logging import LoggingSeverity  # noqa: PLC0415  # as rclpy: a cycle

        graph_ros2.current().logger_levels[self.name] = int(LoggingSeverity(level))

    def get_effective_level(self) -> Any:
        from rclpy.logging import LoggingSeverity  # noqa: PLC0415

        return LoggingSeverity(graph_ros2.current().effective_severity(self.name))

    def is_enabled_for(self, severity: Any) -> bool:
        from rclpy.logging import LoggingSeverity  # noqa: PLC0415

        level = int(LoggingSeverity(severity))
        return level >= graph_ros2.current().effective_severity(self.name)

    def log(self, message: Any, severity: Any, **kwargs: Any) -> bool:
        """Log `message` at `severity` unless the level or a filter holds it back."""
        from rclpy.logging import LoggingSeverity  # noqa: PLC0415

        severity = LoggingSeverity(severity)
        name = kwargs.pop("name", self.name)
        detected = _filters_of(kwargs)
        caller = _caller()
        context = self.contexts.get(caller)
        if context is None:
            context = {"name": name, "severity": severity, "filters": detected}
            for flt in detected:
                for param, default in _FILTERS[flt].items():
                    context[param] = kwargs.get(param, default)
            if "throttle" in detected and context["throttle_time_source_type"] != (
                "RCUTILS_STEADY_TIME"
            ):
                source = context["throttle_time_source_type"]
                msg = (
                    f'Received throttle_time_source_type of "{source}"; currently only '
                    "RCUTILS_STEADY_TIME is supported"
                )
                raise ValueError(msg)
            self.contexts[caller] = context
        else:
            if severity != context["severity"]:
                msg = "Logger severity cannot be changed between calls."
                raise ValueError(msg)
            if name != context["name"]:
                msg = "Logger name cannot be changed between calls."
                raise ValueError(msg)
            if detected != context["filters"]:
                msg = "Requested logging filters cannot be changed between calls."
                raise ValueError(msg)
            for flt in detected:
                params = _FILTERS[flt]
                if any(context[p] != kwargs.get(p, params[p]) for p in params):
                    msg = "Logging filter parameters cannot be changed between calls."
                    raise ValueError(msg)
        graph = graph_ros2.current()
        if int(severity) < graph.effective_severity(name):
            return False
        if not all(_passes(flt, context, graph.now) for flt in context["filters"]):
            return False
        level = graph_ros2.MASTER_LEVEL[int(severity)]
        graph.write_log(level, str(message), print_key=(caller, str(message)), logger=name)
        return True

    def debug(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, 10, **kwargs)

    def info(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, 20, **kwargs)

    def warning(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, 30, **kwargs)

    def warn(self, message: Any, **kwargs: Any) -> bool:
        """Deprecated in favor of warning (still there in Humble and Jazzy)."""
        return self.warning(message, **kwargs)

    def error(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, 40, **kwargs)

    def fatal(self, message: Any, **kwargs: Any) -> bool:
        return self.log(message, 50, **kwargs)


def _passes(name: str, context: dict[str, Any], now_ns: int) -> bool:
    """One filter's should_log, updating its state even when another filter holds the message
    back (as rcutils' macros do)."""
    if name == "throttle":
        last = context.get("throttle_last_logged")
        period = int(float(context["throttle_duration_sec"]) * 1e9)
        if last is not None and now_ns < last + period:
            return False
        context["throttle_last_logged"] = now_ns
        return True
    key = f"{name}_done"
    done = context.get(key, False)
    context[key] = True
    return done if name == "skip_first" else not done
