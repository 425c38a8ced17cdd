"""Names numpy 2 removed, resolved in a student's process as numpy 1.x meant them.

Both labs' solutions were written for the numpy the courses ran (1.x): a 2020 DD2410 solution
calls `np.PINF`, which numpy 2 answers with "np.PINF was removed in the NumPy 2.0 release".
`install()` gives numpy's module `__getattr__` (which numpy only consults for names it does
not have) a table of the removed names that have one faithful numpy-1.x meaning (`np.PINF` is
`np.inf`, `np.float_` is `np.float64`, `np.int` is Python's `int`, `np.product` is `np.prod`, ...);
each name used is logged once on stderr and remembered for the run's report (`used()`).
Real student code also imports helpers from numpy 1.x's private modules (an editor's
auto-import picked `from numpy.testing._private.utils import rand`): `PRIVATE` gives those
modules the same hook for the names they no longer have, with the definition of numpy 1.17 (the
numpy of the course's Ubuntu 20.04), reported as `module.name`. A removed name without a
faithful meaning (a helper `numpy.testing` no longer has) still fails, and `explain(exc)` words
the failure with the name and the numpy version the kit runs (both
labs' runners word a numpy failure with it: `occugrid.assignments.versions` defers to it).

The processes that run a student's code install it: the sandboxed capture process
(`occugrid.sandbox_capture`, for `grade` and `check`) for good, and `occugrid run` for the run only
(`installed()`, which puts numpy back as it was), so a run and a grade agree; never the grader.
"""

from __future__ import annotations

import builtins
import importlib
import random
import re
import sys
import sysconfig
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

# Where library code lives: its look-ups (`hasattr(np, "float_")` to tell numpy versions apart)
# get numpy 2's answer; only the student's own code gets numpy 1.x's.
_LIBRARY_DIRS = tuple(
    str(Path(p).resolve())
    for p in {
        *(sysconfig.get_paths()[k] for k in ("stdlib", "platstdlib", "purelib", "platlib")),
        str(Path(__file__).resolve().parents[1] / "occugrid"),
        str(Path(__file__).resolve().parents[1] / "grader"),
    }
)


def _asfarray(a: Any, dtype: Any = np.float64) -> np.ndarray:
    """numpy 1.x's asfarray: an array of an inexact type, float64 unless `dtype` is one."""
    dtype = np.dtype(dtype)
    return np.asarray(a, dtype=dtype if np.issubdtype(dtype, np.inexact) else np.float64)


def _in1d(ar1: Any, ar2: Any, assume_unique: bool = False, invert: bool = False, **kw: Any) -> Any:
    """numpy 1.x's in1d: isin of the flattened first array."""
    return np.isin(np.asarray(ar1).ravel(), ar2, assume_unique=assume_unique, invert=invert, **kw)


def _msort(a: Any) -> np.ndarray:
    """numpy 1.x's msort: sorted along the first axis."""
    return np.sort(a, axis=0)


# name -> (its numpy-1.x value, how numpy 2 spells it)
FAITHFUL: dict[str, tuple[Callable[[], Any], str]] = {
    "PINF": (lambda: np.inf, "np.inf"),
    "NINF": (lambda: -np.inf, "-np.inf"),
    "Inf": (lambda: np.inf, "np.inf"),
    "Infinity": (lambda: np.inf, "np.inf"),
    "infty": (lambda: np.inf, "np.inf"),
    "NaN": (lambda: np.nan, "np.nan"),
    "NAN": (lambda: np.nan, "np.nan"),
    "PZERO": (lambda: 0.0, "0.0"),
    "NZERO": (lambda: -0.0, "-0.0"),
    "float_": (lambda: np.float64, "np.float64"),
    "complex_": (lambda: np.complex128, "np.complex128"),
    "cfloat": (lambda: np.complex128, "np.complex128"),
    "singlecomplex": (lambda: np.complex64, "np.complex64"),
    "longfloat": (lambda: np.longdouble, "np.longdouble"),
    "longcomplex": (lambda: np.clongdouble, "np.clongdouble"),
    "clongfloat": (lambda: np.clongdouble, "np.clongdouble"),
    "unicode_": (lambda: np.str_, "np.str_"),
    "string_": (lambda: np.bytes_, "np.bytes_"),
    "int0": (lambda: np.intp, "np.intp"),
    "uint0": (lambda: np.uintp, "np.uintp"),
    "bool8": (lambda: np.bool_, "np.bool_"),
    # numpy 1.x's aliases of Python's own types (removed in 1.24)
    "int": (lambda: builtins.int, "int"),
    "float": (lambda: builtins.float, "float"),
    "complex": (lambda: builtins.complex, "complex"),
    "object": (lambda: builtins.object, "object"),
    "str": (lambda: builtins.str, "str"),
    # functions renamed or folded into others
    "product": (lambda: np.prod, "np.prod"),
    "cumproduct": (lambda: np.cumprod, "np.cumprod"),
    "sometrue": (lambda: np.any, "np.any"),
    "alltrue": (lambda: np.all, "np.all"),
    "round_": (lambda: np.round, "np.round"),
    "trapz": (lambda: np.trapezoid, "np.trapezoid"),
    "mat": (lambda: np.asmatrix, "np.asmatrix"),
    "asfarray": (lambda: _asfarray, "np.asarray(a, dtype=np.float64)"),
    "in1d": (lambda: _in1d, "np.isin(np.ravel(a), b)"),
    "msort": (lambda: _msort, "np.sort(a, axis=0)"),
}


def _rand(*args: int) -> np.ndarray:
    """numpy 1.17's numpy.testing._private.utils.rand: a float64 array of shape `args` filled
    element by element from Python's own `random.random()` (not numpy's generator: "this only
    uses the standard library")."""
    results = np.zeros(args, np.float64)
    flat = results.flat
    for i in range(len(flat)):
        flat[i] = random.random()
    return results


# private module -> name -> (its numpy-1.17 value, what to write instead). Read from numpy
# 1.17.0's numpy/testing/_private/utils.py (`def rand(*args)`, listed in its __all__); numpy
# 1.24 (Debian's, under its ROS 1) and numpy 2 no longer have it.
PRIVATE: dict[str, dict[str, tuple[Callable[[], Any], str]]] = {
    "numpy.testing._private.utils": {
        "rand": (lambda: _rand, "np.random.rand(*shape), or random.random()"),
    },
}

_used: list[str] = []
_hooked: list[tuple[Any, Any]] = []  # (private module, its own __getattr__ or None)


def is_known(name: str) -> bool:
    """Whether `name` (as `used()` reports it) is one this module resolves."""
    module, _, attribute = name.rpartition(".")
    return name in FAITHFUL or attribute in PRIVATE.get(module, {})


def _spelling(name: str) -> str:
    module, _, attribute = name.rpartition(".")
    return FAITHFUL[name][1] if name in FAITHFUL else PRIVATE[module][attribute][1]


def install() -> None:
    """Resolve FAITHFUL's names on `numpy` (only those this numpy lacks), logging each once."""
    original = getattr(np, "__getattr__", None)

    def __getattr__(name: str) -> Any:  # noqa: N807  # the module hook numpy calls
        if name in FAITHFUL and _asked_by_student_code():
            value, spelled = FAITHFUL[name][0](), FAITHFUL[name][1]
            setattr(np, name, value)  # later uses are plain attribute reads
            _used.append(name)
            print(
                f"occugrid: np.{name} is not in numpy {np.__version__}; resolved as numpy 1.x "
                f"meant it ({spelled})",
                file=sys.stderr,
            )
            return value
        if original is None:
            msg = f"module 'numpy' has no attribute {name!r}"
            raise AttributeError(msg)
        return original(name)

    np.__getattr__ = __getattr__  # type: ignore[attr-defined]
    for module_name, names in PRIVATE.items():
        _install_private(module_name, names)


def _install_private(module_name: str, names: dict[str, tuple[Callable[[], Any], str]]) -> None:
    """The same hook on a private numpy module, for the names of it numpy 1.17 had."""
    try:
        module = importlib.import_module(module_name)
    except ImportError:
        return  # this numpy has no such module: an import of it fails as numpy says
    original = vars(module).get("__getattr__")

    def __getattr__(name: str) -> Any:  # noqa: N807  # the module hook Python calls
        if name in names and name not in vars(module) and _asked_by_student_code():
            value, spelled = names[name][0](), names[name][1]
            setattr(module, name, value)
            _used.append(f"{module_name}.{name}")
            print(
                f"occugrid: {module_name}.{name} is not in numpy {np.__version__}; resolved as "
                f"numpy 1.17 defined it (write {spelled})",
                file=sys.stderr,
            )
            return value
        if original is None:
            msg = f"module {module_name!r} has no attribute {name!r}"
            raise AttributeError(msg)
        return original(name)

    _hooked.append((module, original))
    module.__getattr__ = __getattr__  # type: ignore[attr-defined]


@contextmanager
def installed() -> Iterator[None]:
    """`install()` for the duration of a block; numpy's module hook and attributes as they were
    afterwards (the names resolved in the block are removed again; `used()` keeps them)."""
    had_hook = "__getattr__" in vars(np)
    original = vars(np).get("__getattr__")
    before, hooked_before = len(_used), len(_hooked)
    install()
    try:
        yield
    finally:
        for name in _used[before:]:
            module_name, _, attribute = name.rpartition(".")
            target = importlib.import_module(module_name) if module_name else np
            vars(target).pop(attribute or name, None)
        for module, own in reversed(_hooked[hooked_before:]):
            if own is None:
                vars(module).pop("__getattr__", None)
            else:
                module.__getattr__ = own
        del _hooked[hooked_before:]
        if had_hook:
            np.__getattr__ = original  # type: ignore[attr-defined]
        else:
            del np.__getattr__


def _asked_by_student_code() -> bool:
    """Whether the look-up comes from code outside the libraries (the import system's own
    frames, which `from numpy import PINF` passes through, are skipped)."""
    frame = sys._getframe(2)  # the caller of numpy's module __getattr__
    while frame is not None and frame.f_code.co_filename.startswith("<frozen importlib"):
        frame = frame.f_back
    if frame is None:
        return False
    filename = frame.f_code.co_filename
    if filename.startswith("<"):  # code given to exec or -c: the student's
        return True
    return not str(Path(filename).resolve()).startswith(_LIBRARY_DIRS)


def used() -> list[str]:
    """The names resolved so far, in the order first used."""
    return list(_used)


def describe(names: list[str]) -> str:
    """A line for a report: which removed names a run used and how they were resolved."""
    listed = ", ".join(f"np.{n} (as {FAITHFUL[n][1]})" for n in names if n in FAITHFUL)
    private = ", ".join(
        f"{n} (write {_spelling(n)})" for n in names if n not in FAITHFUL and is_known(n)
    )
    lines = []
    if listed:
        lines.append(
            f"Your code uses names numpy 2 removed: {listed}. The kit (numpy {np.__version__}) "
            "resolved them as numpy 1.x meant them; write the numpy 2 spelling to run anywhere."
        )
    if private:
        lines.append(
            f"Your code imports from numpy 1.x's private modules: {private}. The kit (numpy "
            f"{np.__version__}) resolved them as numpy 1.17 defined them; numpy 1.24 and later "
            "(and ROS 1 on Debian, which runs 1.24) do not have them."
        )
    return " ".join(lines)


_MISSING = (
    re.compile(r"module '(?P<module>numpy[\w.]*)' has no attribute '(?P<name>\w+)'"),
    re.compile(r"`np\.(?P<name>\w+)` was removed in the NumPy 2\.0 release"),
    re.compile(r"cannot import name '(?P<name>\w+)' from '(?P<module>numpy[\w.]*)'"),
    re.compile(r"No module named '(?P<module>numpy[\w.]*)'"),
)


def explain(exc: BaseException) -> str | None:
    """For a failure on a name numpy no longer has: a line naming it and the numpy version the
    kit runs; None for any other failure."""
    if not isinstance(exc, AttributeError | ImportError):
        return None
    for pattern in _MISSING:
        found = pattern.search(str(exc))
        if found:
            parts = found.groupdict()
            name = ".".join(filter(None, [parts.get("module") or "numpy", parts.get("name")]))
            return (
                f"{name} does not exist in numpy {np.__version__}, which the kit runs (code "
                "written for numpy 1.x may use names numpy 2 removed): use its numpy 2 "
                "replacement"
            )
    return None
