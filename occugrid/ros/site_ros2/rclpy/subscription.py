"""rclpy.subscription.Subscription: the replayed bag's messages reach its callback."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from occugrid.ros import graph_ros2


def guarded(callback: Callable[..., Any]) -> Callable[..., Any]:
    """`callback` whose exception ends the spin it runs in (rclpy's executor re-raises it)."""

    def run(*args: Any) -> Any:
        try:
            return callback(*args)
        except Exception as exc:
            raise graph_ros2.CallbackRaised(exc) from exc

    return run


class Subscription:
    """rclpy.subscription.Subscription (made by Node.create_subscription)."""

    def __init__(
        self, msg_type: type, topic: str, callback: Callable[[Any], Any], qos_profile: Any
    ) -> None:
        self.msg_type = msg_type
        self.topic = topic
        self.callback = callback
        self.qos_profile = qos_profile
        self._graph = graph_ros2.current()
        msgtype = msg_type.__msgtype__.replace("/msg/", "/")
        self._graph.subscribed.setdefault(topic, (msgtype, int(qos_profile.reliability)))
        self._sub = self._graph.subscribe(topic, msgtype, guarded(callback), queue_size=None)

    @property
    def topic_name(self) -> str:
        return self.topic

    def destroy(self) -> None:
        self._graph.unsubscribe(self._sub)
