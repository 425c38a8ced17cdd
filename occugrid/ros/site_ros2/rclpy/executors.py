"""rclpy.executors: single- and multi-threaded executors; both run the replay's callbacks one at a
time in bag-time order (graph_ros2), which is what a single-threaded executor does."""

from __future__ import annotations

from typing import Any

from occugrid.ros import graph_ros2


class ExternalShutdownException(Exception):  # noqa: N818  # rclpy's name
    """The context was shut down while an executor spun."""


class Executor:
    def __init__(self, *, context: Any = None) -> None:
        self._nodes: list[Any] = []

    @property
    def context(self) -> Any:
        return graph_ros2.current()

    def add_node(self, node: Any) -> bool:
        if node in self._nodes:
            return False
        self._nodes.append(node)
        return True

    def remove_node(self, node: Any) -> None:
        if node in self._nodes:
            self._nodes.remove(node)

    def get_nodes(self) -> list[Any]:
        return list(self._nodes)

    def spin(self) -> None:
        graph_ros2.current().spin_all()

    def spin_once(self, timeout_sec: float | None = None) -> None:
        timeout = None if timeout_sec is None or timeout_sec < 0 else int(timeout_sec * 1e9)
        graph_ros2.current().spin_one(timeout)

    def spin_until_future_complete(self, future: Any, timeout_sec: float | None = None) -> None:
        graph = graph_ros2.current()
        while graph.ok() and not future.done():
            self.spin_once(timeout_sec)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        return True


class SingleThreadedExecutor(Executor):
    pass


class MultiThreadedExecutor(Executor):
    def __init__(self, num_threads: int | None = None, *, context: Any = None) -> None:
        super().__init__(context=context)
        self._num_threads = num_threads


_global_executor: list[Executor] = []


def get_global_executor() -> Executor:
    if not _global_executor:
        _global_executor.append(SingleThreadedExecutor())
    return _global_executor[0]
