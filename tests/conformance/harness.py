"""The conformance harness: a ROS 1 lab package run under Debian's real ROS 1 and through the kit
on the same bag and `name:=value` overrides, and the node's final maps compared voxel by voxel.

The real side runs on /usr/bin/python3 with Debian's rospy, roslaunch and rosbag (numpy 1.24):
`Roscore` starts roscore on a free port of its own with /use_sim_time, ROS_HOME and ROS_LOG_DIR
in a temp folder; `run_real` puts the package on ROS_PACKAGE_PATH, runs `roslaunch mapping
demo.launch name:=value ...` (or a given launch file) and `real/player.py`, which plays the bag
with rosbag's reader and rospy publishers in lock-step with the node, and gets the node's `_map`
from `real/sitecustomize.py` (a dump the node makes on SIGUSR1: the student's files are copied
as they are and never changed). Every process it starts has a process group of its own, killed
at the end. The kit's side is `occugrid.assignments.berkeley.run_berkeley`, what `occugrid run
berkeley` runs, with numpy 1.x's names installed as the command installs them.

It is test code: it never grades, and it never imports rospy into the kit's process.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import xmlrpc.client
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from occugrid import bags, numpy_compat
from occugrid.assignments.berkeley import run_berkeley, template_package
from occugrid.errors import OccugridError
from occugrid.sim.messages import BURGER_STATIC, odom_tf, static_tf

MAP_FRAME = ("map", "odom", (0.0, 0.0, 0.0))

REAL_PYTHON = "/usr/bin/python3"
REAL_DIR = Path(__file__).resolve().parent / "real"
MODULE_FILE = "occupancy_grid_2d.py"
# What the lab's node imports, and what the player and the dump need, on the real side.
REAL_MODULES = (
    "rospy", "rosbag", "rosgraph", "roslaunch", "tf", "tf2_ros", "numpy", "sensor_msgs.msg",
    "geometry_msgs.msg", "nav_msgs.msg", "std_msgs.msg", "visualization_msgs.msg",
    "tf2_msgs.msg", "rosgraph_msgs.msg",
)  # fmt: skip
DIED = re.compile(r"\[(?P<node>[\w-]+)\] process has died \[pid \d+, exit code (?P<code>-?\d+)")


class HarnessError(Exception):
    """The real side could not be started; the message is the one-line reason."""


def unavailable() -> str | None:
    """Why real ROS 1 cannot run here (one line), or None when it can."""
    for command in ("roscore", "roslaunch"):
        if shutil.which(command, path="/usr/bin:/bin") is None:
            return f"{command} is not installed (apt-get install ros-base python3-roslaunch)"
    if not Path(REAL_PYTHON).is_file():
        return f"{REAL_PYTHON} is missing: Debian's ROS 1 runs on it"
    probe = "import importlib, sys\nfor m in sys.argv[1:]:\n    importlib.import_module(m)\n"
    done = subprocess.run(
        [REAL_PYTHON, "-c", probe, *REAL_MODULES],
        capture_output=True, text=True, env=_clean_env(), timeout=120, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["?"])[-1]
        return f"Debian's ROS 1 Python side does not import: {last}"
    return None


def _clean_env() -> dict[str, str]:
    """The environment of the real side: none of the virtualenv's or pyenv's Python."""
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("ROS_", "PYTHON", "CONFORMANCE_", "PYENV")) and k != "VIRTUAL_ENV"
    }
    env["PATH"] = "/usr/bin:/bin"
    return env


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _descendants(pid: int) -> list[int]:
    """Every process below `pid` (from /proc): roslaunch starts each node, and roscore its
    rosmaster, in a session of its own, outside the process group."""
    parents: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, ValueError, IndexError):
            fields = stat.read_text().rsplit(")", 1)[1].split()
            parents.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = [], [pid]
    while todo:
        children = parents.get(todo.pop(), [])
        found += children
        todo += children
    return found


def _stop_group(process: subprocess.Popen[Any], grace: float = 10.0) -> None:
    """SIGINT to the process's group (what Ctrl-C does to roslaunch), then SIGKILL to the group
    and to every process it had started that is still there."""
    below = _descendants(process.pid)
    if process.poll() is None:
        try:
            os.killpg(process.pid, signal.SIGINT)
            process.wait(grace)
        except subprocess.TimeoutExpired:
            pass
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    for pid in below:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    process.wait()


class _TimedTransport(xmlrpc.client.Transport):
    """XML-RPC over HTTP with a socket timeout: a port that accepts and never answers must not
    hang the harness."""

    def make_connection(self, host: Any) -> Any:
        connection = super().make_connection(host)
        connection.timeout = 10.0
        return connection


class Roscore:
    """A roscore of the harness's own, with /use_sim_time set: a context manager."""

    def __init__(self, root: Path | None = None, start_timeout: float = 60.0) -> None:
        self.root = Path(root or tempfile.mkdtemp(prefix="occugrid-conformance-"))
        self.port = free_port()
        self.uri = f"http://127.0.0.1:{self.port}/"
        self.start_timeout = start_timeout
        bin_dir = self.root / "bin"
        bin_dir.mkdir(parents=True, exist_ok=True)
        # the lab's scripts start with `#!/usr/bin/env python`, which Debian's ROS runs as python3
        python = bin_dir / "python"
        if not python.exists():
            python.symlink_to(REAL_PYTHON)
        self.env = _clean_env() | {
            "PATH": f"{bin_dir}:/usr/bin:/bin",
            "ROS_MASTER_URI": self.uri,
            "ROS_HOME": str(self.root / "ros_home"),
            "ROS_LOG_DIR": str(self.root / "ros_log"),
            "ROS_IP": "127.0.0.1",
        }
        self.process: subprocess.Popen[Any] | None = None
        self._baseline: set[str] = set()

    def __enter__(self) -> Roscore:
        reason = unavailable()
        if reason is not None:
            raise HarnessError(reason)
        log = (self.root / "roscore.log").open("w")
        self.process = subprocess.Popen(
            ["roscore", "-p", str(self.port)],
            env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip
        master = self.master()
        deadline = time.monotonic() + self.start_timeout
        while True:
            if self.process.poll() is not None:
                text = (self.root / "roscore.log").read_text().strip().splitlines()
                last = text[-1] if text else "no output"
                msg = f"roscore on port {self.port} exited ({self.process.returncode}): {last}"
                raise HarnessError(msg)
            try:
                master.getParam("/conformance", "/rosdistro")
                break
            except (OSError, xmlrpc.client.ProtocolError):
                if time.monotonic() > deadline:
                    self.__exit__()
                    msg = f"roscore did not answer on {self.uri} within {self.start_timeout} s"
                    raise HarnessError(msg) from None
                time.sleep(0.1)
        master.setParam("/conformance", "/use_sim_time", True)
        self._baseline = set(master.getParamNames("/conformance")[2])
        return self

    def __exit__(self, *exc: object) -> None:
        if self.process is not None:
            _stop_group(self.process)
            self.process = None

    def master(self) -> Any:
        return xmlrpc.client.ServerProxy(self.uri, transport=_TimedTransport())

    def reset_params(self) -> None:
        """Remove what a launch left on the parameter server (the next run's launch may leave a
        parameter out)."""
        master = self.master()
        for name in set(master.getParamNames("/conformance")[2]) - self._baseline:
            master.deleteParam("/conformance", name)


@dataclass
class RealRun:
    """What the node did under real ROS 1."""

    grid: np.ndarray | None
    scans: int  # the scans the player published
    handled: int  # the scans the node's callback returned from (the node answered)
    markers: int  # Markers the player received on the vis topic
    stopped: str | None  # why the replay stopped early, if it did
    exit_code: int | None  # the node's, when it died before the end
    log: str
    subscribed: list[str] = field(default_factory=list)
    last_marker: dict[str, Any] | None = None

    @property
    def started(self) -> bool:
        return self.exit_code is None or self.handled > 0


@dataclass
class KitRun:
    """What the node did through the kit (`occugrid run berkeley`)."""

    grid: np.ndarray | None
    scans: int
    error: str | None
    output: str = ""  # what the node printed
    log: str = ""  # its log records, as `occugrid run berkeley` writes node.log


def build_package(solution: Path | None, dest: Path) -> Path:
    """The lab's package as ROS runs it, at `dest` (a folder named `mapping`): a package folder
    copied as it is, or one occupancy_grid_2d.py in the lab's own package, as the kit fills in
    what a solution lacks. The scripts get their executable bit (catkin installs them so)."""
    if solution is not None and solution.is_dir():
        shutil.copytree(solution, dest, ignore=shutil.ignore_patterns("__pycache__"))
    else:
        shutil.copytree(template_package(), dest, ignore=shutil.ignore_patterns("__pycache__"))
        if solution is not None:
            shutil.copyfile(solution, dest / "src" / MODULE_FILE)
    for script in (dest / "src").glob("*.py"):
        script.chmod(0o755)
    return dest


def run_real(
    core: Roscore,
    solution: Path | None,
    bag: Path,
    overrides: Mapping[str, str] | None = None,
    *,
    launch: Path | None = None,
    seed: int = 0,
    message_timeout: float = 30.0,
    start_timeout: float = 30.0,
) -> RealRun:
    """Run the package under real ROS 1 on `bag`; see the module's docstring."""
    overrides = dict(overrides or {})
    # a short folder: a Unix socket's path has at most 107 bytes
    work = Path(tempfile.mkdtemp(prefix="run-", dir=core.root))
    package = build_package(solution, work / "ws" / "mapping")
    ack, dump, report = work / "ack", work / "map.npy", work / "player.json"
    env = core.env | {
        "ROS_PACKAGE_PATH": str(work / "ws"),
        "PYTHONPATH": str(REAL_DIR),
        "CONFORMANCE_PACKAGE": str(package),
        "CONFORMANCE_ACK": str(ack),
        "CONFORMANCE_DUMP": str(dump),
        "CONFORMANCE_SEED": str(seed),
    }
    player_log = (work / "player.log").open("w")
    player = subprocess.Popen(
        [
            REAL_PYTHON, str(REAL_DIR / "player.py"), str(bag), str(report), "--node", "/mapper",
            "--vis-topic", overrides.get("vis_topic", "/vis/map"), "--ack", str(ack),
            "--dump", str(dump), "--message-timeout", str(message_timeout),
            "--start-timeout", str(start_timeout),
        ],
        env=env, stdout=player_log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    launch_log = (work / "roslaunch.log").open("w")
    roslaunch: subprocess.Popen[Any] | None = None
    try:
        deadline = time.monotonic() + start_timeout
        while not ack.exists():
            if player.poll() is not None or time.monotonic() > deadline:
                text = (work / "player.log").read_text().strip()
                msg = f"the bag player did not start: {(text.splitlines() or ['?'])[-1]}"
                raise HarnessError(msg)
            time.sleep(0.05)
        where = [str(launch)] if launch is not None else ["mapping", "demo.launch"]
        roslaunch = subprocess.Popen(
            ["roslaunch", *where, *(f"{k}:={v}" for k, v in overrides.items())],
            env=env, stdout=launch_log, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip
        # roslaunch exits once its only node died (Initialize failed, an import failed): the
        # player, which may never have seen the node, is then given a moment and stopped
        deadline = time.monotonic() + start_timeout + 2 * message_timeout + 600
        while player.poll() is None and time.monotonic() < deadline:
            if roslaunch.poll() is not None:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    player.wait(0.5)
                break
            time.sleep(0.05)
    finally:
        _stop_group(player, grace=2.0)
        if roslaunch is not None:
            _stop_group(roslaunch)
        player_log.close()
        launch_log.close()
        core.reset_params()
    log = (work / "roslaunch.log").read_text(errors="replace")
    died = DIED.search(log)
    played = json.loads(report.read_text()) if report.is_file() else {}
    grid = np.load(dump, allow_pickle=False) if dump.is_file() else None
    if played:
        stopped = played.get("stopped")
    elif died:
        stopped = f"the node exited with status {died['code']} before the bag ended"
    else:
        stopped = "the bag player wrote no report"
    return RealRun(
        grid=grid,
        scans=int(played.get("scans", 0)),
        handled=sum(played.get("handled", {}).values()),
        markers=int(played.get("markers", 0)),
        stopped=stopped,
        exit_code=int(died["code"]) if died else None,
        log=log,
        subscribed=list(played.get("subscribed", [])),
        last_marker=played.get("last_marker"),
    )


def run_kit(
    solution: Path | None,
    bag: Path,
    overrides: Mapping[str, str] | None = None,
    *,
    launch: Path | None = None,
    seed: int = 0,
) -> KitRun:
    """The same run through the kit, as `occugrid run berkeley` makes it."""
    printed = io.StringIO()
    try:
        with numpy_compat.installed(), contextlib.redirect_stdout(printed):
            result = run_berkeley(bag, solution, launch=launch, overrides=overrides, seed=seed)
    except OccugridError as exc:
        return KitRun(grid=None, scans=0, error=str(exc), output=printed.getvalue())
    return KitRun(
        grid=result.grid, scans=result.scans, error=None, output=printed.getvalue(),
        log=result.log_text(),
    )  # fmt: skip


# Debian's numpy 1.24 computes np.log with its own AVX-512 routine, which is one unit in the last
# place off the correctly rounded value for some inputs: logit(0.03), the lab's free_threshold, is
# -3.476098689835273 there and -3.4760986898352733 under the kit's numpy 2 (and Python's math.log
# on both). A voxel clamped at that threshold differs by that ulp; nothing else does
# (docs/conformance-ros1.md). Such voxels are counted apart, never hidden among the differences.
MAX_ULPS = 4


@dataclass
class Comparison:
    """Where the real node's `_map` and the kit's differ: (ii, jj, real, kit) per voxel, and how
    many voxels differ only by float rounding of numpy's log (at most MAX_ULPS units in the last
    place)."""

    real_shape: tuple[int, ...] | None
    kit_shape: tuple[int, ...] | None
    differing: list[tuple[int, int, float, float]]
    rounding_only: int = 0

    @property
    def same(self) -> bool:
        return self.real_shape == self.kit_shape and not self.differing

    def summary(self, limit: int = 10) -> str:
        if self.real_shape != self.kit_shape:
            return f"the maps' shapes differ: real ROS {self.real_shape}, kit {self.kit_shape}"
        if not self.differing:
            if self.rounding_only:
                return f"same map ({self.rounding_only} voxels within {MAX_ULPS} ulps: numpy's log)"
            return "same map"
        listed = "; ".join(
            f"({ii}, {jj}): real {r:.6g}, kit {k:.6g}" for ii, jj, r, k in self.differing[:limit]
        )
        return f"{len(self.differing)} voxels differ: {listed}"


def compare_maps(real: np.ndarray | None, kit: np.ndarray | None) -> Comparison:
    """Every voxel where the two maps differ: both sides make the same float operations in the
    same order, so any difference beyond numpy's rounding of log is one."""
    real_shape = None if real is None else tuple(real.shape)
    kit_shape = None if kit is None else tuple(kit.shape)
    if real is None or kit is None or real_shape != kit_shape:
        return Comparison(real_shape, kit_shape, [])
    unequal = (real != kit) & ~(np.isnan(real) & np.isnan(kit))
    ulps = MAX_ULPS * np.spacing(np.maximum(np.abs(real), np.abs(kit)))
    with np.errstate(invalid="ignore"):
        close = unequal & (np.abs(real - kit) <= ulps)
    where = np.argwhere(unequal & ~close)
    differing = [(int(i), int(j), float(real[i, j]), float(kit[i, j])) for i, j in where]
    return Comparison(real_shape, kit_shape, differing, int(np.count_nonzero(close)))


def crop_bag(source: Path, target: Path, scans: int, topic: str = "/scan") -> Path:
    """The start of `source` up to its `scans`-th scan, written by rosbag itself."""
    subprocess.run(
        [REAL_PYTHON, str(REAL_DIR / "crop.py"), str(source), str(target), str(scans), topic],
        env=_clean_env(), check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    return target


def write_scenario_medley(path: Path) -> Path:
    """Checkpoint 2's scenarios (grader.berkeley.scenarios.SCENARIOS) one after the other in one
    bag, 100 s apart, each as its own bag has it (the robot standing at the scenario's pose, an
    odometry transform 10 ms before each scan): one run of a node covers all eight, on the map
    they build together."""
    from grader.berkeley import scenarios  # noqa: PLC0415  # the grader's own inputs

    records: list[tuple[str, int, Any]] = [
        ("/tf_static", scenarios.SEC, static_tf(scenarios.SEC, (*BURGER_STATIC, MAP_FRAME)))
    ]
    seq = 0
    for k, scenario in enumerate(scenarios.SCENARIOS):
        start = scenarios.SEC + k * 100 * scenarios.SEC
        for n, sweep in enumerate(scenario.sweeps):
            t = start + (n + 1) * scenarios.SCAN_PERIOD
            before = t - scenarios.SEC // 100
            records.append(("/tf", before, odom_tf(seq, before, scenario.pose)))
            records.append(("/scan", t, scenarios._scan(t, seq, sweep)))
            seq += 1
    return bags.write_bag(path, records, latched=["/tf_static"])


API_DIR = REAL_DIR.parent / "api"
ANSI = re.compile(r"\x1b\[[0-9;]*m")
# rospy under /use_sim_time prints "[LEVEL] [wall time, sim time]: text"
REAL_LOG = re.compile(
    r"^\[(DEBUG|INFO|WARN|ERROR|FATAL)\] \[(?:\d+\.\d+, )?(\d+\.\d+)\]: (.*)$", re.M
)
KIT_LOG = re.compile(r"^\[(DEBUG|INFO|WARN|ERROR|FATAL)\] \[(\d+\.\d+)\] [^:]+: (.*)$", re.M)


def api_package(node: str, dest: Path) -> Path:
    """A `mapping` package whose mapping_node.py is the API node tests/conformance/api/NODE.py,
    launched by api/demo.launch (the lab's node name, parameters, a remap); its
    occupancy_grid_2d.py has an empty OccupancyGrid2d (the kit looks for it; the node never
    imports it)."""
    shutil.copytree(template_package(), dest, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copyfile(API_DIR / f"{node}.py", dest / "src" / "mapping_node.py")
    (dest / "src" / MODULE_FILE).write_text("class OccupancyGrid2d:\n    pass\n")
    shutil.copyfile(API_DIR / "demo.launch", dest / "launch" / "demo.launch")
    return dest


def api_lines(text: str) -> list[str]:
    """The lines an API node printed (`API label value`), in order."""
    return [line for line in ANSI.sub("", text).splitlines() if line.startswith("API ")]


def log_records(text: str, *, real: bool) -> list[tuple[str, str, str]]:
    """(level, stamp, text) of each log line: rospy's screen format on the real side, node.log's
    on the kit's."""
    pattern = REAL_LOG if real else KIT_LOG
    return [m.groups() for m in pattern.finditer(ANSI.sub("", text))]


def overrides_args(overrides: Mapping[str, str]) -> Sequence[str]:
    return [f"{k}:={v}" for k, v in overrides.items()]
