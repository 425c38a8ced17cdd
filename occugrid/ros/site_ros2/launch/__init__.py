"""launch (ROS 2) for Python launch files: the parts lab launch files use, from occugrid.

The classes are occugrid.ros.launch_description's, under launch's own module names; they only
describe, and occugrid.ros.launch_ros2 evaluates what generate_launch_description() returns.
"""

from __future__ import annotations

from launch import actions, conditions, launch_description_sources, substitutions

from occugrid.ros.launch_description import (
    Action,
    LaunchContext,
    LaunchDescription,
    LaunchDescriptionSource,
    Substitution,
)

__all__ = [
    "Action",
    "LaunchContext",
    "LaunchDescription",
    "LaunchDescriptionSource",
    "Substitution",
    "actions",
    "conditions",
    "launch_description_sources",
    "substitutions",
]
