"""ROS 2 message classes as rosidl_python generates them, derived from rosbags' Humble store.

ROS 2 student code meets messages that differ from ROS 1's (facts berkeley-lab6-ros2.md §2.7):
constructors take field keywords only, every setter checks the value's type and range with
rosidl's assertion messages (so `Point(x=1)` fails here as on the robot), `float32[]` and other
numeric sequences are `array.array`, fixed-size numeric arrays are numpy arrays,
`builtin_interfaces/Time` has `sec`/`nanosec`, headers have no `seq`, and `Quaternion()` is the
identity (w = 1). Each class is generated from the ROS2_HUMBLE store's field definitions (the same
code rosidl's `_msg.py.em` template writes per field), never by hand; `from_rosbags` converts a
rosbags object read from a bag at the boundary.

This module knows messages only: nothing here reads a bag or runs a node.
"""

from __future__ import annotations

import array
import linecache
import math
import sys
from collections import UserList, UserString
from collections.abc import Callable, Sequence, Set
from typing import Any, ClassVar

import numpy as np

from occugrid.errors import MessageError
from occugrid.msgs import ROS2_STORE, Message, normalize_msgtype

# Node kinds of rosbags field definitions.
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4

# Field defaults the .msg files give and rosbags' store does not keep
# (ros2/common_interfaces@humble geometry_msgs/msg/Quaternion.msg: `float64 w 1`).
_FIELD_DEFAULTS: dict[str, dict[str, str]] = {"geometry_msgs/msg/Quaternion": {"w": "1.0"}}

# rosidl's Python type of each IDL base type, its range check and its array.array type code.
_INTS = {
    "int8": (-(2**7), 2**7, "b"),
    "uint8": (0, 2**8, "B"),
    "char": (0, 2**8, "B"),
    "int16": (-(2**15), 2**15, "h"),
    "uint16": (0, 2**16, "H"),
    "int32": (-(2**31), 2**31, "i"),
    "uint32": (0, 2**32, "I"),
    "int64": (-(2**63), 2**63, "q"),
    "uint64": (0, 2**64, "Q"),
}
_FLOATS = {
    "float32": ("float", "3.402823466e+38", "f", np.float32),
    "float64": ("double", "1.7976931348623157e+308", "d", np.float64),
}
_NUMPY = {
    **{k: np.dtype(f"{'u' if lo == 0 else ''}int{8 * array.array(c).itemsize}")
       for k, (lo, _, c) in _INTS.items()},
    "float32": np.dtype(np.float32),
    "float64": np.dtype(np.float64),
}  # fmt: skip


class Ros2Message(Message):
    """Base of the generated classes: value equality, rosidl's repr and field listing.

    It is an `occugrid.msgs.Message` so the in-process graph copies it slot by slot at publish
    (the slots are rosidl's `_name` storage, so the copy bypasses the setters' checks)."""

    __slots__ = ()
    _fields_and_field_types: ClassVar[dict[str, str]] = {}

    def __init__(self, **kwargs: Any) -> None:  # replaced per class by the generated one
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, self.__class__):
            return False
        return all(_equal(getattr(self, s), getattr(other, s)) for s in self.__slots__)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        inner = ", ".join(f"{s[1:]}={getattr(self, s)!r}" for s in self.__slots__)
        return f"{self.__class__.__module__}.{self.__class__.__name__}({inner})"

    @classmethod
    def get_fields_and_field_types(cls) -> dict[str, str]:
        return dict(cls._fields_and_field_types)


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    return bool(a == b)


_CLASSES: dict[str, type] = {}


def msg_class(msgtype: str) -> type:
    """The rosidl-style class of `msgtype` (`pkg/msg/Name` or `pkg/Name`)."""
    msgtype = normalize_msgtype(msgtype)
    cls = _CLASSES.get(msgtype)
    if cls is None:
        if msgtype not in ROS2_STORE.fielddefs:
            msg = f"unknown ROS 2 message type {msgtype!r}"
            raise MessageError(msg)
        cls = _CLASSES[msgtype] = _generate(msgtype)
    return cls


def lazy_package(module_name: str) -> tuple[list[str], Callable[[str], type]]:
    """`__all__` and a module `__getattr__` for the module `PKG.msg` (its `__name__`): its
    classes are generated when first imported, not all at once (most code takes a few)."""
    pkg = module_name.split(".", maxsplit=1)[0]
    prefix = f"{pkg}/msg/"
    names = [t[len(prefix) :] for t in ROS2_STORE.fielddefs if t.startswith(prefix)]
    module = sys.modules[module_name]

    def getattr_(name: str) -> type:
        if name not in names:
            msg = f"module {module_name!r} has no attribute {name!r}"
            raise AttributeError(msg)
        cls = msg_class(prefix + name)
        setattr(module, name, cls)
        return cls

    return names, getattr_


# -- code generation, as rosidl_generator_py's _msg.py.em ----------------------------------------


def _idl_type(node: tuple[int, Any]) -> str:
    """The field's type as get_fields_and_field_types() names it."""
    kind, rest = node
    if kind == _BASE:
        return {"float32": "float", "float64": "double"}.get(rest[0], rest[0])
    if kind == _NAME:
        return rest.replace("/msg/", "/")
    inner = _idl_type(rest[0])
    return f"{inner}[{rest[1]}]" if kind == _ARRAY else f"sequence<{inner}>"


def _scalar_check(name: str, typ: str, var: str = "value") -> tuple[str, str]:
    """(condition, message) of rosidl's assertion for one base-type value."""
    if typ in _FLOATS:
        return f"isinstance({var}, float)", f"The '{name}' field must be of type 'float'"
    if typ in _INTS:
        return f"isinstance({var}, int)", f"The '{name}' field must be of type 'int'"
    if typ == "bool":
        return f"isinstance({var}, bool)", f"The '{name}' field must be of type 'bool'"
    if typ == "string":
        return f"isinstance({var}, str)", f"The '{name}' field must be of type 'str'"
    return (
        f"isinstance({var}, (bytes, bytearray)) and len({var}) == 1",
        f"The '{name}' field must be of type 'bytes' or 'ByteString' with length 1",
    )


def _range_check(name: str, typ: str) -> tuple[str, str] | None:
    if typ in _FLOATS:
        word, bound, _, _ = _FLOATS[typ]
        return (
            f"not (value < -{bound} or value > {bound}) or math.isinf(value)",
            f"The '{name}' field must be a {word} in [-{bound}, {bound}]",
        )
    if typ in _INTS:
        lo, hi, _ = _INTS[typ]
        kind = "an unsigned integer" if lo == 0 else "an integer"
        return (
            f"value >= {lo} and value < {hi}",
            f"The '{name}' field must be {kind} in [{lo}, {hi - 1}]",
        )
    return None


def _default_expr(msgtype: str, name: str, node: tuple[int, Any], deps: dict[str, type]) -> str:
    kind, rest = node
    given = _FIELD_DEFAULTS.get(msgtype, {}).get(name)
    if given is not None:
        return given
    if kind == _BASE:
        typ = rest[0]
        if typ in _FLOATS:
            return "0.0"
        if typ in _INTS:
            return "0"
        return {"bool": "False", "string": "''"}.get(typ, "bytes([0])")
    if kind == _NAME:
        deps[_cls_var(rest)] = msg_class(rest)
        return f"{_cls_var(rest)}()"
    sub, count = rest
    if kind == _ARRAY:
        if sub[0] == _BASE and sub[1][0] in _NUMPY:
            return f"numpy.zeros({count}, dtype=numpy.{_NUMPY[sub[1][0]].name})"
        return f"[{_default_expr(msgtype, name, sub, deps)} for _ in range({count})]"
    if sub[0] == _BASE and sub[1][0] in _NUMPY:
        return f"array.array('{_typecode(sub[1][0])}', [])"
    return "[]"


def _init_lines(msgtype: str, name: str, node: tuple[int, Any], deps: dict[str, type]) -> list[str]:
    """The constructor's lines for one field: the given value checked as the setter checks it
    (numbers first converted into the field's array type, as rosidl's constructor does), else
    the default, which needs no check."""
    kind, rest = node
    default = _default_expr(msgtype, name, node, deps)
    first: list[str] = []
    if kind in (_ARRAY, _SEQUENCE) and rest[0][0] == _BASE and rest[0][1][0] in _NUMPY:
        typ = rest[0][1][0]
        if kind == _SEQUENCE:
            first = [f"value = array.array('{_typecode(typ)}', value)"]
        else:
            first = [
                f"value = numpy.array(value, dtype=numpy.{_NUMPY[typ].name})",
                f"assert value.shape == ({rest[1]}, )",
            ]
    body = [*first, *_checks(msgtype, name, node, deps), f"self._{name} = value"]
    return [
        f"        if {name!r} in kwargs:",
        f"            value = kwargs[{name!r}]",
        *("            " + line for line in body),
        "        else:",
        f"            self._{name} = {default}",
    ]


def _typecode(typ: str) -> str:
    return _FLOATS[typ][2] if typ in _FLOATS else _INTS[typ][2]


def _cls_var(msgtype: str) -> str:
    return "_" + msgtype.replace("/", "__")


def _checks(msgtype: str, name: str, node: tuple[int, Any], deps: dict[str, type]) -> list[str]:
    """rosidl's setter for one field, without its final `self._name = value`: the checks of
    `value` and its conversion into the field's array type (unindented)."""
    kind, rest = node
    out: list[str] = []
    if kind == _BASE:
        cond, text = _scalar_check(name, rest[0])
        out.append(f"assert {cond}, {text!r}")
        ranged = _range_check(name, rest[0])
        if ranged is not None:
            out.append(f"assert {ranged[0]}, {ranged[1]!r}")
    elif kind == _NAME:
        var = _cls_var(rest)
        deps[var] = msg_class(rest)
        short = rest.rsplit("/", 1)[1]
        text = f"The '{name}' field must be a sub message of type '{short}'"
        out.append(f"assert isinstance(value, {var}), {text!r}")
    else:
        sub, count = rest
        seq = (
            "(isinstance(value, (Sequence, Set, UserList)) and not isinstance(value, "
            "(str, UserString))"
        )
        length = f" and len(value) == {count}" if kind == _ARRAY else ""
        with_length = f" with length {count}" if kind == _ARRAY else ""
        if sub[0] == _BASE:
            typ = sub[1][0]
            cond, _ = _scalar_check(name, typ, "v")
            pytype = (
                "float" if typ in _FLOATS else {"bool": "bool", "string": "str"}.get(typ, "int")
            )
            text = (
                f"The '{name}' field must be a set or sequence{with_length} and each value of "
                f"type '{pytype}'"
            )
            if typ in _NUMPY and kind == _ARRAY:
                dtype = _NUMPY[typ].name
            check = f"assert {seq}{length} and all({cond} for v in value)), {text!r}"
            if typ in _NUMPY and kind == _ARRAY:
                dtype = _NUMPY[typ].name
                out += [
                    "if isinstance(value, numpy.ndarray):",
                    f"    assert value.dtype == numpy.{dtype}, "
                    f"\"The '{name}' numpy.ndarray() must have the dtype of 'numpy.{dtype}'\"",
                    f"    assert value.size == {count}, "
                    f"\"The '{name}' numpy.ndarray() must have a size of {count}\"",
                    "else:",
                    f"    {check}",
                    f"    value = numpy.array(value, dtype=numpy.{dtype})",
                ]
            elif typ in _NUMPY:
                code = _typecode(typ)
                out += [
                    "if isinstance(value, array.array):",
                    f"    assert value.typecode == '{code}', "
                    f"\"The '{name}' array.array() must have the type code of '{code}'\"",
                    "else:",
                    f"    {check}",
                    f"    value = array.array('{code}', value)",
                ]
            else:
                out.append(check)
        else:
            var = _cls_var(sub[1])
            deps[var] = msg_class(sub[1])
            short = sub[1].rsplit("/", 1)[1]
            text = (
                f"The '{name}' field must be a set or sequence{with_length} and each value of "
                f"type '{short}'"
            )
            out.append(
                f"assert {seq}{length} and all(isinstance(v, {var}) for v in value)), {text!r}"
            )
    return out


def _generate(msgtype: str) -> type:
    consts, fields = ROS2_STORE.fielddefs[msgtype]
    pkg, _, name = msgtype.split("/")
    deps: dict[str, type] = {}
    slots = [f"_{f}" for f, _ in fields]
    lines = [f"class {name}(Ros2Message):", f"    __slots__ = {tuple(slots)!r}"]
    init = [
        "    def __init__(self, **kwargs):",
        "        if not _FIELDS.issuperset(kwargs):",
        "            raise AssertionError('Invalid arguments passed to constructor: %s' % "
        "', '.join(sorted(k for k in kwargs if k not in _FIELDS)))",
    ]
    for field, node in fields:
        init += _init_lines(msgtype, field, node, deps)
    if not fields:
        init.append("        pass")
    lines += init
    for field, node in fields:
        lines += [
            "    @property",
            f"    def {field}(self):",
            f"        return self._{field}",
            f"    @{field}.setter",
            f"    def {field}(self, value):",
            *("        " + line for line in _checks(msgtype, field, node, deps)),
            f"        self._{field} = value",
        ]
    namespace: dict[str, Any] = {
        "Ros2Message": Ros2Message,
        "array": array,
        "math": math,
        "numpy": np,
        "Sequence": Sequence,
        "Set": Set,
        "UserList": UserList,
        "UserString": UserString,
        "_FIELDS": frozenset(f for f, _ in fields),
        **deps,
    }
    source = "\n".join(lines) + "\n"
    filename = f"<rosidl {msgtype}>"
    # a traceback through a setter shows its assertion, as one through rosidl's file does
    linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
    exec(compile(source, filename, "exec"), namespace)  # the class rosidl would write
    cls = namespace[name]
    cls.__module__ = f"{pkg}.msg"
    cls.__qualname__ = name
    cls.__msgtype__ = msgtype
    cls._fields = list(fields)
    cls._fields_and_field_types = {f: _idl_type(n) for f, n in fields}
    cls.SLOT_TYPES = tuple(_idl_type(n) for _, n in fields)
    for cname, _ctype, cvalue in consts:
        setattr(cls, cname, cvalue)
    return cls


# -- conversion at the bag boundary ----------------------------------------------------------------


def from_rosbags(obj: Any) -> Any:
    """The rosidl-style message for a rosbags object of the ROS 2 store, filled without the
    setters' checks (a bag's values are already of their declared types)."""
    cls, fields = _converter(obj.__msgtype__)
    msg = cls.__new__(cls)
    for name, slot, convert in fields:
        setattr(msg, slot, convert(getattr(obj, name)))
    return msg


_CONVERTERS: dict[str, tuple[type, list[tuple[str, str, Callable[[Any], Any]]]]] = {}


def _converter(msgtype: str) -> tuple[type, list[tuple[str, str, Callable[[Any], Any]]]]:
    """The class of `msgtype` and, per field, its name, slot and value converter (worked out
    once per type: a bag holds thousands of messages of a few types)."""
    known = _CONVERTERS.get(msgtype)
    if known is None:
        cls = msg_class(msgtype)
        known = _CONVERTERS[msgtype] = (
            cls,
            [(name, f"_{name}", _value_converter(node)) for name, node in cls._fields],
        )
    return known


def _value_converter(node: tuple[int, Any]) -> Callable[[Any], Any]:
    kind, rest = node
    if kind == _BASE:
        typ = rest[0]
        return float if typ in _FLOATS else int if typ in _INTS else _same
    if kind == _NAME:
        return from_rosbags
    sub = rest[0]
    if sub[0] == _BASE and sub[1][0] in _NUMPY:
        dtype, code = _NUMPY[sub[1][0]], _typecode(sub[1][0])
        if kind == _ARRAY:
            return lambda value: np.array(value, dtype=dtype)

        def numbers(value: Any) -> array.array[Any]:
            out = array.array(code)
            out.frombytes(np.ascontiguousarray(value, dtype=dtype).tobytes())
            return out

        return numbers
    if sub[0] == _BASE:
        return list
    element = _value_converter(sub)
    return lambda value: [element(v) for v in value]


def _same(value: Any) -> Any:
    return value


def to_rosbags(msg: Any) -> Any:
    """The rosbags object of the ROS 2 store for a rosidl-style message (to write a bag)."""
    cls = type(msg)
    store_cls = ROS2_STORE.types[cls.__msgtype__]
    values = {name: _raw(getattr(msg, f"_{name}"), node) for name, node in cls._fields}
    return store_cls(**values)


def _raw(value: Any, node: tuple[int, Any]) -> Any:
    kind, rest = node
    if kind == _BASE:
        return value
    if kind == _NAME:
        return to_rosbags(value)
    sub = rest[0]
    if sub[0] == _BASE and sub[1][0] in _NUMPY:
        return np.asarray(value, dtype=_NUMPY[sub[1][0]])
    if sub[0] == _BASE:
        return list(value)
    return [_raw(v, sub) for v in value]
