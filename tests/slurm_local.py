"""A single-node Slurm for the tests, started as root in a temporary state folder exactly as
/work/shared/facts/slurm-local.md says (munge, slurmctld, slurmd, SLURM_CONF pointing at the
folder's slurm.conf), and stopped by the pids it wrote; `why_not` says why it cannot start here.

It touches nothing of the machine's Slurm: every path is under the folder, and the daemons and
clients find the configuration through SLURM_CONF.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

DAEMONS = ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "sinfo", "scancel", "squeue")
MUNGE_KEY = Path("/etc/munge/munge.key")
MUNGE_PID = Path("/run/munge/munged.pid")


def why_not() -> str | None:
    """Why a local Slurm cannot start on this machine, else None."""
    if os.geteuid() != 0:
        return "starting slurmctld, slurmd and munged needs root"
    missing = [d for d in DAEMONS if shutil.which(d) is None]
    if missing:
        packages = "slurmctld slurmd slurm-client munge"
        return f"not installed: {', '.join(missing)} (apt-get install {packages})"
    return None


def _memory_mb() -> int:
    with open("/proc/meminfo") as handle:
        total_kb = int(handle.readline().split()[1])
    return int(total_kb / 1024 * 0.8)


def _config(folder: Path, host: str) -> str:
    return "\n".join(
        [
            "ClusterName=local",
            f"SlurmctldHost={host}",
            "SlurmUser=root",
            "SlurmdUser=root",
            f"StateSaveLocation={folder}/state",
            f"SlurmdSpoolDir={folder}/spool",
            f"SlurmctldLogFile={folder}/ctld.log",
            f"SlurmdLogFile={folder}/d.log",
            f"SlurmctldPidFile={folder}/ctld.pid",
            f"SlurmdPidFile={folder}/d.pid",
            "ProctrackType=proctrack/linuxproc",
            "TaskPlugin=task/none",
            "SchedulerType=sched/backfill",
            "SelectType=select/cons_tres",
            "SelectTypeParameters=CR_Core",
            "ReturnToService=2",
            # a test cancels a task and resubmits at once: no wait for the node to be released
            "KillWait=2",
            f"NodeName={host} CPUs={os.cpu_count()} RealMemory={_memory_mb()} State=UNKNOWN",
            f"PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP",
            "",
        ]
    )


def _munge_running() -> bool:
    done = subprocess.run("munge -n | unmunge", shell=True, capture_output=True, check=False)
    return b"Success" in done.stdout


def _start_munge() -> int | None:
    """munged's pid when this started it; None when one was already running."""
    if _munge_running():
        return None
    if not MUNGE_KEY.exists():
        subprocess.run(["mungekey", "-c", "-f"], check=True, capture_output=True)
        shutil.chown(MUNGE_KEY, "munge", "munge")
        MUNGE_KEY.chmod(0o400)
    Path("/run/munge").mkdir(parents=True, exist_ok=True)
    shutil.chown("/run/munge", "munge", "munge")
    subprocess.run(["munged", "-f"], check=True, capture_output=True)
    for _ in range(50):
        if _munge_running():
            return int(MUNGE_PID.read_text().split()[0])
        time.sleep(0.1)
    raise RuntimeError("munged started but munge -n | unmunge does not succeed")


def _stop(pid: int | None) -> None:
    """SIGTERM to one daemon by its id, SIGKILL when it has not ended within 10 s."""
    if pid is None:
        return
    with contextlib.suppress(OSError):
        os.kill(pid, signal.SIGTERM)
        for _ in range(100):
            os.kill(pid, 0)
            time.sleep(0.1)
        os.kill(pid, signal.SIGKILL)


def _pid(pid_file: Path) -> int | None:
    try:
        return int(pid_file.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _cancel_everything(env: dict[str, str]) -> None:
    """Cancel every job still queued or running and wait (30 s at most) for their processes to
    end: a job a failed test left (a submission that sleeps) would outlive the daemons by
    minutes, its slurmstepd and sandbox with it."""
    subprocess.run(["scancel", f"--user={os.getuid()}"], env=env, capture_output=True, check=False)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        queued = subprocess.run(
            ["squeue", "--noheader", "--format=%i"],
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        if queued.returncode or not queued.stdout.strip():
            return
        time.sleep(0.5)


@contextlib.contextmanager
def local_slurm(folder: Path) -> Iterator[dict[str, str]]:
    """Start the cluster; yields the environment its clients need (SLURM_CONF)."""
    host = socket.gethostname().split(".", maxsplit=1)[0]
    for sub in ("state", "spool"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    conf = folder / "slurm.conf"
    conf.write_text(_config(folder, host))
    env = {**os.environ, "SLURM_CONF": str(conf)}
    munged = _start_munge()
    up = False
    try:
        subprocess.run(["slurmctld"], env=env, check=True, capture_output=True)
        subprocess.run(["slurmd"], env=env, check=True, capture_output=True)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            state = subprocess.run(
                ["sinfo", "--noheader", "--format=%t"],
                env=env,
                capture_output=True,
                text=True,
                check=False,
            )
            if state.stdout.strip() in ("idle", "mix", "alloc"):
                break
            time.sleep(0.5)
        else:
            log = (folder / "ctld.log").read_text() if (folder / "ctld.log").exists() else ""
            raise RuntimeError(f"the Slurm node did not come up: {log[-500:]}")
        up = True
        yield {"SLURM_CONF": str(conf)}
    finally:
        if up:
            _cancel_everything(env)
        _stop(_pid(folder / "d.pid"))
        _stop(_pid(folder / "ctld.pid"))
        _stop(munged)
