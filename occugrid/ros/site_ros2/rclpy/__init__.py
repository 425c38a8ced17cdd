"""rclpy for ROS 2 code, running on occugrid's in-process graph (occugrid.ros.graph_ros2).

Same names, signatures and errors as rclpy (Humble); the graph is the process itself: the
parameters come from the launch's `--ros-args`, subscriptions receive the replayed bag,
publications are recorded, time is the bag's clock. It never opens a socket or starts a thread;
see occugrid.ros.graph_ros2 for when callbacks run and how spin() ends with the bag.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from rclpy import (
    callback_groups,
    clock,
    duration,
    exceptions,
    executors,
    logging,
    qos,
    time,
    utilities,
)
from rclpy import node as node  # `rclpy.node` after `import rclpy`
from rclpy.node import Node
from rclpy.parameter import Parameter

from occugrid.ros import graph_ros2


def init(
    *,
    args: Sequence[str] | None = None,
    context: Any = None,
    domain_id: int | None = None,
    signal_handler_options: Any = None,
) -> None:
    """Parse the command line's `--ros-args` (`sys.argv` when args is None) and open the
    context; a second call raises RuntimeError."""
    graph_ros2.current().init(list(sys.argv if args is None else args))


def ok(*, context: Any = None) -> bool:
    """True until the context is shut down or the bag is over."""
    return utilities.ok()


def shutdown(*, context: Any = None, uninstall_handlers: bool | None = None) -> None:
    """Shut the context down; RuntimeError when it is not initialized or already shut down."""
    graph_ros2.current().shutdown_context(strict=True)


def try_shutdown(*, context: Any = None, uninstall_handlers: bool | None = None) -> None:
    utilities.try_shutdown()


def create_node(node_name: str, **kwargs: Any) -> Node:
    """rclpy.create_node: Node(node_name, ...)."""
    return Node(node_name, **kwargs)


def get_global_executor() -> executors.Executor:
    return executors.get_global_executor()


def spin(node: Node, executor: executors.Executor | None = None) -> None:
    """Deliver the rest of the bag to the node's callbacks; returns when the bag is over."""
    (executor or get_global_executor()).spin()


def spin_once(
    node: Node, *, executor: executors.Executor | None = None, timeout_sec: float | None = None
) -> None:
    """Deliver the next message stamped within `timeout_sec` (None: the next at all)."""
    (executor or get_global_executor()).spin_once(timeout_sec)


def spin_until_future_complete(
    node: Node,
    future: Any,
    executor: executors.Executor | None = None,
    timeout_sec: float | None = None,
) -> None:
    (executor or get_global_executor()).spin_until_future_complete(future, timeout_sec)


__all__ = [
    "Node",
    "Parameter",
    "callback_groups",
    "clock",
    "create_node",
    "duration",
    "exceptions",
    "executors",
    "init",
    "logging",
    "node",
    "ok",
    "qos",
    "shutdown",
    "spin",
    "spin_once",
    "spin_until_future_complete",
    "time",
    "try_shutdown",
    "utilities",
]
