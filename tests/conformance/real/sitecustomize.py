"""Loaded by every Python the conformance harness starts under Debian's ROS 1 (it is first on
their PYTHONPATH); it acts only in the node's own process, the script roslaunch started from the
package under test (CONFORMANCE_PACKAGE), and never changes a file of it.

In the node it does three things, before the script runs:

- seeds numpy's global generator with CONFORMANCE_SEED, as `occugrid run berkeley --seed` does
  before it imports the node, so random_downsample keeps the same rays on both sides;
- after each message a subscription of the node has handled (every callback of it returned or
  raised), sends the topic's name to the player's socket CONFORMANCE_ACK: the player waits for it
  before it publishes the next message, so that the node sees the bag in order, one message at a
  time, as the kit delivers it, and no scan is dropped by queue_size=1;
- on SIGUSR1 writes the `_map` of the node's OccupancyGrid2d to CONFORMANCE_DUMP (.npy), or
  CONFORMANCE_DUMP + ".none" when there is no such object.

Debian's own sitecustomize (apport's hook) is not needed by these processes.
"""

import contextlib
import gc
import os
import signal
import socket
import sys
import threading


def _in_node():
    package = os.environ.get("CONFORMANCE_PACKAGE")
    if not package or not sys.argv or not sys.argv[0]:
        return False
    script = os.path.realpath(sys.argv[0])
    return script.startswith(os.path.realpath(package) + os.sep)


def _lab_maps():
    import numpy  # noqa: PLC0415  # only the node's process imports numpy here

    found = []
    for obj in gc.get_objects():
        if type(obj).__name__ != "OccupancyGrid2d":
            continue
        grid = getattr(obj, "__dict__", {}).get("_map")
        if isinstance(grid, numpy.ndarray):
            found.append(grid)
    return found


def _dump(signum, frame):
    import numpy  # noqa: PLC0415  # as in _lab_maps

    path = os.environ["CONFORMANCE_DUMP"]
    maps = _lab_maps()
    if not maps:
        with open(path + ".none", "w") as f:
            f.write("no OccupancyGrid2d with a _map in the node\n")
        return
    # the latest object, as the kit takes the last lab object's map
    numpy.save(path + ".tmp.npy", numpy.asarray(maps[-1], dtype=numpy.float64))
    os.replace(path + ".tmp.npy", path)


def _install():
    import numpy  # noqa: PLC0415  # the other Pythons (roscore, roslaunch) never import it

    numpy.random.seed(int(os.environ.get("CONFORMANCE_SEED", "0")))
    signal.signal(signal.SIGUSR1, _dump)

    import rospy.topics  # noqa: PLC0415  # as numpy: in the node only

    ack_path = os.environ["CONFORMANCE_ACK"]
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    lock = threading.Lock()
    original = rospy.topics._SubscriberImpl.receive_callback

    def receive_callback(self, msgs, connection):
        try:
            original(self, msgs, connection)
        finally:
            with lock:
                for _ in msgs:
                    # when the player is gone nothing waits for the ack
                    with contextlib.suppress(OSError):
                        sock.sendto(self.resolved_name.encode(), ack_path)

    rospy.topics._SubscriberImpl.receive_callback = receive_callback


if _in_node():
    _install()
