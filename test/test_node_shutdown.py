"""A node process stops cleanly (exit 0) when SIGINT's shutdown races a message take."""

from __future__ import annotations

import subprocess
import sys

import pytest
from ros_helpers import ros_env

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
