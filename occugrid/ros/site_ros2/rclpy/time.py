"""rclpy.time.Time: keyword-only, integer nanoseconds and a clock type, rclpy's checks."""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.clock import ClockType
from rclpy.duration import Duration

_CONVERSION = 1_000_000_000


class Time:
    """rclpy.time.Time(*, seconds=0, nanoseconds=0, clock_type=ClockType.SYSTEM_TIME);
    `Time()` is time zero, which tf2 reads as 'the latest'."""

    def __init__(
        self,
        *,
        seconds: float = 0,
        nanoseconds: int = 0,
        clock_type: ClockType = ClockType.SYSTEM_TIME,
    ) -> None:
        if not isinstance(clock_type, ClockType):
            msg = "Clock type must be a ClockType enum"
            raise TypeError(msg)
        if seconds < 0:
            msg = "Seconds value must not be negative"
            raise ValueError(msg)
        if nanoseconds < 0:
            msg = "Nanoseconds value must not be negative"
            raise ValueError(msg)
        total = int(seconds * 1e9) + int(nanoseconds)
        if total >= 2**63:
            msg = "Total nanoseconds value is too large to store in C time point."
            raise OverflowError(msg)
        self._nanoseconds = total
        self._clock_type = clock_type

    @property
    def nanoseconds(self) -> int:
        return self._nanoseconds

    @property
    def clock_type(self) -> ClockType:
        return self._clock_type

    def seconds_nanoseconds(self) -> tuple[int, int]:
        return divmod(self._nanoseconds, _CONVERSION)

    def __repr__(self) -> str:
        return f"Time(nanoseconds={self._nanoseconds}, clock_type={self._clock_type.name})"

    def __add__(self, other: Any) -> Time:
        if isinstance(other, Duration):
            return Time(
                nanoseconds=self._nanoseconds + other.nanoseconds, clock_type=self._clock_type
            )
        return NotImplemented

    __radd__ = __add__

    def __sub__(self, other: Any) -> Any:
        if isinstance(other, Time):
            if other.clock_type != self._clock_type:
                msg = "Can't subtract times with different clock types"
                raise TypeError(msg)
            return Duration(nanoseconds=self._nanoseconds - other.nanoseconds)
        if isinstance(other, Duration):
            return Time(
                nanoseconds=self._nanoseconds - other.nanoseconds, clock_type=self._clock_type
            )
        return NotImplemented

    def _other(self, other: Any) -> int:
        if isinstance(other, Time):
            if other.clock_type != self._clock_type:
                msg = "Can't compare times with different clock types"
                raise TypeError(msg)
            return other.nanoseconds
        msg = "Can't compare time with object of type: "
        raise TypeError(msg, type(other))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Time):
            return self._nanoseconds == self._other(other)
        return NotImplemented

    def __ne__(self, other: object) -> bool:
        if isinstance(other, Time):
            return self._nanoseconds != self._other(other)
        return NotImplemented

    def __lt__(self, other: Any) -> bool:
        return self._nanoseconds < self._other(other)

    def __le__(self, other: Any) -> bool:
        return self._nanoseconds <= self._other(other)

    def __gt__(self, other: Any) -> bool:
        return self._nanoseconds > self._other(other)

    def __ge__(self, other: Any) -> bool:
        return self._nanoseconds >= self._other(other)

    __hash__ = None  # type: ignore[assignment]

    def to_msg(self) -> Any:
        secs, nsecs = self.seconds_nanoseconds()
        return TimeMsg(sec=secs, nanosec=nsecs)

    @classmethod
    def from_msg(cls, msg: Any, clock_type: ClockType = ClockType.ROS_TIME) -> Time:
        if not isinstance(msg, TimeMsg):
            text = "Must pass a builtin_interfaces.msg.Time object"
            raise TypeError(text)
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec, clock_type=clock_type)
