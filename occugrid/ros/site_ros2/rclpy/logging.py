"""rclpy.logging: LoggingSeverity, get_logger and the logger levels of the process."""

from __future__ import annotations

from enum import IntEnum
from typing import Any

from rclpy.impl.rcutils_logger import RcutilsLogger

from occugrid.ros import graph_ros2


class LoggingSeverity(IntEnum):
    """rcutils' severities."""

    UNSET = 0
    DEBUG = 10
    INFO = 20
    WARN = 30
    ERROR = 40
    FATAL = 50


def get_logger(name: str) -> RcutilsLogger:
    if not name:
        msg = "Logger name must not be empty."
        raise ValueError(msg)
    return RcutilsLogger(name)


def set_logger_level(name: str, level: Any) -> None:
    graph_ros2.current().logger_levels[name] = int(LoggingSeverity(level))


def get_logger_effective_level(name: str) -> LoggingSeverity:
    return LoggingSeverity(graph_ros2.current().effective_severity(name))


def get_logging_severity_from_string(log_severity: str) -> LoggingSeverity:
    return LoggingSeverity[log_severity.upper()]
