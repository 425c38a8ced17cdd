"""rclpy.qos: QoSProfile with rclpy's validation, the policies, their old aliases and presets.

A replayed bag needs no QoS emulation (facts berkeley-lab6-ros2.md §2.3): a profile is checked
and kept, and the runner may warn about one that would receive nothing on the robot.
"""

from __future__ import annotations

from enum import Enum, IntEnum
from typing import Any

from rclpy.duration import Duration
from rclpy.exceptions import InvalidQoSProfileException


class HistoryPolicy(IntEnum):
    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2
    UNKNOWN = 3


class ReliabilityPolicy(IntEnum):
    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2
    UNKNOWN = 3


class DurabilityPolicy(IntEnum):
    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2
    UNKNOWN = 3


class LivelinessPolicy(IntEnum):
    SYSTEM_DEFAULT = 0
    AUTOMATIC = 1
    MANUAL_BY_TOPIC = 3
    UNKNOWN = 4


# The names rclpy kept for code written before Foxy.
QoSHistoryPolicy = HistoryPolicy
QoSReliabilityPolicy = ReliabilityPolicy
QoSDurabilityPolicy = DurabilityPolicy
QoSLivelinessPolicy = LivelinessPolicy

_POLICIES = {
    "history": HistoryPolicy,
    "reliability": ReliabilityPolicy,
    "durability": DurabilityPolicy,
    "liveliness": LivelinessPolicy,
}
_DURATIONS = ("lifespan", "deadline", "liveliness_lease_duration")


def _checked(name: str, value: Any) -> Any:
    """rclpy's setter assertions for one QoSProfile slot."""
    policy = _POLICIES.get(name)
    if policy is not None:
        assert isinstance(value, policy | int), f"{name} must be a {policy.__name__} or int"
        return policy(value)
    if name == "depth":
        assert isinstance(value, int), "depth must be an int"
    elif name in _DURATIONS:
        assert isinstance(value, Duration), f"{name} must be a Duration"
    else:
        assert isinstance(value, bool), f"{name} must be a bool"
    return value


def _slot(name: str) -> property:
    def get(self: QoSProfile) -> Any:
        return getattr(self, "_" + name)

    def set_(self: QoSProfile, value: Any) -> None:
        setattr(self, "_" + name, _checked(name, value))

    return property(get, set_)


class QoSProfile:
    """rclpy.qos.QoSProfile(**kwargs): only its slot names; history or depth required; a
    KEEP_LAST history needs a depth; the rest default to rmw's default profile."""

    __slots__ = (
        "_avoid_ros_namespace_conventions",
        "_deadline",
        "_depth",
        "_durability",
        "_history",
        "_lifespan",
        "_liveliness",
        "_liveliness_lease_duration",
        "_reliability",
    )

    history = _slot("history")
    depth = _slot("depth")
    reliability = _slot("reliability")
    durability = _slot("durability")
    lifespan = _slot("lifespan")
    deadline = _slot("deadline")
    liveliness = _slot("liveliness")
    liveliness_lease_duration = _slot("liveliness_lease_duration")
    avoid_ros_namespace_conventions = _slot("avoid_ros_namespace_conventions")

    def __init__(self, **kwargs: Any) -> None:
        assert all("_" + key in self.__slots__ for key in kwargs), (
            f"Invalid arguments passed to constructor: {kwargs.keys()!r}"
        )
        if "history" not in kwargs and "depth" not in kwargs:
            msg = "History and/or depth settings are required."
            raise InvalidQoSProfileException(msg)
        history = kwargs.get("history", HistoryPolicy.KEEP_LAST)
        if history == HistoryPolicy.KEEP_LAST and "depth" not in kwargs:
            msg = "History set to KEEP_LAST without a depth setting."
            raise InvalidQoSProfileException(msg)
        values = {
            "history": history,
            "depth": kwargs.get("depth", 10),
            "reliability": kwargs.get("reliability", ReliabilityPolicy.RELIABLE),
            "durability": kwargs.get("durability", DurabilityPolicy.VOLATILE),
            "lifespan": kwargs.get("lifespan", Duration()),
            "deadline": kwargs.get("deadline", Duration()),
            "liveliness": kwargs.get("liveliness", LivelinessPolicy.SYSTEM_DEFAULT),
            "liveliness_lease_duration": kwargs.get("liveliness_lease_duration", Duration()),
            "avoid_ros_namespace_conventions": kwargs.get("avoid_ros_namespace_conventions", False),
        }
        for name, value in values.items():
            setattr(self, name, value)  # through the checking setters

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, QoSProfile):
            return False
        return all(getattr(self, s) == getattr(other, s) for s in self.__slots__)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        inner = ", ".join(f"{s[1:]}={getattr(self, s)!r}" for s in sorted(self.__slots__))
        return f"QoSProfile({inner})"


qos_profile_system_default = QoSProfile(
    history=HistoryPolicy.SYSTEM_DEFAULT,
    depth=0,
    reliability=ReliabilityPolicy.SYSTEM_DEFAULT,
    durability=DurabilityPolicy.SYSTEM_DEFAULT,
)
qos_profile_sensor_data = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT
)
qos_profile_services_default = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10)
qos_profile_parameters = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000)
qos_profile_parameter_events = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000)
qos_profile_action_status_default = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


class QoSPresetProfiles(Enum):
    SYSTEM_DEFAULT = qos_profile_system_default
    SENSOR_DATA = qos_profile_sensor_data
    SERVICES_DEFAULT = qos_profile_services_default
    PARAMETERS = qos_profile_parameters
    PARAMETER_EVENTS = qos_profile_parameter_events
    ACTION_STATUS_DEFAULT = qos_profile_action_status_default

    @classmethod
    def short_keys(cls) -> list[str]:
        return [m.name.lower() for m in cls]

    @classmethod
    def get_from_short_key(cls, name: str) -> QoSProfile:
        return cls[name.upper()].value
