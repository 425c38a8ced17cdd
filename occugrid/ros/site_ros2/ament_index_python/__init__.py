"""ament_index_python for Python launch files: the packages of the launch being evaluated."""

from __future__ import annotations

from ament_index_python.packages import (
    PackageNotFoundError,
    get_package_prefix,
    get_package_share_directory,
)

__all__ = ["PackageNotFoundError", "get_package_prefix", "get_package_share_directory"]
