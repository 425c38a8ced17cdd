"""launch_ros.actions: Node and PushRosNamespace (occugrid's)."""

from __future__ import annotations

from occugrid.ros.launch_description import Node, PushRosNamespace

__all__ = ["Node", "PushRosNamespace"]
