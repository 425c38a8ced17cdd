"""launch.conditions: IfCondition and UnlessCondition (occugrid's)."""

from __future__ import annotations

from occugrid.ros.launch_description import IfCondition, UnlessCondition

__all__ = ["IfCondition", "UnlessCondition"]
