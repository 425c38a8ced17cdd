"""launch_ros.parameter_descriptions: ParameterValue and ParameterFile (occugrid's)."""

from __future__ import annotations

from occugrid.ros.launch_description import ParameterFile, ParameterValue

__all__ = ["ParameterFile", "ParameterValue"]
