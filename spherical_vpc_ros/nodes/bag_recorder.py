"""``bag_recorder``: record topics to an MCAP rosbag2 bag (there is no ``ros2 bag`` here).

Subscribes to every topic it discovers (or the ``topics`` list), raw (serialized CDR, no
deserialisation), with a reliable, deep queue so nothing is dropped at the demo's rates;
latched topics are subscribed transient-local. Timestamps are the node clock at reception
(sim time under ``use_sim_time``). On shutdown the bag is closed cleanly (metadata.yaml).
Message counts per topic go to the log and ``/diagnostics``.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from spherical_vpc_ros.bag.writer import BagWriter
from spherical_vpc_ros.nodes.common import spin_node
from spherical_vpc_ros.nodes.params import ParamSpec, declare_parameters

SPECS = [
    ParamSpec("output", "runs/bag", "bag directory to create (must not exist)"),
    ParamSpec("topics", [""], "topics to record; [''] = every discovered topic"),
    ParamSpec(
        "typed_topics",
        [""],
        "'topic:pkg/msg/Type' entries subscribed at start-up, "
        "before any publisher exists (nothing early is missed)",
    ),
    ParamSpec("discovery_period_s", 0.2, "how often new topics are looked for", "s", 0.01, 10.0),
]
LATCHED = ("/vpc/mode", "/sim/done")


def message_class(type_name: str) -> Any:
    """'pkg/msg/Type' → the rclpy message class."""
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class BagRecorderNode(Node):
    """Records raw messages of discovered topics."""

    def __init__(self) -> None:
        super().__init__("bag_recorder")
        self._values = declare_parameters(self, SPECS)
        self.writer = BagWriter(str(self._values["output"]))
        wanted = [t for t in self._values["topics"] if t]
        self._wanted = set(wanted) if wanted else None
        self._recorded: dict[str, Any] = {}
        for entry in self._values["typed_topics"]:
            if entry:
                topic, _, type_name = entry.partition(":")
                self._record(topic, type_name)
        self.create_timer(float(self._values["discovery_period_s"]), self._discover)
        self.get_logger().info(f"recording to {self.writer.path}")

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or (self._wanted is not None and topic not in self._wanted):
                continue
            if topic in ("/parameter_events", "/rosout") and self._wanted is None:
                continue
            self._record(topic, types[0])

    def _record(self, topic: str, type_name: str) -> None:
        """Subscribe (raw) to ``topic`` and add it to the bag."""
        try:
            cls = message_class(type_name)
            self.writer.add_topic(topic, type_name)
        except (ImportError, AttributeError, KeyError, ValueError) as error:
            self.get_logger().warning(f"cannot record {topic}: {error}")
            self._recorded[topic] = None
            return
        latched = topic in LATCHED
        durability = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=durability)

        def record(data: bytes, recorded_topic: str = topic) -> None:
            self._write(recorded_topic, data)

        self._recorded[topic] = self.create_subscription(cls, topic, record, qos, raw=True)

    def _write(self, topic: str, data: bytes) -> None:
        self.writer.write(topic, self.get_clock().now().nanoseconds, data)

    def destroy_node(self) -> None:
        """Close the bag before the node goes."""
        self.writer.close()
        counts = ", ".join(f"{t}: {n}" for t, n in sorted(self.writer.counts.items()))
        self.get_logger().info(f"bag closed ({counts})")
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros bag_recorder``)."""
    sys.exit(spin_node(BagRecorderNode, args))


if __name__ == "__main__":
    main()
