"""launch_ros for Python launch files: Node, PushRosNamespace, FindPackageShare, ParameterValue.

The classes are occugrid.ros.launch_description's under launch_ros's module names; a Node only
describes the node, which occugrid's run starts (nothing here starts a process).
"""

from __future__ import annotations

from launch_ros import actions, parameter_descriptions, substitutions

__all__ = ["actions", "parameter_descriptions", "substitutions"]
