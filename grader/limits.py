"""What bounds a sandboxed child: its resource limits, and that none of its processes outlives it.

It leases each run a dedicated unprivileged uid, and never signals a process that is not the
sandbox's own: it finds them by that uid, or by a marker in their environment when the child
shares the grader's uid. The per-process limits are set with `prlimit`, or else with Python's
`resource` module; where neither exists (Windows) only the wall-clock limits hold
(`rlimits_available`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import shutil
import signal
import stat
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from occugrid.errors import SandboxError

try:
    import resource
except ImportError:  # Windows
    resource = None  # type: ignore[assignment]

BASE_UID = 61000
SLOTS = 4000
KIB = 1024
MIB = 1024 * KIB
GIB = 1024 * MIB


@dataclass(frozen=True)
class Limits:
    """Limits of one sandboxed run; the defaults suit a per-cell Python DD2410 stage replay.

    `cpu_seconds`, `memory_bytes` (address space), `file_size_bytes` and `open_files` are per
    process; `processes` counts every process of the sandbox's uid. `output_bytes` is what is kept
    of each of stdout and stderr (the rest is counted), `tail_bytes` the end of each kept as well.
    `tmp_bytes` bounds the private /tmp and `out_bytes`/`out_files` the writable directory: the run
    is killed when they are exceeded.

    `startup_seconds` bounds a run's start-up (the interpreter, the kit, reading the bag, importing
    the submission and building its object), `first_callback_seconds` its first callback after
    that (both wall clock). `time_margin` is how many times the reference's callback time on a
    bag a submission gets there (`bag_limits`); `cpu_seconds` and `wall_seconds` cap that.
    """

    cpu_seconds: float = 300
    wall_seconds: float = 420
    startup_seconds: float = 20
    first_callback_seconds: float = 20
    time_margin: float = 600
    memory_bytes: int = 2 * GIB
    processes: int = 64
    file_size_bytes: int = 256 * MIB
    open_files: int = 256
    output_bytes: int = 256 * KIB
    tail_bytes: int = 8 * KIB
    tmp_bytes: int = 512 * MIB
    out_bytes: int = 1 * GIB
    out_files: int = 10_000

    def describe(self) -> str:
        return (
            f"CPU {self.cpu_seconds:g} s, wall clock {self.wall_seconds:g} s (start-up "
            f"{self.startup_seconds:g} s, first callback {self.first_callback_seconds:g} s), "
            f"address space {self.memory_bytes // MIB} MiB, {self.processes} processes, "
            f"files up to {self.file_size_bytes // MIB} MiB, {self.open_files} open files"
        )


# A run may get this small a share of a core on a busy machine (measured: a quarter, with both
# cores loaded and nice): its wall clock allowance is this many times its CPU allowance.
WALL_PER_CPU = 4


def replay_seconds(limits: Limits, reference_seconds: float) -> float:
    """The CPU seconds a run gets after its start-up, for a bag on which the reference's callbacks
    took `reference_seconds`: the first callback's allowance plus `time_margin` times that."""
    return limits.first_callback_seconds + limits.time_margin * max(0.0, reference_seconds)


def bag_limits(limits: Limits, reference_seconds: float) -> Limits:
    """`limits` for a bag on which the reference's callbacks took `reference_seconds` of CPU:
    CPU for the start-up and `replay_seconds`, wall clock `WALL_PER_CPU` times that, each within
    `cpu_seconds` and `wall_seconds`."""
    cpu = limits.startup_seconds + replay_seconds(limits, reference_seconds)
    return dataclasses.replace(
        limits,
        wall_seconds=round(min(limits.wall_seconds, WALL_PER_CPU * cpu), 1),
        cpu_seconds=round(min(limits.cpu_seconds, cpu), 1),
    )


# prlimit option -> the name of the resource module's constant
_RLIMIT_NAMES = {
    "--cpu": "RLIMIT_CPU",
    "--as": "RLIMIT_AS",
    "--nproc": "RLIMIT_NPROC",
    "--fsize": "RLIMIT_FSIZE",
    "--nofile": "RLIMIT_NOFILE",
    "--core": "RLIMIT_CORE",
}


def _rlimits(limits: Limits, processes: int) -> list[tuple[str, int, int]]:
    """(prlimit option, soft, hard) for every limit a sandboxed process gets."""
    cpu = max(1, math.ceil(limits.cpu_seconds))
    mem, size, files = limits.memory_bytes, limits.file_size_bytes, limits.open_files
    # the soft CPU limit sends SIGXCPU; a second later the hard one kills a program ignoring it
    return [
        ("--cpu", cpu, cpu + 1),
        ("--as", mem, mem),
        ("--nproc", processes, processes),
        ("--fsize", size, size),
        ("--nofile", files, files),
        ("--core", 0, 0),
    ]


def resource_usage_available() -> bool:
    """Whether Python's resource module is here (os.wait4 needs it to report a child's usage)."""
    return resource is not None


def rlimits_available() -> bool:
    """Whether the per-process limits can be set here (prlimit, or Python's resource module)."""
    return shutil.which("prlimit") is not None or resource is not None


def prlimit_prefix(limits: Limits, processes: int) -> list[str] | None:
    """`prlimit` options that apply the limits before exec, or None when prlimit is missing."""
    prlimit = shutil.which("prlimit")
    if prlimit is None:
        return None
    return [prlimit] + [f"{opt}={soft}:{hard}" for opt, soft, hard in _rlimits(limits, processes)]


def rlimit_setter(limits: Limits, processes: int) -> Callable[[], None] | None:
    """A preexec function applying the limits, for machines without prlimit; None where Python
    has no resource module either.

    Everything is computed before the fork; it calls only setrlimit in the child."""
    if resource is None:
        return None
    pairs = [
        (getattr(resource, _RLIMIT_NAMES[opt]), (soft, hard))
        for opt, soft, hard in _rlimits(limits, processes)
    ]
    setrlimit = resource.setrlimit

    def apply() -> None:
        for which, value in pairs:
            setrlimit(which, value)

    return apply


def _status(pid: str) -> tuple[int, str, int] | None:
    """(real uid, state letter, thread count) of a process, or None when it is gone."""
    try:
        text = Path("/proc", pid, "status").read_text()
    except OSError:
        return None
    fields = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
    try:
        return int(fields["Uid"].split()[0]), fields["State"].split()[0], int(fields["Threads"])
    except (KeyError, ValueError, IndexError):
        return None


def _pids() -> list[str]:
    return [name for name in os.listdir("/proc") if name.isdigit()]


def survivors(uid: int) -> list[int]:
    """Pids of the processes of `uid` still alive (zombies are dead and not counted)."""
    found = []
    for pid in _pids():
        status = _status(pid)
        if status is not None and status[0] == uid and status[1] not in ("Z", "X"):
            found.append(int(pid))
    return sorted(found)


def task_count(uid: int) -> int:
    """Tasks (threads, and zombies not yet reaped) of `uid`: what RLIMIT_NPROC counts."""
    count = 0
    for pid in _pids():
        status = _status(pid)
        if status is not None and status[0] == uid:
            count += status[2]
    return count


def marked_survivors(marker: str) -> list[int]:
    """Pids of live processes whose environment holds `marker` (a `NAME=value` string)."""
    needle = marker.encode()
    found = []
    for pid in _pids():
        if int(pid) == os.getpid():
            continue
        try:
            environ = Path("/proc", pid, "environ").read_bytes()
        except OSError:
            continue
        status = _status(pid)
        if needle in environ.split(b"\0") and status is not None and status[1] not in ("Z", "X"):
            found.append(int(pid))
    return sorted(found)


def clear_uid(uid: int, timeout: float = 5.0) -> int:
    """Kill the processes of `uid` until none is left; returns how many there were.

    Each is stopped first: a stopped process cannot fork, so a fork loop cannot refill the slots
    that killing frees. Raises TimeoutError when some still live after `timeout` seconds."""
    first = survivors(uid)
    left = first
    deadline = time.monotonic() + timeout
    while left:
        if time.monotonic() > deadline:
            raise TimeoutError(f"processes of uid {uid} survive SIGKILL: {left}")
        stopped: set[int] = set()
        while left:
            for pid in left:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGSTOP)
            stopped.update(left)
            left = [pid for pid in survivors(uid) if pid not in stopped]
        for pid in stopped:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.002)
        left = survivors(uid)
    return len(first)


def clear_marked(marker: str, timeout: float = 5.0) -> int:
    """Kill the processes carrying `marker` until none is left; returns how many there were."""
    first = marked_survivors(marker)
    left = first
    deadline = time.monotonic() + timeout
    while left:
        if time.monotonic() > deadline:
            raise TimeoutError(f"marked sandbox processes survive SIGKILL: {left}")
        for pid in left:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.005)
        left = marked_survivors(marker)
    return len(first)


def sandbox_uid(slot: int) -> int:
    """The unprivileged uid a sandbox slot prefers (`uid_lease` takes the next free one when
    another sandbox, of this process or another, holds it)."""
    if not 0 <= slot < SLOTS:
        raise SandboxError(f"sandbox slot {slot} is out of the range 0..{SLOTS - 1}")
    return BASE_UID + slot


def _lock_dir() -> Path:
    directory = Path(tempfile.gettempdir()) / f"occugrid-sandbox-locks-{os.geteuid()}"
    with contextlib.suppress(FileExistsError):
        directory.mkdir(mode=0o700)
    info = directory.lstat()
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.geteuid() or info.st_mode & 0o077:
        raise SandboxError(f"{directory} is not a private directory of this user: remove it")
    return directory


def _lock(path: Path) -> int | None:
    """An fd holding an exclusive flock on `path`, or None when another holds it."""
    import fcntl  # noqa: PLC0415  # only a root grader leases uids; Windows has none

    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


def _free(uid: int) -> bool:
    """Kill what a crashed grader may have left of `uid`; True when it then has no task at all.

    Zombies not yet reaped by the machine's init still count against RLIMIT_NPROC."""
    try:
        clear_uid(uid)
    except TimeoutError:
        return False
    return task_count(uid) == 0


@contextlib.contextmanager
def uid_lease(slot: int) -> Iterator[int]:
    """Holds a dedicated uid for one run: the slot's, or the next one that is free.

    The lease is an flock, which ends with the process holding it, even a crashed one."""
    directory = _lock_dir()
    for k in range(SLOTS):
        uid = sandbox_uid((slot + k) % SLOTS)
        fd = _lock(directory / f"uid-{uid}.lock")
        if fd is None:
            continue
        if not _free(uid):
            os.close(fd)
            continue
        try:
            yield uid
        finally:
            os.close(fd)
        return
    raise SandboxError(f"all {SLOTS} sandbox uids are in use or hold unreaped processes")
