"""launch_ros.substitutions: FindPackageShare and FindPackagePrefix (occugrid's)."""

from __future__ import annotations

from occugrid.ros.launch_description import FindPackagePrefix, FindPackageShare

__all__ = ["FindPackagePrefix", "FindPackageShare"]
