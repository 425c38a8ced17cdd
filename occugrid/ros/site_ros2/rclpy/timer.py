"""rclpy.timer.Timer: a callback every period of bag time (Node.create_timer)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.subscription import guarded

from occugrid.ros import graph_ros2


class Timer:
    """rclpy.timer.Timer: `callback()` every `timer_period_ns` of the replay clock."""

    def __init__(self, callback: Callable[[], Any], timer_period_ns: int) -> None:
        self.callback = callback
        self.timer_period_ns = timer_period_ns
        self._graph = graph_ros2.current()
        self._run = guarded(callback)
        self._handle: Any = None
        self.reset()

    def _fire(self, _now_ns: int) -> None:
        self._run()

    def cancel(self) -> None:
        if self._handle is not None:
            self._graph.cancel_timer(self._handle)
            self._handle = None

    def is_canceled(self) -> bool:
        return self._handle is None

    def reset(self) -> None:
        self.cancel()
        self._handle = self._graph.add_timer(self.timer_period_ns, self._fire, oneshot=False)

    def is_ready(self) -> bool:
        return False

    def time_since_last_call(self) -> int:
        return 0

    def time_until_next_call(self) -> int | None:
        return None if self._handle is None else self._handle.deadline - self._graph.now

    def destroy(self) -> None:
        self.cancel()
