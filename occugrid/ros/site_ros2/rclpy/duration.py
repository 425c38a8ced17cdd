"""rclpy.duration.Duration: keyword-only, integer nanoseconds, rclpy's checks."""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Duration as DurationMsg


class Duration:
    """rclpy.duration.Duration(*, seconds=0, nanoseconds=0)."""

    def __init__(self, *, seconds: float = 0, nanoseconds: int = 0) -> None:
        total = int(seconds * 1e9) + int(nanoseconds)
        if total <= -(2**63) or total >= 2**63:
            msg = "Total nanoseconds value is too large to store in C duration."
            raise OverflowError(msg)
        self._nanoseconds = total

    @property
    def nanoseconds(self) -> int:
        return self._nanoseconds

    def __repr__(self) -> str:
        return f"Duration(nanoseconds={self._nanoseconds})"

    def __str__(self) -> str:
        return f"{self._nanoseconds} nanoseconds" if self._nanoseconds else "0 nanoseconds"

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Duration):
            return self._nanoseconds == other._nanoseconds
        msg = f"Can't compare duration with object of type: {type(other)}"
        raise TypeError(msg)

    def __ne__(self, other: object) -> bool:
        return not self.__eq__(other)

    def _check(self, other: Any) -> int:
        if isinstance(other, Duration):
            return other._nanoseconds
        msg = "Can't compare duration with object of type: "
        raise TypeError(msg, type(other))

    def __lt__(self, other: Any) -> bool:
        return self._nanoseconds < self._check(other)

    def __le__(self, other: Any) -> bool:
        return self._nanoseconds <= self._check(other)

    def __gt__(self, other: Any) -> bool:
        return self._nanoseconds > self._check(other)

    def __ge__(self, other: Any) -> bool:
        return self._nanoseconds >= self._check(other)

    __hash__ = None  # type: ignore[assignment]

    def to_msg(self) -> Any:
        secs, nsecs = divmod(self._nanoseconds, 1_000_000_000)
        return DurationMsg(sec=secs, nanosec=nsecs)

    @classmethod
    def from_msg(cls, msg: Any) -> Duration:
        if not isinstance(msg, DurationMsg):
            msg_text = "Must pass a builtin_interfaces.msg.Duration object"
            raise TypeError(msg_text)
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec)
