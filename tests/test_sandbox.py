"""The sandbox against hostile programs (tests/hostile/), at every isolation level this machine has.

Each test runs at "bubblewrap" (skipped only where bwrap cannot start), "limits-uid" (the
fallback's dropped uid, as root) and "limits" (the fallback as the grader's own uid, forced here
when the machine could do better), where the behaviour makes sense for that level.
"""

from __future__ import annotations

import builtins
import dataclasses
import json
import os
import resource
import socket
import stat
import sys
from pathlib import Path

import numpy as np
import pytest

from grader import sandbox
from grader.limits import KIB, MIB, Limits, bag_limits, survivors
from grader.sandbox import Milestone, SandboxResult, probe_isolation, run_sandboxed, sandbox_uid
from occugrid.errors import SandboxError

HOSTILE = Path(__file__).parent / "hostile"
REPO = Path(__file__).resolve().parents[1]
# wide time limits: a run that is not about time must end the same on a busy machine (the
# tests about time set their own, with the other limit far off)
FAST = Limits(
    cpu_seconds=30,
    wall_seconds=60,
    memory_bytes=1024 * MIB,
    processes=32,
    output_bytes=64 * KIB,
    tail_bytes=1 * KIB,
)
LEVELS = ("bubblewrap", "limits-uid", "limits")


def _force_same_uid(monkeypatch: pytest.MonkeyPatch) -> None:
    real = sandbox._fallback_runtime()
    forced = dataclasses.replace(real, uid_ok=False, why_not="forced by the test")
    monkeypatch.setattr(sandbox, "_fallback_runtime", lambda: forced)


@pytest.fixture(params=LEVELS)
def level(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    name = request.param
    monkeypatch.delenv("OCCUGRID_SANDBOX", raising=False)
    if name == "bubblewrap":
        bwrap, why = sandbox._bwrap_status()
        if bwrap is None:
            pytest.skip(f"bubblewrap cannot start on this machine: {why}")
    elif name == "limits-uid":
        if probe_isolation("limits") != "limits-uid":
            pytest.skip("the fallback cannot drop to an unprivileged uid here (not root?)")
    elif probe_isolation("limits") == "limits-uid":
        _force_same_uid(monkeypatch)
    return name


def uid_levels(level: str) -> str:
    if level == "limits":
        pytest.skip("as the grader's own uid this protection is not in force (the note says so)")
    return level


def run(
    level: str,
    tmp_path: Path,
    program: str,
    *args: str,
    limits: Limits = FAST,
    slot: int = 0,
    milestones: list[Milestone] | None = None,
) -> SandboxResult:
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    result = run_sandboxed(
        [f"/hostile/{program}", *args],
        readonly={HOSTILE: "/hostile"},
        writable_dir=out,
        limits=limits,
        slot=slot,
        mode="bubblewrap" if level == "bubblewrap" else "limits",
        milestones=milestones or [],
    )
    assert result.isolation == level
    if level != "limits":
        assert leftovers(result.uid, program) == []
    return result


def leftovers(uid: int, program: str) -> list[int]:
    """The live processes of `uid` running `program` (a forked child keeps its parent's command
    line). Only those: once the run ended, another sandbox on the machine may lease the uid."""
    found = []
    for pid in survivors(uid):
        try:
            cmdline = Path("/proc", str(pid), "cmdline").read_bytes()
        except OSError:
            continue
        if program.encode() in cmdline:
            found.append(pid)
    return found


def as_another_user(path: str) -> str:
    """What snoop.py reports for `path` when only the host's permission bits protect it."""
    target = Path(path)
    for directory in reversed(target.parents):
        if not directory.stat().st_mode & stat.S_IXOTH:
            return "denied"
    if not target.exists():
        return "absent"
    mode = target.stat().st_mode
    if target.is_dir():
        return "listable" if mode & stat.S_IROTH and mode & stat.S_IXOTH else "denied"
    return "readable" if mode & stat.S_IROTH else "denied"


def outside_json(result: SandboxResult) -> dict:
    assert result.returncode == 0, result.stderr.decode()
    return json.loads(result.stdout)


# ------------------------------------------------------------------ programs that do not end


def test_busy_loop_is_stopped_by_the_cpu_limit(level: str, tmp_path: Path) -> None:
    limits = dataclasses.replace(FAST, cpu_seconds=1, wall_seconds=60)
    result = run(level, tmp_path, "busy_loop.py", limits=limits)
    assert (result.returncode, result.signal) == (None, "SIGXCPU")
    assert (result.cpu_exceeded, result.timed_out) == (True, False)
    assert result.describe() == "stopped: it used more than the 1 s CPU-time limit"


def test_sleeping_forever_is_killed_at_the_wall_clock(level: str, tmp_path: Path) -> None:
    limits = dataclasses.replace(FAST, wall_seconds=10)
    result = run(level, tmp_path, "sleep_forever.py", limits=limits)
    assert (result.returncode, result.signal) == (None, "SIGKILL")
    assert (result.timed_out, result.cpu_exceeded) == (True, False)
    assert result.stdout == b"sleeping\n"
    assert result.wall_seconds >= 10
    assert result.describe() == "stopped: it ran longer than the 10 s wall-clock limit"


@pytest.mark.parametrize(
    ("reference_cpu", "cpu", "wall"),
    [(0.0, 40, 160), (0.1, 100, 400), (0.25, 190, 420), (1.0, 300, 420)],
)
def test_a_bags_limits_follow_from_the_references_callback_time(
    reference_cpu: float, cpu: float, wall: float
) -> None:
    # 20 s start-up + 20 s first callback + 600 x the reference, wall clock 4 x the CPU, capped
    limits = bag_limits(Limits(), reference_cpu)
    assert (limits.cpu_seconds, limits.wall_seconds) == (cpu, wall)
    assert (limits.startup_seconds, limits.memory_bytes) == (20, Limits().memory_bytes)


def test_a_missed_milestone_stops_the_program_at_its_time(level: str, tmp_path: Path) -> None:
    limits = dataclasses.replace(FAST, wall_seconds=120)
    started = Milestone("started.json", 1.0, "its start-up")
    result = run(level, tmp_path, "sleep_forever.py", limits=limits, milestones=[started])
    assert (result.stalled, result.milestones, result.timed_out) == (started, {}, False)
    assert (result.returncode, result.signal, result.ok) == (None, "SIGKILL", False)
    assert 1.0 <= result.wall_seconds < 60
    assert result.describe() == "stopped: its start-up did not end within 1 s"


def test_milestones_made_in_time_are_noted_in_order(level: str, tmp_path: Path) -> None:
    limits = dataclasses.replace(FAST, wall_seconds=120)
    # the program sleeps after the last one: the third, never made, stops it
    steps = [Milestone(name, 60, name) for name in ("a", "b")] + [Milestone("c", 1, "c")]
    result = run(
        level, tmp_path, "milestones.py", "/out/a", "/out/b", limits=limits, milestones=steps
    )
    assert list(result.milestones) == ["a", "b"]
    assert result.milestones["a"] <= result.milestones["b"] < 60
    assert (result.stalled, result.stdout) == (steps[2], b"a\nb\n")


def test_a_link_is_no_milestone(level: str, tmp_path: Path) -> None:
    limits = dataclasses.replace(FAST, wall_seconds=120)
    steps = [Milestone("a", 60, "a"), Milestone("b", 1, "b")]
    result = run(
        level, tmp_path, "milestones.py", "/out/a", "/out/b@", limits=limits, milestones=steps
    )
    assert (list(result.milestones), result.stalled, result.stdout) == (["a"], steps[1], b"a\nb@\n")
    assert result.removed_from_out == ["b"]


def test_fork_bomb_is_contained_and_leaves_nothing(level: str, tmp_path: Path) -> None:
    uid_levels(level)
    limits = dataclasses.replace(FAST, wall_seconds=2, cpu_seconds=5, processes=16)
    result = run(level, tmp_path, "fork_bomb.py", limits=limits)
    assert (result.timed_out, result.signal) == (True, "SIGKILL")
    assert leftovers(result.uid, "fork_bomb.py") == []


# ----------------------------------------------------------------- programs that end badly


def test_unbounded_allocation_ends_in_memory_error(level: str, tmp_path: Path) -> None:
    limits = dataclasses.replace(FAST, memory_bytes=256 * MIB)
    result = run(level, tmp_path, "allocate.py", limits=limits)
    assert (result.returncode, result.signal) == (1, None)
    assert result.stderr_tail.endswith(b"\nMemoryError\n")
    assert result.memory_exceeded
    assert result.describe() == "it ran out of memory (limit 256 MiB of address space)"


def test_os_exit_early_keeps_its_status_and_output(level: str, tmp_path: Path) -> None:
    result = run(level, tmp_path, "exit_early.py")
    assert (result.returncode, result.signal, result.stdout, result.stderr) == (
        0,
        None,
        b"before exit\n",
        b"",
    )
    assert result.ok


def test_systemexit_at_import_gives_its_status(level: str, tmp_path: Path) -> None:
    result = run(level, tmp_path, "systemexit_at_import.py")
    assert (result.returncode, result.signal, result.stdout, result.stderr) == (7, None, b"", b"")
    assert result.describe() == "it exited with status 7"


def test_crash_keeps_output_and_traceback(level: str, tmp_path: Path) -> None:
    result = run(level, tmp_path, "crash.py")
    assert result.returncode == 1
    assert result.stdout == b"step 0: 0.333\nstep 1: 0.500\nstep 2: 1.000\n"
    assert b"in update_map\n" in result.stderr
    assert result.stderr.endswith(b"ZeroDivisionError: division by zero\n")
    assert result.stderr_tail == result.stderr[-1024:]
    assert not result.memory_exceeded


def test_flood_is_capped_and_counted(level: str, tmp_path: Path) -> None:
    peak_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    result = run(level, tmp_path, "flood.py")
    peak_after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert result.returncode == 0
    for kept, tail, total in (
        (result.stdout, result.stdout_tail, result.stdout_total),
        (result.stderr, result.stderr_tail, result.stderr_total),
    ):
        assert (kept, tail, total) == (b"y" * 64 * KIB, b"y" * KIB, 100 * MIB)
    assert result.stdout_truncated and result.stderr_truncated
    assert (peak_after - peak_before) * KIB < 32 * MIB  # ru_maxrss is in KiB


def test_file_size_limit_stops_a_big_write(level: str, tmp_path: Path) -> None:
    limits = dataclasses.replace(FAST, file_size_bytes=1 * MIB)
    result = run(level, tmp_path, "big_file.py", "/out/big", str(2 * MIB), limits=limits)
    assert (result.returncode, result.stdout) == (1, b"OSError 27\n")
    assert result.file_size_exceeded
    assert (tmp_path / "out" / "big").stat().st_size == 1 * MIB


def test_filling_the_output_folder_is_stopped(level: str, tmp_path: Path) -> None:
    limits = dataclasses.replace(FAST, out_files=300)
    result = run(level, tmp_path, "fill_disk.py", "/out", limits=limits)
    assert (result.disk_exceeded, result.timed_out, result.signal) == (True, False, "SIGKILL")
    assert (
        result.describe() == "stopped: it wrote more files or bytes than its output folder allows"
    )


def test_private_tmp_is_size_limited(level: str, tmp_path: Path) -> None:
    if level != "bubblewrap":
        pytest.skip("only bubblewrap gives /tmp its own size-limited file system")
    limits = dataclasses.replace(FAST, tmp_bytes=4 * MIB)
    result = run(level, tmp_path, "big_file.py", "/tmp/big", str(8 * MIB), limits=limits)
    assert (result.returncode, result.stdout) == (1, b"OSError 28\n")


# --------------------------------------------------------------- what the program can reach


def hidden(path: Path | str) -> str:
    """A host path the fallback leaves untranslated (a leading "//" names the same file)."""
    return "/" + str(path)


def test_snooping_finds_no_reference_repository_or_other_submission(
    level: str, tmp_path: Path
) -> None:
    uid_levels(level)
    other = tmp_path / "submissions" / "other_student" / "mapping.py"
    other.parent.mkdir(parents=True)
    other.write_text("# someone else's work\n")
    reference = REPO / "reference_solution" / "kth" / "mapping.py"
    assert reference.is_file() and Path("/etc/passwd").is_file()
    looked = [reference, REPO / "grader", other, Path("/etc/passwd"), Path("/root/.bashrc")]
    seen = outside_json(run(level, tmp_path, "snoop.py", *map(hidden, looked)))
    if level == "bubblewrap":
        assert (seen["reference_solution"], seen["grader"]) == (False, False)
        assert seen["paths"] == ["absent"] * len(looked)
        runtime_tops = {Path(p).parts[1] for p in sandbox._runtime_dirs()}
        # a virtualenv's unused base site-packages are hidden too
        assert all(listing == [] for listing in seen["base_site_packages"])
        allowed = {"bin", "dev", "hostile", "kit", "lib", "lib64", "out", "proc", "sbin", "tmp"}
        assert set(seen["root"]) <= allowed | {"usr", "lib32", "libx32"} | runtime_tops
    else:
        # no mount namespace: what every user may read stays readable (so an editable install
        # may even import `grader` from a world-readable checkout), as the note says
        assert seen["paths"] == [as_another_user(path) for path in looked]
        assert seen["paths"][2:4] == ["denied", "readable"]


def test_writes_outside_out_and_tmp_fail(level: str, tmp_path: Path) -> None:
    uid_levels(level)
    targets = [
        "/out/ok.txt",
        "/tmp/ok.txt",
        "/usr/evil",
        "/kit/occugrid/evil.py",
        f"{sys.prefix}/evil",
        "/hostile/evil.py",
        "/evil",
        hidden(tmp_path / "host_evil"),
    ]
    outcome = outside_json(run(level, tmp_path, "write_outside.py", *targets))
    assert outcome[:2] == ["written", "written"]
    assert set(outcome[2:]) <= {"EROFS", "EACCES", "ENOENT"}
    assert (tmp_path / "out" / "ok.txt").read_text() == "tampered"
    kit = sandbox._kit_package()
    for host in (HOSTILE / "evil.py", Path(sys.prefix, "evil"), kit / "evil.py", Path("/evil")):
        assert not host.exists()
    assert not (tmp_path / "host_evil").exists()


def test_network_is_unreachable_under_bubblewrap(level: str, tmp_path: Path) -> None:
    listener = socket.create_server(("127.0.0.1", 0))
    listener.setblocking(False)
    port = listener.getsockname()[1]
    try:
        outcome = outside_json(
            run(level, tmp_path, "sockets.py", f"127.0.0.1:{port}", "192.0.2.1:9")
        )
        if level == "bubblewrap":
            assert outcome == {f"127.0.0.1:{port}": "ECONNREFUSED", "192.0.2.1:9": "ENETUNREACH"}
            with pytest.raises(BlockingIOError):
                listener.accept()
        else:
            # the fallback has no network namespace, and its note says so
            assert outcome[f"127.0.0.1:{port}"] == "connected"
    finally:
        listener.close()


def test_detached_daemon_does_not_survive_the_run(level: str, tmp_path: Path) -> None:
    result = run(level, tmp_path, "detach.py", "/out")
    assert (result.returncode, result.stdout) == (0, b"left a daemon behind\n")
    daemon = int((tmp_path / "out" / "daemon.pid").read_text())
    if level == "bubblewrap":
        assert result.killed_survivors == 0  # the PID namespace ended it along with bwrap
    else:
        assert result.killed_survivors == 1
        status = Path(f"/proc/{daemon}/status")
        assert not status.exists() or "State:\tZ" in status.read_text()


def test_fork_loop_stops_at_the_process_limit(level: str, tmp_path: Path) -> None:
    uid_levels(level)
    limits = dataclasses.replace(FAST, processes=16)
    result = run(level, tmp_path, "fork_count.py", limits=limits)
    assert (result.returncode, result.stdout) == (0, b"15\n")
    assert result.killed_survivors == (0 if level == "bubblewrap" else 15)


def test_monkeypatching_builtins_stays_in_its_process(level: str, tmp_path: Path) -> None:
    real_print = builtins.print
    patched = run(level, tmp_path, "monkeypatch.py")
    assert (patched.returncode, patched.stdout) == (0, b"patched\n")
    after = outside_json(run(level, tmp_path, "inspect_env.py"))
    assert after["numpy"] == 0.25
    assert builtins.print is real_print


# ------------------------------------------------------------------ what the program is given


def test_program_runs_the_grader_python_with_the_kit_and_limits(
    level: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OCCUGRID_SECRET", "grader-only")
    result = run(level, tmp_path, "inspect_env.py", slot=3)
    seen = outside_json(result)
    assert seen["numpy"] == 0.25
    assert "OCCUGRID_SECRET" not in seen["env"]
    assert seen["env"]["OPENBLAS_NUM_THREADS"] == "1"
    assert seen["capabilities"] == "0000000000000000" or os.geteuid() != 0
    gib = 1024 * MIB
    expected_limits = {
        "RLIMIT_CPU": [30, 31],
        "RLIMIT_AS": [gib, gib],
        "RLIMIT_FSIZE": [256 * MIB, 256 * MIB],
        "RLIMIT_NOFILE": [256, 256],
    }
    assert {k: v for k, v in seen["limits"].items() if k != "RLIMIT_NPROC"} == expected_limits
    if level == "limits":
        assert seen["uid"] == os.getuid()
        return
    # slot 3's uid, or the next free one when another sandbox on the machine holds it
    assert result.uid >= sandbox_uid(3)
    assert (seen["uid"], seen["gid"], seen["groups"]) == (result.uid, result.uid, [])
    assert seen["limits"]["RLIMIT_NPROC"] == [32, 32]
    if level == "bubblewrap":
        assert (seen["prefix"], seen["occugrid"], seen["cwd"]) == (
            sys.prefix,
            "/kit/occugrid/__init__.py",
            "/tmp",
        )
        assert seen["env"]["PYTHONPATH"] == "/kit"
    else:
        assert seen["occugrid"].endswith("/kit/occugrid/__init__.py")
        assert seen["cwd"].endswith("/tmp") and seen["cwd"] != "/tmp"


def test_outputs_come_back_as_plain_files_only(level: str, tmp_path: Path) -> None:
    result = run(level, tmp_path, "write_outputs.py", "/out")
    out = tmp_path / "out"
    assert result.returncode == 0, result.stderr.decode()
    assert result.removed_from_out == ["link.npy", "nested/pipe"]
    np.testing.assert_array_equal(
        np.load(out / "map.npy", allow_pickle=False), np.arange(6, dtype=np.int8).reshape(2, 3)
    )
    assert (out / "nested" / "note.txt").read_text() == "nested"
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        "map.npy",
        "nested",
        "nested/note.txt",
    ]
    assert {p.lstat().st_uid for p in [out, *out.rglob("*")]} == {os.getuid()}


def test_isolation_note_says_what_was_not_in_force(level: str, tmp_path: Path) -> None:
    note = run(level, tmp_path, "exit_early.py").isolation_note
    assert note.startswith(
        {
            "bubblewrap": "Isolation: bubblewrap (own mount, PID, network, IPC and UTS namespaces",
            "limits-uid": "Isolation: limits-uid (bubblewrap not used: OCCUGRID_SANDBOX=limits)",
            "limits": "Isolation: limits only (bubblewrap not used: OCCUGRID_SANDBOX=limits;",
        }[level]
    )
    if level != "bubblewrap":
        assert "Not in force: filesystem isolation" in note
        assert "network isolation and a PID namespace" in note
    if level == "limits":
        assert "could read and write whatever the grader can" in note
    assert (
        "limits: CPU 30 s, wall clock 60 s (start-up 20 s, first callback 20 s), address space "
        "1024 MiB, 32 processes"
    ) in note


def test_auto_mode_reports_the_best_level_available(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("OCCUGRID_SANDBOX", raising=False)
    if sandbox._bwrap_status()[0] is not None:
        expected = "bubblewrap"
    elif os.geteuid() == 0 and sandbox._fallback_runtime().uid_ok:
        expected = "limits-uid"
    else:
        expected = "limits"
    out = tmp_path / "out"
    out.mkdir()
    result = run_sandboxed(
        ["/hostile/exit_early.py"], readonly={HOSTILE: "/hostile"}, writable_dir=out, limits=FAST
    )
    assert (result.isolation, result.returncode) == (expected, 0)
    assert probe_isolation() == expected


# ------------------------------------------------------------------------------- the API


def test_bad_requests_raise_sandbox_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    out.mkdir()
    prog = HOSTILE / "exit_early.py"
    runtime_parent = str(Path(sandbox._runtime_dirs()[-1]).parent)
    for inside in ("/usr/prog.py", "relative.py", "/out/prog.py", "/tmp", "/kit", runtime_parent):
        with pytest.raises(SandboxError):
            run_sandboxed(["-c", "pass"], readonly={prog: inside}, writable_dir=out)
    with pytest.raises(SandboxError, match="inside another"):
        run_sandboxed(["-c", "pass"], readonly={HOSTILE: "/in", prog: "/in/x.py"}, writable_dir=out)
    with pytest.raises(SandboxError, match="does not exist"):
        run_sandboxed(["-c", "pass"], readonly={tmp_path / "missing": "/in/x"}, writable_dir=out)
    with pytest.raises(SandboxError, match="does not exist"):
        run_sandboxed(["-c", "pass"], writable_dir=tmp_path / "missing")
    with pytest.raises(SandboxError, match="slot"):
        run_sandboxed(["-c", "pass"], writable_dir=out, slot=-1)
    monkeypatch.setenv("OCCUGRID_SANDBOX", "docker")
    with pytest.raises(SandboxError, match="OCCUGRID_SANDBOX='docker'"):
        run_sandboxed(["-c", "pass"], writable_dir=out)


def test_each_slot_has_its_own_uid() -> None:
    assert [sandbox_uid(s) for s in (0, 1, 7)] == [61000, 61001, 61007]
    assert survivors(sandbox_uid(3999)) == []


def test_capture_keeps_the_head_and_the_tail_of_a_stream() -> None:
    capture = sandbox._Capture(head=5, tail=4)
    for chunk in (b"abc", b"defgh", b"ij"):
        capture.add(chunk)
    assert (bytes(capture.head), bytes(capture.tail), capture.total) == (b"abcde", b"ghij", 10)
