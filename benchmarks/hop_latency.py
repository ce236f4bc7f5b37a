"""The floor under the graph's latency: one small message through rclpy and DDS, per hop.

A source process publishes a std_msgs/Header stamped with the wall clock at 30 Hz; each
relay process republishes what it receives on the next topic at once, from its callback
(rclpy's single-threaded executor, as every node here); this process receives the last
topic and measures wall clock − stamp. Run with 0 relays (one hop) and with
``--relays`` relays (that many more hops): the difference over the relays is the cost of
one hop — what each of the graph's small-message links (detection → feature → command)
costs before any node does its own work. Same DDS profile and private domain as
``graph_latency.py``.

Run: ``.venv/bin/python benchmarks/hop_latency.py [--relays 3] [--messages 400]``.
Last line: ``hop_median_ms=<f> hop_p95_ms=<f> one_hop_median_ms=<f> one_hop_p95_ms=<f>``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import time

from spherical_vpc_ros.nodes.graph import local_dds_environment

DOMAIN = os.environ.setdefault("SVPC_HOP_DOMAIN", str(100 + os.getpid() % 50))
os.environ["ROS_DOMAIN_ID"] = DOMAIN
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
local_dds_environment(os.environ)  # the graph's FastDDS profile

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from spherical_vpc_ros.nodes.common import COMMAND_QOS  # noqa: E402

RATE_HZ = 30.0
WARM_UP = 30  # messages left out while discovery and caches settle


def _spin(node) -> None:
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException):
        executor.spin()


def run_source() -> None:
    rclpy.init()
    node = rclpy.create_node("hop_source")
    publisher = node.create_publisher(Header, "hop0", COMMAND_QOS)

    def tick() -> None:
        t = time.time()
        msg = Header(frame_id="hop")
        msg.stamp.sec, msg.stamp.nanosec = int(t), int((t % 1.0) * 1e9)
        publisher.publish(msg)

    node.create_timer(1.0 / RATE_HZ, tick)
    _spin(node)


def run_relay(index: int) -> None:
    rclpy.init()
    node = rclpy.create_node(f"hop_relay{index}")
    publisher = node.create_publisher(Header, f"hop{index + 1}", COMMAND_QOS)
    node.create_subscription(Header, f"hop{index}", publisher.publish, COMMAND_QOS)
    _spin(node)


def measure(relays: int, messages: int) -> np.ndarray:
    """Latencies (ms) of ``messages`` Headers through ``relays`` relay processes."""
    me = [sys.executable, __file__]
    processes = [subprocess.Popen([*me, "--relay", str(i)]) for i in range(relays)]
    processes.append(subprocess.Popen([*me, "--source"]))
    latencies: list[float] = []
    rclpy.init()
    try:
        node = rclpy.create_node("hop_sink")

        def on_header(msg: Header) -> None:
            latencies.append(time.time() - (msg.stamp.sec + 1e-9 * msg.stamp.nanosec))

        node.create_subscription(Header, f"hop{relays}", on_header, COMMAND_QOS)
        deadline = time.monotonic() + 60.0 + (messages + WARM_UP) / RATE_HZ
        while len(latencies) < messages + WARM_UP and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        rclpy.try_shutdown()
        for process in processes:
            process.send_signal(signal.SIGINT)  # rclpy's clean shutdown
        for process in processes:
            process.wait(timeout=10)
    if len(latencies) < messages + WARM_UP:
        raise SystemExit(f"only {len(latencies)} messages arrived through {relays} relays")
    return 1e3 * np.array(latencies[WARM_UP:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--relays", type=int, default=3)
    parser.add_argument("--messages", type=int, default=400)
    parser.add_argument("--source", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--relay", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.source:
        return run_source()
    if args.relay is not None:
        return run_relay(args.relay)
    one = measure(0, args.messages)
    many = measure(args.relays, args.messages)
    for hops, values in ((1, one), (1 + args.relays, many)):
        print(
            f"{hops} hop(s): median {np.median(values):.3f} ms, p95 "
            f"{np.percentile(values, 95):.3f} ms over {len(values)} messages",
            flush=True,
        )
    per_hop_median = (np.median(many) - np.median(one)) / args.relays
    per_hop_p95 = (np.percentile(many, 95) - np.percentile(one, 95)) / args.relays
    print(
        f"hop_median_ms={per_hop_median:.3f} hop_p95_ms={per_hop_p95:.3f} "
        f"one_hop_median_ms={np.median(one):.3f} one_hop_p95_ms={np.percentile(one, 95):.3f}"
    )


if __name__ == "__main__":
    main()
