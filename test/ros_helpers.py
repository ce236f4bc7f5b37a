"""Helpers for node tests over real DDS: one node per process, a unique domain per run."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DOMAIN_ID = str(1 + os.getpid() % 200)


def ros_env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = DOMAIN_ID
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start_node(
    module: str, *ros_args: str, log: Path, program_args: tuple[str, ...] = ()
) -> subprocess.Popen:
    """Start ``python -m module [program_args] --ros-args …`` in its own process."""
    handle = open(log, "w", encoding="utf-8")  # noqa: SIM115 (closed with the process)
    return subprocess.Popen(
        [sys.executable, "-m", module, *program_args, "--ros-args", *ros_args],
        env=ros_env(),
        stdout=handle,
        stderr=subprocess.STDOUT,
    )


def stop_node(process: subprocess.Popen, timeout: float = 15.0) -> int:
    """SIGINT and wait; the exit code (killed → −9)."""
    import signal

    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        return process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


def spin_until(
    node, condition: Callable[[], bool], timeout: float, step: Callable[[], None] | None = None
) -> bool:
    """Spin ``node`` (and call ``step`` each turn) until ``condition`` or ``timeout``."""
    import rclpy

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if step is not None:
            step()
        rclpy.spin_once(node, timeout_sec=0.02)
        if condition():
            return True
    return False


def wait_for_subscribers(node, publishers: list, timeout: float = 20.0) -> bool:
    """Spin until every publisher in ``publishers`` is matched by at least one subscription.

    A test that feeds several topics into one node waits for this first: DDS discovery
    matches each topic on its own, so without it the first inputs can reach the node in
    any order (e.g. setpoints before any state), and what it answers depends on that race.
    """
    return spin_until(
        node, lambda: all(p.get_subscription_count() > 0 for p in publishers), timeout
    )


class Inbox:
    """Collects the messages of one topic (default QoS: the nodes' command profile)."""

    def __init__(self, node, msg_type, topic, qos=None):
        from spherical_vpc_ros.nodes.common import COMMAND_QOS

        self.messages: list = []
        self.sub = node.create_subscription(
            msg_type, topic, self.messages.append, COMMAND_QOS if qos is None else qos
        )


def set_parameters(node, target: str, parameters: list) -> list:
    """Call ``/<target>/set_parameters`` with rcl_interfaces Parameters; the results."""
    from rcl_interfaces.srv import SetParameters

    client = node.create_client(SetParameters, f"/{target}/set_parameters")
    assert client.wait_for_service(timeout_sec=20)
    # The service can be discovered before the client's response reader is matched, and a
    # response sent then is lost (seen once in a loaded run): ask again — setting the same
    # parameters twice gives the same results.
    for _ in range(3):
        future = client.call_async(SetParameters.Request(parameters=parameters))
        spin_until(node, future.done, 10)
        if future.done():
            break
        client.remove_pending_request(future)
    node.destroy_client(client)
    assert future.done(), f"/{target}/set_parameters did not answer in 3 × 10 s"
    return future.result().results
