"""What both checkpoints of the Berkeley grader share: the lab's names in each ROS form (its
package, launch file, the method that loads the parameters, the scan callback), the parameters
its launch file hands the mapper node, and a test's result.

It reads the kit's own launch files through the launch loaders, which parse and never execute;
it never runs a node, student code or the reference.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grader.capture_validation import BerkeleyRunCapture
from grader.roles import GATING
from occugrid import paths
from occugrid.ros import node
from occugrid.ros.launch import load_launch
from occugrid.ros.launch_ros2 import load_launch_ros2

EXACT = 1e-9  # log-odds closer than this are equal


def logit(p: float) -> float:
    return math.log(p / (1.0 - p))


LAB_NAME = {1: "berkeley", 2: "berkeley_ros2"}  # the kit's name of each ROS form of the lab
LAUNCH_FILE = {1: "demo.launch", 2: "demo.launch.xml"}
# what the lab's class calls the method that loads the parameters, and the scan callback
INITIALIZE = {1: "Initialize()", 2: "load_parameters()"}
CALLBACK = {1: "SensorCallback", 2: "sensor_callback"}


def lab_package(ros: int = 1) -> Path:
    return paths.template_solution(LAB_NAME[ros])


def lab_launch(ros: int = 1) -> Path:
    return lab_package(ros) / "launch" / LAUNCH_FILE[ros]


def launch_parameters(overrides: Mapping[str, str] | None = None, ros: int = 1) -> dict[str, Any]:
    """The mapper node's (private) parameters (`x/num` -> 25) as the lab's launch file of ROS
    `ros` sets them."""
    packages = {"mapping": lab_package(ros)}
    if ros == 2:
        nodes = load_launch_ros2(lab_launch(2), dict(overrides or {}), packages).nodes
        return dict(next(n for n in nodes if n.package == "mapping").parameters)
    config = load_launch(lab_launch(), overrides, packages=packages)
    mapper = next(n for n in config.nodes if n.type == "mapping_node.py")
    prefix = node.canonicalize(mapper.name) + "/"
    return {k[len(prefix) :]: v for k, v in config.params.items() if k.startswith(prefix)}


_NAME_FILLERS = {"param", "params", "parameter", "arg", "args"}


def name_words(name: str) -> frozenset[str]:
    """The words of a parameter's name, singular, without filler: `topics/sensor`,
    `sensor_topic` and `topic/sensor` read alike, as do `x/num`, `x_num` and `x_num_param`."""
    words = (w for w in re.split(r"[^a-z0-9]+", name.lower()) if w and w not in _NAME_FILLERS)
    return frozenset(w[:-1] if len(w) > 3 and w.endswith("s") else w for w in words)


# -- results ------------------------------------------------------------------------------------


@dataclass(kw_only=True)
class Result:
    """One test of the grade: its checkpoint, name, verdict and what the student reads."""

    checkpoint: str
    name: str
    passed: bool
    detail: str
    hidden: bool = False
    role: str = GATING  # grader.roles: gating counts for the checkpoint, advice does not
    points: float = 1.0

    @property
    def test_id(self) -> str:
        """The name the roles file knows the test by."""
        raise NotImplementedError


def initialize_story(run: BerkeleyRunCapture) -> str:
    """How Initialize (ROS 2: load_parameters) ended, in a sentence."""
    method = INITIALIZE[run.ros]
    if not run.initialize_called:
        return f"{method} never ran: {first_line(run.message) or 'the node stopped first'}"
    if run.initialize_raised is not None:
        return f"{method} raised {run.initialize_raised}"
    result = run.initialize_result
    return f"{method} returned {result.show() if result else 'nothing'}"


def first_line(text: str) -> str:
    return text.strip().splitlines()[0] if text.strip() else ""
