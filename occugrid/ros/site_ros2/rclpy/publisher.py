"""rclpy.publisher.Publisher: what the node publishes is recorded with the bag time."""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy

from occugrid.ros import graph_ros2


class Publisher:
    """rclpy.publisher.Publisher (made by Node.create_publisher)."""

    def __init__(self, msg_type: type, topic: str, qos_profile: Any) -> None:
        self.msg_type = msg_type
        self.topic = topic
        self.qos_profile = qos_profile
        self._graph = graph_ros2.current()
        # a transient-local publisher's last message reaches later subscriptions (ROS 1's latch)
        latched = qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        self._adv = self._graph.advertise(
            topic, msg_type.__msgtype__.replace("/msg/", "/"), latch=latched
        )

    @property
    def topic_name(self) -> str:
        return self.topic

    def publish(self, msg: Any) -> None:
        """Publish `msg`, an instance of the publisher's type (rclpy raises TypeError else)."""
        if not isinstance(msg, self.msg_type):
            text = f"Expected {self.msg_type}, got {type(msg)}"
            raise TypeError(text)
        self._graph.publish(self._adv, msg)

    def get_subscription_count(self) -> int:
        return self._graph.num_subscribers(self.topic)

    def destroy(self) -> None:
        self._graph.unadvertise(self._adv)
