"""ament_index_python.packages: a package's share folder, which is its own folder here.

Only meaningful while occugrid evaluates a launch file (the packages are that launch's).
"""

from __future__ import annotations

from occugrid.ros.launch_description import SubstitutionFailure, current_context


class PackageNotFoundError(KeyError):
    """Raised when a package is not known (ament_index_python's own class)."""


def get_package_share_directory(package_name: str, print_warning: bool = True) -> str:
    """The package's share folder (its own folder: colcon would install its files there)."""
    try:
        return str(current_context().package_folder(package_name))
    except SubstitutionFailure:
        msg = f"package '{package_name}' not found, searching: the launch's packages"
        raise PackageNotFoundError(msg) from None


def get_package_prefix(package_name: str) -> str:
    """The package's install prefix: without an install tree, its own folder too."""
    return get_package_share_directory(package_name)
