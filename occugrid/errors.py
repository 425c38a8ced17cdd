"""The exceptions a user of occugrid can meet, each with a message that says what to do."""

from __future__ import annotations


class OccugridError(Exception):
    """Base of every error occugrid raises on purpose; the command line prints its message."""


class BagError(OccugridError):
    """A bag is missing, unreadable, corrupt, or lacks a topic the lab needs."""


class BrokenIndexError(BagError):
    """A ROS1 bag whose index is broken: `rosbag reindex` repairs it. `reason` says what is
    broken (e.g. "its index records are inconsistent")."""

    def __init__(self, message: str, reason: str = "") -> None:
        super().__init__(message)
        self.reason = reason


class MessageError(OccugridError):
    """A message has a field of the wrong type or a type occugrid does not know."""


class SubmissionError(OccugridError):
    """A submission cannot be loaded or does not have the API the lab asks for."""


class SimError(OccugridError):
    """A simulation cannot be set up as asked (unknown stage, bad duration, no room to drive)."""


class LaunchError(OccugridError):
    """A roslaunch file is malformed, uses what occugrid does not support, or lacks an arg value."""


class NodeError(SubmissionError):
    """A student's ROS node crashed, or exited with an error status, before the bag was over."""


class SandboxError(OccugridError):
    """The sandbox cannot run as asked (bad path, bubblewrap required but unusable, survivors)."""


class CarmenError(OccugridError):
    """A CARMEN log is missing, unreadable, or has a malformed line."""


class MissingExtraError(OccugridError):
    """A command needs a package of one of the kit's extras (instructor) that is not installed."""
