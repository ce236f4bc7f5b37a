"""A node process stops cleanly (exit 0) when SIGINT's shutdown races a message take, and
the launcher escalates (SIGTERM, SIGKILL) for one that does not stop; its start-up objects
are frozen out of the garbage collector's full passes before it spins."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ros_helpers import ros_env

from spherical_vpc_ros.nodes.launcher import STACK_DUMP_WAIT_S, Graph

# A node whose callback raises as rclpy's take does when the context is torn down under it:
# with the shutdown under way (another thread, as SIGINT's handler) it is a clean stop;
# without one it is a real error and must not be swallowed.
PROGRAM = """
import sys, threading, time
import rclpy
from rclpy.node import Node
from spherical_vpc_ros.nodes.common import spin_node

SHUTDOWN = sys.argv[1] == "shutdown"

class Racing(Node):
    def __init__(self):
        super().__init__("racing")
        self.create_timer(0.05, self.tick)

    def tick(self):
        if SHUTDOWN:
            threading.Thread(target=lambda: (time.sleep(0.05), rclpy.try_shutdown())).start()
        raise RuntimeError("Unable to convert call argument '0' to Python object")

sys.exit(spin_node(Racing, []))
"""


@pytest.mark.parametrize(("mode", "expected"), [("shutdown", 0), ("error", 1)])
def test_an_error_during_shutdown_is_a_clean_stop_and_otherwise_not(mode, expected):
    result = subprocess.run(
        [sys.executable, "-c", PROGRAM, mode],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == expected, result.stderr[-2000:]
    if expected:
        assert "Unable to convert" in result.stderr


# A node whose first callback is busy for a while when SIGINT comes: the signal must stop
# the process through the context's shutdown, after the callback, never as a
# KeyboardInterrupt raised inside it (or inside rclpy's own code, as it once was in
# Task.__init__, whose half-built Task printed a traceback at exit).
BUSY = """
import sys, time
from rclpy.node import Node
from spherical_vpc_ros.nodes.common import spin_node

class Busy(Node):
    def __init__(self):
        super().__init__("busy")
        self.timer = self.create_timer(0.05, self.tick)

    def tick(self):
        self.timer.cancel()
        print("busy", flush=True)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            pass
        print("finished", flush=True)

sys.exit(spin_node(Busy, []))
"""


def test_sigint_stops_after_the_running_callback_not_inside_it():
    process = subprocess.Popen(
        [sys.executable, "-c", BUSY],
        env=ros_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        assert process.stdout.readline().strip() == "busy"
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err[-2000:]
    assert "finished" in out, err[-2000:]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-2000:]


# A node still being built when SIGINT comes: the context is shut down under it, and what
# it creates then fails — a clean stop (exit 0), not a refused configuration (exit 1).
BUILDING = """
import sys, time
from rclpy.node import Node
from spherical_vpc_ros.nodes.common import spin_node

class Building(Node):
    def __init__(self):
        super().__init__("building")
        print("building", flush=True)
        time.sleep(2.0)
        self.create_publisher(__import__("std_msgs.msg").msg.Header, "out", 1)
        self.create_timer(0.05, lambda: None)

sys.exit(spin_node(Building, []))
"""


def test_sigint_while_a_node_is_built_is_a_clean_stop():
    process = subprocess.Popen(
        [sys.executable, "-c", BUILDING],
        env=ros_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        assert process.stdout.readline().strip() == "building"
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err[-2000:]
    assert "cannot start" not in err, err[-2000:]


# A node that reports, from its first callback, what the collector sees: how many objects
# are frozen, and how long a full collection takes then.
FROZEN = """
import gc, json, time
import rclpy
from rclpy.node import Node
from spherical_vpc_ros.nodes.common import spin_node

class Probe(Node):
    def __init__(self):
        super().__init__("gc_probe")
        self.garbage = [[i] for i in range(200_000)]  # built at start, kept: frozen too
        self.create_timer(0.05, self.tick)

    def tick(self):
        began = time.perf_counter()
        gc.collect()
        full_ms = 1e3 * (time.perf_counter() - began)
        print(json.dumps({"frozen": gc.get_freeze_count(), "full_ms": full_ms}), flush=True)
        rclpy.try_shutdown()

spin_node(Probe, [])
"""


def test_start_up_objects_are_frozen_before_the_node_spins():
    result = subprocess.run(
        [sys.executable, "-c", FROZEN], env=ros_env(), capture_output=True, text=True, timeout=60
    )
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["frozen"] > 200_000  # the node's own objects among them
    unfrozen = subprocess.run(  # the oracle: the same collection with nothing frozen
        [
            sys.executable,
            "-c",
            "import gc, time, rclpy\nx = [[i] for i in range(200_000)]\n"
            "t = time.perf_counter(); gc.collect(); print(1e3 * (time.perf_counter() - t))",
        ],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert report["full_ms"] < 0.5 * float(unfrozen.stdout.strip())


# A process that ignores the first ``ignored`` stop signals (SIGINT, then SIGTERM) and
# exits 0 on the next; SIGUSR1 dumps its stacks (as spin_nodes registers).
STUBBORN = """
import faulthandler, signal, sys, time
faulthandler.register(signal.SIGUSR1, all_threads=True)
ignored = int(sys.argv[1])
seen = []
def on_stop(signum, frame):
    seen.append(signum)
    if len(seen) > ignored:
        sys.exit(0)
signal.signal(signal.SIGINT, on_stop)
signal.signal(signal.SIGTERM, on_stop)
print("ready", flush=True)
while True:
    time.sleep(0.01)
"""


def _started(tmp_path, ignored: int) -> tuple[Graph, Path]:
    graph = Graph([], tmp_path)
    log = tmp_path / "stubborn.log"
    with log.open("w") as out:
        graph.processes["stubborn"] = subprocess.Popen(
            [sys.executable, "-c", STUBBORN, str(ignored)], stdout=out, stderr=subprocess.STDOUT
        )
    deadline = time.monotonic() + 30.0
    while "ready" not in log.read_text():
        assert time.monotonic() < deadline
        time.sleep(0.02)
    return graph, log


@pytest.mark.parametrize(
    ("ignored", "code", "escalated"),
    [
        (0, 0, None),  # stops on SIGINT
        (1, 0, "SIGTERM"),  # missed SIGINT: SIGTERM after the grace stops it
        (2, -signal.SIGKILL, "SIGKILL"),  # ignores both: stacks asked for, then killed
    ],
)
def test_the_launcher_escalates_a_node_that_does_not_stop(tmp_path, ignored, code, escalated):
    """As ros2 launch: SIGINT, SIGTERM after sigterm_timeout_s, SIGKILL after
    sigkill_timeout_s — before it, SIGUSR1 for the stacks, which land in the node's log."""
    graph, log = _started(tmp_path, ignored)
    started = time.monotonic()
    codes = graph.stop(sigterm_timeout_s=1.0, sigkill_timeout_s=1.0)
    took = time.monotonic() - started
    assert codes == {"stubborn": code}
    assert graph.escalated.get("stubborn") == escalated
    assert took < 1.0 + 1.0 + STACK_DUMP_WAIT_S + 2.0
    if escalated == "SIGKILL":
        assert "most recent call first" in log.read_text()  # faulthandler's stack dump
