"""Runs untrusted student code in a child Python process: namespaces, a dropped uid, limits.

The child sees the Python runtime, the kit's `occugrid` package (never the checkout around it, so
never `reference_solution/`), the read-only inputs the caller names, a writable `/out` and a
private `/tmp`. The parent gets back only an exit status, bounded output and the plain files left
in the writable directory: it never imports, unpickles or executes anything the child produced.

Isolation levels, best first (`SandboxResult.isolation`):
- "bubblewrap": mount, PID, network, IPC and UTS namespaces; as root the program runs as a
  dedicated unprivileged uid without capabilities; limits.
- "limits-uid": no bubblewrap; a dedicated unprivileged uid, limits, a private working directory.
- "limits": limits and a private working directory only, as the grader's own uid.
`OCCUGRID_SANDBOX` (or the `mode` argument) is "auto" (the best that works), "bubblewrap" (that or
a SandboxError) or "limits" (no bubblewrap; the uid is still dropped when possible).

Python inside: `argv` is the interpreter's arguments; the sandbox always runs the grader's own
interpreter and virtualenv (`sys.executable`, its prefixes bound read-only at their own paths).
The environment is cleared and set explicitly (`PYTHONPATH=/kit`, no user site, no bytecode
writes, one BLAS thread) rather than with `-E`/`-I`, which would ignore PYTHONPATH. PYTHONPATH
comes before site-packages, so an editable install's finder (appended to `sys.meta_path`, pointing
into the checkout) is never asked for `occugrid`.

Without bubblewrap there is no mount namespace: `/out`, `/tmp`, `/kit` and the `readonly` inside
paths are made under a private run directory and rewritten in argv (whole arguments, or the part
after `=`), in env values (each `:`-separated part) and in the working directory. When the
interpreter lives where an unprivileged uid cannot reach it (a 0700 home), a hard-linked copy of
its standard library is staged once per process.
"""

from __future__ import annotations

import atexit
import contextlib
import errno
import functools
import math
import os
import select
import shutil
import signal
import site
import stat
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import occugrid
from grader.limits import (
    BASE_UID,
    MIB,
    Limits,
    clear_marked,
    clear_uid,
    marked_survivors,
    prlimit_prefix,
    resource_usage_available,
    rlimit_setter,
    rlimits_available,
    sandbox_uid,
    survivors,
    task_count,
    uid_lease,
)
from occugrid.errors import SandboxError

__all__ = [
    "ISOLATION_LEVELS",
    "Limits",
    "Milestone",
    "SandboxResult",
    "probe_isolation",
    "run_sandboxed",
    "sandbox_uid",
    "survivors",
]

ISOLATION_LEVELS = ("bubblewrap", "limits-uid", "limits")
MODES = ("auto", "bubblewrap", "limits")
PROBE_UID = BASE_UID - 1  # used only by the probes, never by a run
OUT_INSIDE = "/out"
TMP_INSIDE = "/tmp"
KIT_INSIDE = "/kit"
SYSTEM_DIRS = ("/usr", "/bin", "/sbin", "/lib", "/lib32", "/lib64", "/libx32")
RESERVED_INSIDE = (*SYSTEM_DIRS, "/proc", "/dev", OUT_INSIDE, KIT_INSIDE)
WATCH_PERIOD = 0.5
DRAIN_GRACE = 2.0
READ_CHUNK = 64 * 1024


@dataclass(frozen=True)
class Milestone:
    """A point a program must reach in time: it then makes the regular file `name` in /out.

    `seconds` counts from the previous milestone (the first: from the start); `what` says in
    words what had to end by then ("its start-up"). The parent only looks whether the file is
    there: what is in it is the caller's to validate, as anything else the program wrote."""

    name: str
    seconds: float
    what: str


@dataclass
class SandboxResult:
    """What a sandboxed run left: exit status, what stopped it, bounded output, its isolation.

    `stdout`/`stderr` hold the first `limits.output_bytes` of each stream, `*_tail` the last
    `limits.tail_bytes` (the same bytes when nothing was dropped), `*_total` every byte written.
    Under bubblewrap an exit status above 128 is bwrap's report of a death by that signal.
    `memory_exceeded` and (for Python, which ignores SIGXFSZ) `file_size_exceeded` are read from
    the last line of the program's own stderr (a MemoryError, an EFBIG error): hints, not proof.
    `killed_survivors` counts processes left behind that the parent had to kill (under
    bubblewrap the PID namespace ends them first, so it stays 0 there).
    `milestones` holds, for each milestone file the program made in time, the seconds after its
    start when the parent saw it; `stalled` names the first one it did not make in time (the
    program was killed then), else None.
    """

    returncode: int | None
    signal: str | None
    timed_out: bool
    cpu_exceeded: bool
    memory_exceeded: bool
    file_size_exceeded: bool
    disk_exceeded: bool
    stdout: bytes
    stderr: bytes
    stdout_tail: bytes
    stderr_tail: bytes
    stdout_total: int
    stderr_total: int
    wall_seconds: float
    cpu_seconds: float
    max_rss_bytes: int
    killed_survivors: int
    isolation: str
    isolation_note: str
    uid: int
    limits: Limits
    removed_from_out: list[str] = field(default_factory=list)
    milestones: dict[str, float] = field(default_factory=dict)
    stalled: Milestone | None = None

    @property
    def stdout_truncated(self) -> bool:
        return self.stdout_total > len(self.stdout)

    @property
    def stderr_truncated(self) -> bool:
        return self.stderr_total > len(self.stderr)

    @property
    def ok(self) -> bool:
        """The program exited with status 0 on its own, within every limit."""
        return self.returncode == 0 and not (self.timed_out or self.disk_exceeded or self.stalled)

    def describe(self) -> str:
        """How the program ended, in one sentence a student understands."""
        lim = self.limits
        if self.timed_out:
            return f"stopped: it ran longer than the {lim.wall_seconds:g} s wall-clock limit"
        if self.stalled is not None:
            return f"stopped: {self.stalled.what} did not end within {self.stalled.seconds:g} s"
        if self.disk_exceeded:
            return "stopped: it wrote more files or bytes than its output folder allows"
        if self.cpu_exceeded:
            return f"stopped: it used more than the {lim.cpu_seconds:g} s CPU-time limit"
        if self.memory_exceeded:
            return f"it ran out of memory (limit {lim.memory_bytes // MIB} MiB of address space)"
        if self.file_size_exceeded:
            return f"stopped: it wrote a file larger than {lim.file_size_bytes // MIB} MiB"
        if self.signal is not None:
            return f"it was killed by {self.signal}"
        if self.returncode == 0:
            return "it exited normally (status 0)"
        return f"it exited with status {self.returncode}"


def _is_root() -> bool:
    return os.geteuid() == 0


def _requested_mode(mode: str | None) -> str:
    chosen = mode or os.environ.get("OCCUGRID_SANDBOX") or "auto"
    if chosen not in MODES:
        raise SandboxError(f"OCCUGRID_SANDBOX={chosen!r} is not one of {', '.join(MODES)}")
    return chosen


def _under(path: str, roots: Sequence[str]) -> bool:
    return any(path == r or path.startswith(r.rstrip("/") + "/") for r in roots)


def _reachable_by_others(path: Path) -> bool:
    """Whether an unrelated uid can reach and read `path` (every directory on the way o+x)."""
    path = path.resolve()
    for directory in reversed(path.parents):
        try:
            if not directory.stat().st_mode & stat.S_IXOTH:
                return False
        except OSError:
            return False
    try:
        mode = path.stat().st_mode
    except OSError:
        return False
    wanted = stat.S_IROTH | (stat.S_IXOTH if stat.S_ISDIR(mode) else 0)
    return mode & wanted == wanted


def _kit_package() -> Path:
    return Path(occugrid.__file__).resolve().parent


def _runtime_dirs() -> list[str]:
    """The directories the interpreter needs (outermost only), outside the system directories."""
    candidates = {
        sys.prefix,
        sys.exec_prefix,
        sys.base_prefix,
        sys.base_exec_prefix,
        os.path.dirname(os.path.realpath(sys.executable)),
    }
    kept: list[str] = []
    for path in sorted((os.path.realpath(c) for c in candidates), key=len):
        if not _under(path, [*SYSTEM_DIRS, *kept]):
            kept.append(path)
    # a prefix reached through a symlink is bound at that path as well
    for path in (sys.prefix, os.path.dirname(sys.executable)):
        if not _under(path, [*SYSTEM_DIRS, *kept]):
            kept.append(path)
    return kept


def _unused_site_dirs() -> list[str]:
    """The base interpreter's site-packages a virtualenv does not use: hidden from the child."""
    bases = {sys.base_prefix, sys.base_exec_prefix} - {sys.prefix, sys.exec_prefix}
    return sorted(
        path
        for path in site.getsitepackages(list(bases))
        if os.path.isdir(path) and path not in sys.path
    )


def _setpriv_args(uid: int) -> list[str]:
    found = shutil.which("setpriv")
    return [
        # its real path: under bubblewrap a link outside the system directories is not there
        os.path.realpath(found) if found else "setpriv",
        f"--reuid={uid}",
        f"--regid={uid}",
        "--clear-groups",
        "--inh-caps=-all",
        "--bounding-set=-all",
        "--no-new-privs",
        "--pdeathsig=SIGKILL",
    ]


def _bwrap_system_args(tmp_bytes: int) -> list[str]:
    args = [
        "--unshare-net",
        "--unshare-pid",
        "--unshare-ipc",
        "--unshare-uts",
        "--hostname",
        "sandbox",
        "--die-with-parent",
        "--new-session",
        "--clearenv",
    ]
    for name in SYSTEM_DIRS:
        path = Path(name)
        if path.is_symlink():
            args += ["--symlink", os.readlink(path), name]
        elif path.is_dir():
            args += ["--ro-bind", name, name]
    args += ["--proc", "/proc", "--dev", "/dev"]
    args += ["--perms", "1777", "--size", str(tmp_bytes), "--tmpfs", TMP_INSIDE]
    return args


@functools.lru_cache(maxsize=1)
def _bwrap_status() -> tuple[str | None, str]:
    """(path of a bwrap that starts here, or None; why not), probed once per process."""
    bwrap = shutil.which("bwrap")
    if bwrap is None:
        return None, "bubblewrap is not installed"
    if _is_root() and shutil.which("setpriv") is None:
        return None, "setpriv is missing, so the uid could not be dropped inside bubblewrap"
    inner = [*_setpriv_args(PROBE_UID), "/bin/true"] if _is_root() else ["/bin/true"]
    try:
        done = subprocess.run(
            [bwrap, *_bwrap_system_args(MIB), "--", *inner],
            capture_output=True,
            timeout=30,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"bubblewrap cannot start here ({exc})"
    if done.returncode != 0:
        lines = done.stderr.decode(errors="replace").strip().splitlines()
        return None, f"bubblewrap cannot start here ({lines[-1] if lines else done.returncode})"
    return bwrap, ""


# ----------------------------------------------------------------------------- fallback runtime


@dataclass(frozen=True)
class _FallbackRuntime:
    """How the fallback starts Python: interpreter, extra env, kit dir, and whether a dropped uid
    can use them (and if not, why)."""

    python: str
    env: dict[str, str]
    kit: Path
    uid_ok: bool
    why_not: str


def _link_tree(src: Path, dst: Path, skip: set[Path]) -> None:
    """Mirror `src` at `dst` with hard links (copies across file systems), directories 0755."""
    dst.mkdir(mode=0o755, parents=True, exist_ok=True)
    os.chmod(dst, 0o755)
    with os.scandir(src) as entries:
        for entry in entries:
            source = Path(entry.path)
            target = dst / entry.name
            if source in skip:
                continue
            if entry.is_symlink():
                os.symlink(os.readlink(source), target)
            elif entry.is_dir():
                _link_tree(source, target, skip)
            elif entry.is_file():
                try:
                    os.link(source, target)
                except OSError:
                    shutil.copy2(source, target)
                    os.chmod(target, target.stat().st_mode | 0o444)


def _expose(src: Path, dst: Path, for_others: bool) -> None:
    """Make `src` readable at `dst`: a symlink, or a copy when another uid could not reach it."""
    dst.parent.mkdir(mode=0o755, parents=True, exist_ok=True)
    if not for_others or _reachable_by_others(src):
        os.symlink(src, dst)
    elif src.is_dir():
        shutil.copytree(src, dst, symlinks=True)
        for directory, _, files in os.walk(dst):
            os.chmod(directory, 0o755)
            for name in files:
                path = Path(directory, name)
                if not path.is_symlink():
                    os.chmod(path, path.stat().st_mode & 0o777 | 0o444)
    else:
        shutil.copyfile(src, dst)
        os.chmod(dst, 0o644)


def _readable_interpreter(root: Path) -> tuple[str, dict[str, str]]:
    """An interpreter an unprivileged uid can run: the real one, or one staged under `root`."""
    needed = [Path(p) for p in _runtime_dirs()] + [Path(sys.executable)]
    if all(_reachable_by_others(p) for p in needed):
        return sys.executable, {}
    base = Path(sys.base_prefix).resolve()
    staged = root / "base"
    in_venv = sys.prefix != sys.base_prefix
    version = f"python{sys.version_info[0]}.{sys.version_info[1]}"
    skip = {base / "lib" / version / "site-packages"} if in_venv else set()
    _link_tree(base, staged, skip)
    staged_exe = staged / Path(os.path.realpath(sys.executable)).relative_to(base)
    # the interpreter's RUNPATH may name the unreachable prefix; the staged lib comes first
    env = {"LD_LIBRARY_PATH": str(staged / "lib")}
    if not in_venv:
        return str(staged_exe), env
    venv = root / "venv"
    (venv / "bin").mkdir(mode=0o755, parents=True)
    (venv / "pyvenv.cfg").write_text(
        f"home = {staged_exe.parent}\ninclude-system-site-packages = false\n"
    )
    os.symlink(staged_exe, venv / "bin" / "python")
    packages = Path(sys.prefix) / "lib" / version / "site-packages"
    _expose(packages, venv / "lib" / version / "site-packages", for_others=True)
    return str(venv / "bin" / "python"), env


def _tmp_parent() -> Path:
    for candidate in (tempfile.gettempdir(), "/tmp", "/var/tmp"):
        if _reachable_by_others(Path(candidate)):
            return Path(candidate)
    return Path(tempfile.gettempdir())


@functools.lru_cache(maxsize=1)
def _fallback_runtime() -> _FallbackRuntime:
    """Prepared once per process (removed at exit); probed by starting Python as PROBE_UID."""
    root = Path(tempfile.mkdtemp(prefix="occugrid-runtime-", dir=_tmp_parent()))
    os.chmod(root, 0o755)
    atexit.register(shutil.rmtree, root, True)
    kit = root / "kit"
    kit.mkdir(mode=0o755)
    if not _is_root() or shutil.which("setpriv") is None:
        os.symlink(_kit_package(), kit / "occugrid")
        why = "not running as root" if not _is_root() else "setpriv is missing"
        return _FallbackRuntime(sys.executable, {}, kit, False, why)
    _expose(_kit_package(), kit / "occugrid", for_others=True)
    python, env = _readable_interpreter(root)
    probe = [
        *_setpriv_args(PROBE_UID),
        python,
        "-c",
        "import numpy, occugrid; print(occugrid.__file__)",
    ]
    probe_env = {**_inside_env(), **env, "PYTHONPATH": str(kit), "HOME": "/"}
    done = subprocess.run(
        probe, capture_output=True, env=probe_env, cwd="/", timeout=120, check=False
    )
    if done.returncode == 0 and done.stdout.decode().strip() == str(kit / "occugrid/__init__.py"):
        return _FallbackRuntime(python, env, kit, True, "")
    lines = done.stderr.decode(errors="replace").strip().splitlines()
    why = f"an unprivileged uid cannot start Python ({lines[-1] if lines else done.returncode})"
    return _FallbackRuntime(sys.executable, {}, kit, False, why)


# ------------------------------------------------------------------------------------ choosing


def _choose(mode: str | None) -> tuple[str, str]:
    """(isolation level, why nothing better) for a run."""
    if _requested_mode(mode) == "limits":
        why = "bubblewrap not used: OCCUGRID_SANDBOX=limits"
    else:
        bwrap, why = _bwrap_status()
        if bwrap is not None:
            return "bubblewrap", ""
        if _requested_mode(mode) == "bubblewrap":
            raise SandboxError(f"OCCUGRID_SANDBOX=bubblewrap, but {why}")
    runtime = _fallback_runtime()
    if runtime.uid_ok:
        return "limits-uid", why
    return "limits", f"{why}; no unprivileged uid: {runtime.why_not}"


def probe_isolation(mode: str | None = None) -> str:
    """The isolation level `run_sandboxed` would use now (one of ISOLATION_LEVELS)."""
    return _choose(mode)[0]


def _note(isolation: str, why: str, uid: int, limits: Limits) -> str:
    lim = limits.describe()
    if not rlimits_available():
        lim = (
            f"wall clock {limits.wall_seconds:g} s (start-up {limits.startup_seconds:g} s, first "
            f"callback {limits.first_callback_seconds:g} s) only; not in force: the CPU, "
            "address-space, process, file-size and open-file limits (neither prlimit nor "
            "Python's resource module is available here)"
        )
    if isolation == "bubblewrap":
        who = (
            f"as unprivileged uid {uid} without capabilities"
            if _is_root()
            else "as the grader's own user in a user namespace (the process limit counts that "
            "user's other processes too)"
        )
        return (
            "Isolation: bubblewrap (own mount, PID, network, IPC and UTS namespaces; only the "
            "Python runtime, the kit, the read-only inputs, /out and a private /tmp were "
            f"visible; no network), {who}; limits: {lim}."
        )
    missing = (
        "filesystem isolation (files every user may read, such as /etc/passwd or a "
        "world-readable checkout with its reference solution, were readable, and world-writable "
        "places such as the system /tmp writable), network isolation and a PID namespace"
    )
    if isolation == "limits-uid":
        return (
            f"Isolation: limits-uid ({why}): ran as unprivileged uid {uid} in a private working "
            f"directory with limits: {lim}. Not in force: {missing}."
        )
    me = os.getuid()
    root = (
        " The process limit is not enforced for root; capabilities were dropped, but the "
        "program could still read and write every file root owns."
        if me == 0
        else ""
    )
    return (
        f"Isolation: limits only ({why}): ran as the grader's own uid {me} in a private working "
        f"directory with limits: {lim}. Not in force: {missing}, a separate uid (the program "
        "could read and write whatever the grader can), and a process that detaches and clears "
        f"its environment could outlive the run.{root}"
    )


# --------------------------------------------------------------------------------- environment


def _inside_env() -> dict[str, str]:
    return {
        "PATH": "/usr/local/bin:/usr/bin:/bin",
        "HOME": TMP_INSIDE,
        "TMPDIR": TMP_INSIDE,
        "LANG": "C.UTF-8",
        "PYTHONPATH": KIT_INSIDE,
        "PYTHONNOUSERSITE": "1",
        "PYTHONDONTWRITEBYTECODE": "1",
        # OpenBLAS reserves address space per thread: one thread lets numpy import under RLIMIT_AS
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "NUMEXPR_NUM_THREADS": "1",
    }


def _check_inside(inside: str) -> str:
    if not inside.startswith("/") or os.path.normpath(inside) != inside or inside == "/":
        raise SandboxError(f"sandbox path {inside!r} must be absolute and normalised, not '/'")
    reserved = [*RESERVED_INSIDE, TMP_INSIDE, *_runtime_dirs()]
    if inside == TMP_INSIDE or _under(inside, [r for r in reserved if r != TMP_INSIDE]):
        raise SandboxError(f"sandbox path {inside} is taken by the sandbox's own mounts")
    if any(_under(r, [inside]) for r in reserved):
        raise SandboxError(f"sandbox path {inside} would hide the sandbox's own mounts")
    return inside


# ---------------------------------------------------------------------------------- run plans


@dataclass
class _Plan:
    """One run, ready to start: the command and where its processes and output are found."""

    cmd: list[str]
    env: dict[str, str]
    cwd: str
    uid: int | None  # the dedicated uid whose processes are the sandbox's
    marker: str | None  # otherwise the environment entry its processes carry
    out_dir: Path  # the host directory the program sees as /out
    watch: list[tuple[Path, int, int]]  # (directory, max bytes, max entries) while it runs
    run_root: Path | None = None


def _bwrap_plan(
    *,
    bwrap: str,
    argv: list[str],
    readonly: dict[Path, str],
    writable_dir: Path,
    limits: Limits,
    env: dict[str, str],
    cwd_inside: str,
    uid: int,
) -> _Plan:
    args = [bwrap, *_bwrap_system_args(limits.tmp_bytes)]
    binds = list(SYSTEM_DIRS)  # inside these bwrap cannot make directories
    made = {"/proc", "/dev", TMP_INSIDE}

    def bind(option: str, src: str, dest: str) -> None:
        # bwrap would make missing parents 0700, which the dropped uid could not traverse
        for parent in reversed(Path(dest).parents):
            p = str(parent)
            if p != "/" and p not in made and not _under(p, binds):
                args.extend(["--perms", "0755", "--dir", p])
                made.add(p)
        args.extend([option, src, dest])
        binds.append(dest)

    for path in _runtime_dirs():
        bind("--ro-bind", os.path.realpath(path), path)
    for path in _unused_site_dirs():
        args.extend(["--tmpfs", path])
    bind("--ro-bind", str(_kit_package()), f"{KIT_INSIDE}/occugrid")
    bind("--bind", str(writable_dir), OUT_INSIDE)
    for host, inside in readonly.items():
        bind("--ro-bind", str(host), inside)
    for key, value in {**_inside_env(), **env}.items():
        args.extend(["--setenv", key, value])
    args.extend(["--chdir", cwd_inside, "--"])
    if _is_root():
        os.chown(writable_dir, uid, uid)
        os.chmod(writable_dir, 0o700)
        args.extend(_setpriv_args(uid))
    return _Plan(
        cmd=[*args, sys.executable, *argv],
        env={},
        cwd="/",
        uid=uid if _is_root() else None,
        marker=None,
        out_dir=writable_dir,
        watch=[(writable_dir, limits.out_bytes, limits.out_files)],
    )


def _translator(mapping: dict[str, str]) -> Callable[[str], str]:
    order = sorted(mapping, key=len, reverse=True)

    def translate(value: str) -> str:
        for inside in order:
            if value == inside or value.startswith(inside + "/"):
                return mapping[inside] + value[len(inside) :]
        head, eq, tail = value.partition("=")
        if eq and tail.startswith("/"):
            return head + eq + translate(tail)
        return value

    return translate


def _fallback_plan(
    *,
    isolation: str,
    argv: list[str],
    readonly: dict[Path, str],
    limits: Limits,
    env: dict[str, str],
    cwd_inside: str,
    uid: int,
) -> _Plan:
    runtime = _fallback_runtime()
    drop = isolation == "limits-uid"
    run_root = Path(tempfile.mkdtemp(prefix="occugrid-run-", dir=_tmp_parent()))
    os.chmod(run_root, 0o755)
    out_dir = run_root / "out"
    tmp_dir = run_root / "tmp"
    for private in (out_dir, tmp_dir):
        private.mkdir(mode=0o700)
        if drop:
            os.chown(private, uid, uid)
    mapping = {KIT_INSIDE: str(runtime.kit), OUT_INSIDE: str(out_dir), TMP_INSIDE: str(tmp_dir)}
    for host, inside in readonly.items():
        _expose(host, run_root / inside.lstrip("/"), for_others=drop)
        mapping[inside] = str(run_root / inside.lstrip("/"))
    translate = _translator(mapping)
    child_env = {
        key: ":".join(translate(part) for part in value.split(":"))
        for key, value in {**_inside_env(), **env}.items()
    }
    cmd = [runtime.python if drop else sys.executable, *(translate(a) for a in argv)]
    marker = None
    if drop:
        child_env.update(runtime.env)
        cmd = [*_setpriv_args(uid), *cmd]
    else:
        marker = f"OCCUGRID_SANDBOX_RUN={uuid.uuid4().hex}"
        child_env[marker.partition("=")[0]] = marker.partition("=")[2]
        if _is_root() and shutil.which("setpriv"):
            cmd = [shutil.which("setpriv") or "", "--inh-caps=-all", "--bounding-set=-all", *cmd]
    return _Plan(
        cmd=cmd,
        env=child_env,
        cwd=translate(cwd_inside),
        uid=uid if drop else None,
        marker=marker,
        out_dir=out_dir,
        watch=[(out_dir, limits.out_bytes, limits.out_files), (tmp_dir, limits.tmp_bytes, 10**6)],
        run_root=run_root,
    )


# ----------------------------------------------------------------------------------- running


class _Capture:
    """Keeps the head and the tail of a stream and counts the rest."""

    def __init__(self, head: int, tail: int) -> None:
        self.head = bytearray()
        self.tail = bytearray()
        self.head_max = head
        self.tail_max = tail
        self.total = 0

    def add(self, chunk: bytes) -> None:
        self.total += len(chunk)
        room = self.head_max - len(self.head)
        if room > 0:
            self.head += chunk[:room]
        if self.tail_max:
            self.tail += chunk[-self.tail_max :]
            del self.tail[: max(0, len(self.tail) - self.tail_max)]


def _over_quota(directory: Path, max_bytes: int, max_entries: int) -> bool:
    used = 0
    entries = 0
    stack = [str(directory)]
    while stack:
        try:
            with os.scandir(stack.pop()) as it:
                for entry in it:
                    entries += 1
                    if entries > max_entries:
                        return True
                    try:
                        info = entry.stat(follow_symlinks=False)
                    except OSError:
                        continue
                    if stat.S_ISDIR(info.st_mode):
                        stack.append(entry.path)
                    else:
                        used += info.st_size
                        if used > max_bytes:
                            return True
        except OSError:
            continue
    return False


def _kill_group(pgid: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, signal.SIGKILL)


def _clear(plan: _Plan) -> int:
    try:
        if plan.uid is not None:
            return clear_uid(plan.uid)
        if plan.marker is not None:
            return clear_marked(plan.marker)
    except TimeoutError as exc:
        raise SandboxError(str(exc)) from exc
    return 0


def _left_behind(plan: _Plan, bwrapped: bool) -> int:
    """How many processes of the sandbox outlived its main process.

    Under bubblewrap the PID namespace is ending them already; those it ends within a second
    are not counted."""
    if plan.uid is None:
        return len(marked_survivors(plan.marker)) if plan.marker is not None else 0
    left = survivors(plan.uid)
    deadline = time.monotonic() + (1.0 if bwrapped else 0.0)
    while left and time.monotonic() < deadline:
        time.sleep(0.005)
        left = survivors(plan.uid)
    return len(left)


def _drain(fds: dict[int, _Capture], timeout: float, pidfd: int | None) -> None:
    """Reads whatever is ready within `timeout` (returning early when `pidfd` is readable)."""
    watched = list(fds) + ([pidfd] if pidfd is not None else [])
    if not watched:
        time.sleep(timeout)
        return
    ready, _, _ = select.select(watched, [], [], max(0.0, timeout))
    for fd in ready:
        if fd == pidfd:
            continue
        try:
            chunk = os.read(fd, READ_CHUNK)
        except BlockingIOError:
            continue
        if chunk:
            fds[fd].add(chunk)
        else:
            os.close(fd)
            del fds[fd]


def _exited(pid: int) -> bool:
    # WNOWAIT keeps the zombie, so its pid and process group cannot be reused while we kill
    return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def _made(path: Path) -> bool:
    """Whether the program made `path` as a regular file (a link it made is not followed)."""
    try:
        return stat.S_ISREG(path.lstat().st_mode)
    except OSError:
        return False


def _supervise(
    plan: _Plan,
    limits: Limits,
    processes: int,
    bwrapped: bool,
    milestones: Sequence[Milestone],
) -> dict[str, Any]:
    # prlimit applies the limits before exec; preexec_fn, unsafe in a threaded grader, only
    # where prlimit is missing
    prefix = prlimit_prefix(limits, processes)
    start = time.monotonic()
    deadline = start + limits.wall_seconds
    proc = subprocess.Popen(
        [*(prefix or []), *plan.cmd],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=plan.env,
        cwd=plan.cwd,
        preexec_fn=None if prefix else rlimit_setter(limits, processes),  # noqa: PLW1509
        start_new_session=True,
        close_fds=True,
    )
    assert proc.stdout is not None and proc.stderr is not None
    out = _Capture(limits.output_bytes, limits.tail_bytes)
    err = _Capture(limits.output_bytes, limits.tail_bytes)
    fds = {os.dup(proc.stdout.fileno()): out, os.dup(proc.stderr.fileno()): err}
    proc.stdout.close()
    proc.stderr.close()
    for fd in fds:
        os.set_blocking(fd, False)
    try:
        pidfd: int | None = os.pidfd_open(proc.pid)
    except (AttributeError, OSError):
        pidfd = None
    timed_out = disk_exceeded = False
    next_watch = start + WATCH_PERIOD
    pending = list(milestones)
    reached: dict[str, float] = {}
    stalled: Milestone | None = None
    due = start + pending[0].seconds if pending else math.inf
    try:
        while not _exited(proc.pid):
            now = time.monotonic()
            if now >= next_watch or now >= due:
                next_watch = now + WATCH_PERIOD
                disk_exceeded = any(_over_quota(*w) for w in plan.watch)
                while pending and _made(plan.out_dir / pending[0].name):
                    reached[pending.pop(0).name] = round(now - start, 3)
                    due = now + pending[0].seconds if pending else math.inf
                stalled = pending[0] if pending and now >= due else None
            timed_out = now >= deadline
            if timed_out or disk_exceeded or stalled:
                _kill_group(proc.pid)
                _clear(plan)
                os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOWAIT)
                break
            wait = min(deadline, next_watch, due) - now
            _drain(fds, wait if pidfd is not None else min(wait, 0.02), pidfd)
        wall = time.monotonic() - start
        stopped = timed_out or disk_exceeded or stalled is not None
        left_behind = 0 if stopped else _left_behind(plan, bwrapped)
        # what the program left behind ends now, so that its pipes reach their end
        _kill_group(proc.pid)
        _clear(plan)
        grace = time.monotonic() + DRAIN_GRACE
        while fds and time.monotonic() < grace:
            _drain(fds, grace - time.monotonic(), None)
    finally:
        for fd in fds:
            os.close(fd)
        if pidfd is not None:
            os.close(pidfd)
        _kill_group(proc.pid)
        if resource_usage_available():
            _, wstatus, usage = os.wait4(proc.pid, 0)
            cpu, max_rss = usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024
        else:  # os.wait4 reports its usage through the resource module
            _, wstatus = os.waitpid(proc.pid, 0)
            cpu, max_rss = 0.0, 0
        proc.returncode = os.waitstatus_to_exitcode(wstatus)
    returncode: int | None = None
    sig: int | None = None
    if os.WIFSIGNALED(wstatus):
        sig = os.WTERMSIG(wstatus)
    elif bwrapped and 128 < os.WEXITSTATUS(wstatus) < 128 + 65:
        sig = os.WEXITSTATUS(wstatus) - 128
    else:
        returncode = os.WEXITSTATUS(wstatus)
    last_line = bytes(err.tail).rstrip().rsplit(b"\n", 1)[-1]
    return {
        "returncode": returncode,
        "signal": _signal_name(sig) if sig is not None else None,
        "timed_out": timed_out,
        "cpu_exceeded": sig == signal.SIGXCPU
        or (sig == signal.SIGKILL and not stopped and cpu >= limits.cpu_seconds),
        "memory_exceeded": returncode not in (None, 0) and last_line.startswith(b"MemoryError"),
        # Python ignores SIGXFSZ, so its write fails with EFBIG instead
        "file_size_exceeded": sig == signal.SIGXFSZ
        or (returncode not in (None, 0) and f"[Errno {errno.EFBIG}]".encode() in last_line),
        "disk_exceeded": disk_exceeded,
        "stdout": bytes(out.head),
        "stderr": bytes(err.head),
        "stdout_tail": bytes(out.tail),
        "stderr_tail": bytes(err.tail),
        "stdout_total": out.total,
        "stderr_total": err.total,
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "max_rss_bytes": max_rss,
        "killed_survivors": left_behind,
        "milestones": reached,
        "stalled": stalled,
    }


# ------------------------------------------------------------------------- the writable dir


def _settle_out(source: Path, target: Path, top: Path, moved: bool, removed: list[str]) -> None:
    """Leave in `target` only regular files and directories owned by the grader.

    Symlinks, FIFOs, sockets and devices the program made are dropped (and listed in `removed`):
    reading them could follow a link out of the sandbox or block the grader."""
    uid, gid = os.getuid(), os.getgid()
    os.chmod(source, 0o700)
    with os.scandir(source) as it:
        entries = sorted(it, key=lambda e: e.name)
    for entry in entries:
        path = Path(entry.path)
        info = entry.stat(follow_symlinks=False)
        dest = target / entry.name
        if stat.S_ISDIR(info.st_mode):
            if moved:
                dest.mkdir(exist_ok=True)
            _settle_out(path, dest, top, moved, removed)
            os.chown(dest, uid, gid)
            os.chmod(dest, 0o755)
        elif stat.S_ISREG(info.st_mode):
            if moved:
                shutil.copyfile(path, dest, follow_symlinks=False)
            os.chown(dest, uid, gid)
            os.chmod(dest, 0o644)
        else:
            removed.append(os.path.relpath(path, top))
            if not moved:
                path.unlink()


def _collect_out(plan: _Plan, writable_dir: Path) -> list[str]:
    removed: list[str] = []
    moved = plan.out_dir != writable_dir
    _settle_out(plan.out_dir, writable_dir, plan.out_dir, moved, removed)
    os.chown(writable_dir, os.getuid(), os.getgid())
    os.chmod(writable_dir, 0o755)
    return removed


# ------------------------------------------------------------------------------- public entry


def _execute(
    plan: _Plan,
    limits: Limits,
    writable_dir: Path,
    bwrapped: bool,
    milestones: Sequence[Milestone],
) -> tuple[dict[str, Any], list[str]]:
    # RLIMIT_NPROC counts every task of the uid: a leased uid has none, the grader's own has some
    processes = limits.processes
    if plan.uid is None:
        processes += task_count(os.getuid())
    try:
        outcome = _supervise(plan, limits, processes, bwrapped, milestones)
        removed = _collect_out(plan, writable_dir)
    finally:
        if plan.run_root is not None:
            shutil.rmtree(plan.run_root, ignore_errors=True)
    if plan.uid is not None and survivors(plan.uid):
        raise SandboxError(f"processes of sandbox uid {plan.uid} are still alive after the run")
    return outcome, removed


def run_sandboxed(
    argv: Sequence[str | os.PathLike[str]],
    *,
    readonly: Mapping[Path, str] | None = None,
    writable_dir: Path,
    limits: Limits | None = None,
    env: Mapping[str, str] | None = None,
    cwd_inside: str = TMP_INSIDE,
    slot: int = 0,
    mode: str | None = None,
    milestones: Sequence[Milestone] = (),
) -> SandboxResult:
    """Run the grader's Python with the arguments `argv` (paths as seen inside) and wait for it.

    `readonly` maps host paths to absolute paths inside (read-only); `writable_dir` (an existing
    host directory) appears as /out, the only writable place besides a private /tmp. `env` is
    added to the sandbox's own environment (the grader's is never passed on). `slot` picks a
    dedicated uid, `sandbox_uid(slot)` or the next one free (`SandboxResult.uid`). The program
    is killed when it misses one of `milestones`, in order (`SandboxResult.stalled`). When this
    returns, nothing of the sandbox runs any more and `writable_dir` holds only regular files
    and directories owned by the caller.
    """
    limits = limits or Limits()
    args = [os.fspath(a) for a in argv]
    writable_dir = Path(writable_dir).resolve()
    if not writable_dir.is_dir():
        raise SandboxError(f"the writable directory {writable_dir} does not exist")
    checked: dict[Path, str] = {}
    for host, inside in (readonly or {}).items():
        source = Path(host).resolve()
        if not source.exists():
            raise SandboxError(f"the read-only input {host} does not exist")
        checked[source] = _check_inside(inside)
    insides = list(checked.values())
    for inside in insides:
        if len(set(insides)) < len(insides) or _under(inside, [i for i in insides if i != inside]):
            raise SandboxError(f"sandbox path {inside} is given twice or inside another one")
    if not cwd_inside.startswith("/"):
        raise SandboxError(f"the working directory {cwd_inside!r} must be an absolute path")
    sandbox_uid(slot)
    isolation, why = _choose(mode)
    dedicated = _is_root() and isolation != "limits"
    extra_env = dict(env or {})
    with uid_lease(slot) if dedicated else contextlib.nullcontext(os.getuid()) as uid:
        if isolation == "bubblewrap":
            plan = _bwrap_plan(
                bwrap=_bwrap_status()[0] or "bwrap",
                argv=args,
                readonly=checked,
                writable_dir=writable_dir,
                limits=limits,
                env=extra_env,
                cwd_inside=cwd_inside,
                uid=uid,
            )
        else:
            plan = _fallback_plan(
                isolation=isolation,
                argv=args,
                readonly=checked,
                limits=limits,
                env=extra_env,
                cwd_inside=cwd_inside,
                uid=uid,
            )
        outcome, removed = _execute(
            plan, limits, writable_dir, isolation == "bubblewrap", milestones
        )
    return SandboxResult(
        **outcome,
        isolation=isolation,
        isolation_note=_note(isolation, why, uid, limits),
        uid=uid,
        limits=limits,
        removed_from_out=removed,
    )
