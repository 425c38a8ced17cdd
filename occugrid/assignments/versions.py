"""Why a student's code failed on a name a library no longer has: the name and the version the
kit runs, for the message a student reads.

Code written for the numpy the courses ran (1.x) imports or uses names numpy 2 removed
(`from numpy.testing import Tester`); the bare ImportError or AttributeError does not say that
the library's version is the cause. What numpy 2 removed is `occugrid.numpy_compat`'s to know:
the names it resolves (`np.PINF`) never fail in the student's process, and a numpy failure is
worded by its `explain`; this module adds the same note for any other installed library. It only
reads the exception; it never imports anything of the student's.
"""

from __future__ import annotations

import importlib.metadata
import re

from occugrid import numpy_compat

# "cannot import name 'Tester' from 'numpy.testing' (...)", "module 'numpy' has no attribute 'x'"
_CANNOT_IMPORT = re.compile(r"cannot import name '(?P<name>\w+)' from '(?P<module>[\w.]+)'")
_NO_ATTRIBUTE = re.compile(r"module '(?P<module>[\w.]+)' has no attribute '(?P<name>\w+)'")


def _installed(module: str) -> str | None:
    """The installed version of the distribution `module`'s top-level package is (None when it
    is not an installed library: the student's own module, or the kit's ROS stand-ins)."""
    try:
        return importlib.metadata.version(module.split(".", maxsplit=1)[0])
    except (importlib.metadata.PackageNotFoundError, ValueError):
        return None


def library_version_note(exc: BaseException) -> str:
    """'; numpy.testing.Tester does not exist in numpy 2.4.6, ...' (numpy_compat's line) or
    '; this kit runs scipy 1.16.0, which has no ...' when `exc` says that an installed library
    lacks a name, else ''."""
    numpy_note = numpy_compat.explain(exc)
    if numpy_note:
        return f"; {numpy_note}"
    text = str(exc)
    kind = ""
    if isinstance(exc, ModuleNotFoundError) and exc.name and "." in exc.name:
        module, name = exc.name.rsplit(".", 1)
        kind = "module "
    else:
        pattern = _NO_ATTRIBUTE if isinstance(exc, AttributeError) else _CANNOT_IMPORT
        match = pattern.search(text) if isinstance(exc, ImportError | AttributeError) else None
        if match is None:
            return ""
        module, name = match["module"], match["name"]
    version = _installed(module)
    if version is None:
        return ""
    library = module.split(".", maxsplit=1)[0]
    return (
        f"; this kit runs {library} {version}, which has no {kind}{module}.{name}: if your code "
        f"was written for an older {library}, replace it with what {library} {version} offers"
    )
