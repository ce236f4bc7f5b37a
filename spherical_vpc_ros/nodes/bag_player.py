"""Play a rosbag2 bag into a live ROS 2 graph (for machines without ``ros2 bag play``).

``python -m spherical_vpc_ros.bag.play BAG [--rate R] [--clock [HZ]] [--topics T …]
[--remap FROM:=TO …] [--delay S]``

Each topic is published, serialized as recorded (no deserialisation), with the QoS its
recorded publishers offered (``offered_qos_profiles``: reliability, durability, depth), so a
latched topic stays latched; messages keep their recorded spacing in time, divided by
``--rate``. With ``--clock`` the bag's time is published on ``/clock`` (at HZ, default 100)
for nodes running with ``use_sim_time`` — and a recorded ``/clock`` topic is not played.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader

from spherical_vpc_ros.bag.typestore import jazzy_typestore
from spherical_vpc_ros.nodes.common import message_class

RECORDED_QOS_DEFAULT_DEPTH = 10


@dataclass(frozen=True)
class PlayQos:
    """The publisher QoS a played topic gets (from the recorded offered profiles)."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = RECORDED_QOS_DEFAULT_DEPTH


def play_qos(profiles: list[Any]) -> PlayQos:
    """Like ``ros2 bag play``: the recorded publishers' policy when they agree, else the
    one every subscriber can match (reliable only if all were, volatile unless all were
    transient local)."""
    if not profiles:
        return PlayQos()
    names = [(_name(p.reliability), _name(p.durability), int(p.depth)) for p in profiles]
    reliable = all(r == "reliable" for r, _, _ in names)
    latched = all(d == "transient_local" for _, d, _ in names)
    depth = max(1, max(d for _, _, d in names))
    return PlayQos(reliable, latched, depth)


def _name(policy: Any) -> str:
    return str(getattr(policy, "name", policy)).lower()


def parse_remaps(entries: list[str]) -> dict[str, str]:
    """['/a:=/b', …] → {'/a': '/b'}; a clear error for a malformed entry."""
    remaps = {}
    for entry in entries:
        source, sep, target = entry.partition(":=")
        if not sep or not source or not target:
            raise ValueError(f"remap {entry!r}: expected FROM:=TO")
        remaps[source] = target
    return remaps


class BagPlayer:
    """Publishes a bag's messages with their recorded timing and QoS."""

    def __init__(
        self,
        node: Any,
        bag: Path,
        *,
        rate: float = 1.0,
        clock_hz: float | None = None,
        topics: list[str] | None = None,
        remaps: dict[str, str] | None = None,
    ) -> None:
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        if not rate > 0:
            raise ValueError(f"rate {rate}: must be > 0")
        self.node = node
        self.bag = Path(bag)
        self.rate = rate
        self.clock_hz = clock_hz
        self.remaps = remaps or {}
        self.counts: dict[str, int] = {}
        self._reader = Reader(self.bag)
        self._reader.open()
        connections = [
            c
            for c in self._reader.connections
            if (topics is None or c.topic in topics)
            and not (clock_hz is not None and c.topic == "/clock")
        ]
        by_topic: dict[str, list[Any]] = {}
        for connection in connections:
            by_topic.setdefault(connection.topic, []).append(connection)
        self._connections = connections
        self._publishers: dict[str, Any] = {}
        for topic, same in by_topic.items():
            profiles = [p for c in same for p in c.ext.offered_qos_profiles]
            qos = play_qos(profiles)
            profile = QoSProfile(
                depth=qos.depth,
                reliability=(
                    ReliabilityPolicy.RELIABLE if qos.reliable else ReliabilityPolicy.BEST_EFFORT
                ),
                durability=(
                    DurabilityPolicy.TRANSIENT_LOCAL
                    if qos.transient_local
                    else DurabilityPolicy.VOLATILE
                ),
            )
            cls = message_class(same[0].msgtype)
            self._publishers[topic] = node.create_publisher(
                cls, self.remaps.get(topic, topic), profile
            )
            self.counts[topic] = 0
        self._clock_pub = None
        if clock_hz is not None:
            from rosgraph_msgs.msg import Clock

            self._clock_pub = node.create_publisher(Clock, "/clock", 10)
        jazzy_typestore()  # (the bag is read raw; the store checks the types exist)

    def publishers(self) -> dict[str, Any]:
        """topic → rclpy publisher (e.g. to wait for subscribers)."""
        return dict(self._publishers)

    def play(self, spin: Any = None) -> int:
        """Publish everything; ``spin(timeout)`` is called while waiting (default: sleep).
        Returns the number of messages published."""
        import rclpy

        first: int | None = None
        wall_start = time.monotonic()
        next_clock = 0.0
        published = 0
        stream = self._reader.messages(connections=self._connections)
        for connection, timestamp, raw in stream:  # (rosbags merges in log-time order)
            if first is None:
                first = timestamp
            due = wall_start + (timestamp - first) * 1e-9 / self.rate
            while True:
                now = time.monotonic()
                if self._clock_pub is not None and now >= next_clock:
                    bag_ns = first + int((now - wall_start) * self.rate * 1e9)
                    self._publish_clock(min(bag_ns, timestamp))
                    next_clock = now + 1.0 / float(self.clock_hz or 100.0)
                wait = due - now
                if wait <= 0:
                    break
                step = min(wait, 1.0 / float(self.clock_hz or 100.0))
                if spin is not None:
                    spin(step)
                else:
                    time.sleep(step)
                if not rclpy.ok():
                    return published
            if self._clock_pub is not None:
                self._publish_clock(timestamp)
            self._publishers[connection.topic].publish(bytes(raw))
            self.counts[connection.topic] += 1
            published += 1
        return published

    def _publish_clock(self, nanoseconds: int) -> None:
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        assert self._clock_pub is not None
        stamp = Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)
        self._clock_pub.publish(Clock(clock=stamp))

    def close(self) -> None:
        """Close the bag."""
        self._reader.close()


def main(argv: list[str] | None = None) -> int:
    """Entry point (``svpc_play`` when installed)."""
    parser = argparse.ArgumentParser(
        prog="svpc_play",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("bag", type=Path)
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    parser.add_argument(
        "--clock", type=float, nargs="?", const=100.0, default=None, metavar="HZ",
        help="publish the bag's time on /clock (at HZ, default 100)",
    )  # fmt: skip
    parser.add_argument("--topics", nargs="*", default=None, help="only these topics")
    parser.add_argument("--remap", nargs="*", default=[], metavar="FROM:=TO")
    parser.add_argument(
        "--delay", type=float, default=1.0, help="wait this long (s) for discovery first"
    )
    args, ros_args = parser.parse_known_args(argv)
    try:
        remaps = parse_remaps(args.remap)
    except ValueError as error:
        parser.error(str(error))
    if not args.bag.exists():
        parser.error(f"bag {args.bag} does not exist")

    import rclpy

    rclpy.init(args=[sys.argv[0], *ros_args])  # not sys.argv: its remaps are ours
    node = rclpy.create_node("bag_player")
    code = 0
    try:
        player = BagPlayer(
            node, args.bag, rate=args.rate, clock_hz=args.clock, topics=args.topics, remaps=remaps
        )
        deadline = time.monotonic() + args.delay
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        count = player.play(lambda timeout: rclpy.spin_once(node, timeout_sec=timeout))
        for topic, n in sorted(player.counts.items()):
            print(f"{topic}: {n}")
        print(f"played {count} messages")
        player.close()
    except KeyboardInterrupt:
        code = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
