"""rclpy.parameter.Parameter: a name, a type inferred as rclpy infers it, a value."""

from __future__ import annotations

import array
from enum import Enum
from typing import Any

from rcl_interfaces.msg import ParameterType, ParameterValue


class Parameter:
    """rclpy.parameter.Parameter(name, type_=None, value=None)."""

    class Type(Enum):
        NOT_SET = 0
        BOOL = 1
        INTEGER = 2
        DOUBLE = 3
        STRING = 4
        BYTE_ARRAY = 5
        BOOL_ARRAY = 6
        INTEGER_ARRAY = 7
        DOUBLE_ARRAY = 8
        STRING_ARRAY = 9

        @classmethod
        def from_parameter_value(cls, parameter_value: Any) -> Parameter.Type:
            """The type of a value; bool is checked before int (rclpy's order)."""
            if parameter_value is None:
                return cls.NOT_SET
            if isinstance(parameter_value, bool):
                return cls.BOOL
            if isinstance(parameter_value, int):
                return cls.INTEGER
            if isinstance(parameter_value, float):
                return cls.DOUBLE
            if isinstance(parameter_value, str):
                return cls.STRING
            if isinstance(parameter_value, list | tuple | array.array):
                for kind, element in (
                    (cls.BYTE_ARRAY, bytes),
                    (cls.BOOL_ARRAY, bool),
                    (cls.INTEGER_ARRAY, int),
                    (cls.DOUBLE_ARRAY, float),
                    (cls.STRING_ARRAY, str),
                ):
                    if all(isinstance(v, element) for v in parameter_value):
                        return kind
                msg = (
                    "The given value is not a list of one of the allowed types "
                    f'"{parameter_value}".'
                )
                raise TypeError(msg)
            msg = f'The given value is not one of the allowed types "{parameter_value}".'
            raise TypeError(msg)

        def check(self, parameter_value: Any) -> bool:
            """Whether `parameter_value` is of this type (rclpy's isinstance checks)."""
            if self is Parameter.Type.NOT_SET:
                return parameter_value is None
            scalar = _SCALARS.get(self.name)
            if scalar is not None:
                return isinstance(parameter_value, scalar)
            element = _ELEMENTS[self.name]
            return isinstance(parameter_value, list | tuple | array.array) and all(
                isinstance(v, element) for v in parameter_value
            )

    def __init__(self, name: str, type_: Parameter.Type | None = None, value: Any = None) -> None:
        if type_ is None:
            type_ = Parameter.Type.from_parameter_value(value)
        if not isinstance(type_, Parameter.Type):
            msg = f"type must be an instance of '{Parameter.Type!r}'"
            raise TypeError(msg)
        if not type_.check(value):
            msg = f"Type '{type_}' and value '{value}' do not agree"
            raise ValueError(msg)
        self._type_ = type_
        self._name = name
        self._value = value

    @property
    def name(self) -> str:
        return self._name

    @property
    def type_(self) -> Parameter.Type:
        return self._type_

    @property
    def value(self) -> Any:
        return self._value

    def get_parameter_value(self) -> Any:
        """The value as an rcl_interfaces/ParameterValue message."""
        message = ParameterValue(type=self._type_.value)
        if self._type_ is not Parameter.Type.NOT_SET:
            field = f"{self._type_.name.lower()}_value"
            is_array = self._type_.name.endswith("_ARRAY")
            setattr(message, field, list(self._value) if is_array else self._value)
        return message

    def __repr__(self) -> str:
        return f"Parameter(name={self._name!r}, type_={self._type_}, value={self._value!r})"


_SCALARS = {"BOOL": bool, "INTEGER": int, "DOUBLE": float, "STRING": str}
_ELEMENTS = {
    "BYTE_ARRAY": bytes,
    "BOOL_ARRAY": bool,
    "INTEGER_ARRAY": int,
    "DOUBLE_ARRAY": float,
    "STRING_ARRAY": str,
}


__all__ = ["Parameter", "ParameterType"]
