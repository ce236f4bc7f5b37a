"""``bag_recorder``: record topics to an MCAP rosbag2 bag (there is no ``ros2 bag`` here).

Subscribes to every topic it discovers (or the ``topics`` list), raw (serialized CDR, no
deserialisation), with a QoS adapted to the topic's publishers as ``ros2 bag record`` does:
best effort if any publisher is best effort (a reliable subscription would match none of
them), transient local (latched) if every publisher is, reliable and volatile otherwise; a
deep queue so nothing is dropped at the demo's rates. Topics of ``typed_topics`` are
subscribed at start-up, before their publishers exist, and re-subscribed once the
publishers show a QoS that needs it (a latched message delivered twice is written once).
The publishers' offered QoS profiles go to the bag (``ros2 bag play`` republishes with
them). Timestamps are the node clock at reception (sim time under ``use_sim_time``).
Chunks are zstd-compressed; files split by ``max_bag_size`` / ``max_bag_duration_s``;
``metadata.yaml`` is kept current while recording; an existing ``output`` is refused.
Message counts per topic go to the log and ``/diagnostics``.
"""

from __future__ import annotations

import hashlib
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from spherical_vpc_ros.bag.writer import INFINITE, BagWriter
from spherical_vpc_ros.nodes.common import (
    COMMAND_QOS,
    NodeWithoutPublisherEvents,
    diagnostic_array,
    diagnostics_timer,
    guarded,
    log_startup,
    message_class,
    spin_node,
    unknown_parameters,
)
from spherical_vpc_ros.nodes.params import ParamSpec, declare_parameters

SPECS = [
    ParamSpec("output", "runs/bag", "bag directory to create (refused if it exists)"),
    ParamSpec("topics", [""], "topics to record; [''] = every discovered topic"),
    ParamSpec(
        "typed_topics",
        [""],
        "'topic:pkg/msg/Type' entries subscribed at start-up, "
        "before any publisher exists (nothing early is missed)",
    ),
    ParamSpec("discovery_period_s", 0.2, "how often new topics are looked for", "s", 0.01, 10.0),
    ParamSpec("compression", "zstd", "MCAP chunk compression: 'zstd', 'lz4' or 'none'"),
    ParamSpec("max_bag_size", 0, "split into a new file at this size (0: never)", "B", 0, 2**62),
    ParamSpec(
        "max_bag_duration_s",
        0.0,
        "split into a new file after this long (0: never)",
        "s",
        0.0,
        1e9,
    ),
    ParamSpec(
        "metadata_period_s",
        1.0,
        "metadata.yaml rewritten this often while recording",
        "s",
        0.05,
        3600.0,
    ),
]
RECORD_DEPTH = 1000
#: Messages remembered per topic, to drop their re-delivery after a latched re-subscription.
LATCHED_MEMORY = 16
REDELIVERY_WINDOW_S = 2.0


def adapted_qos(publishers: list[Any]) -> tuple[bool, bool]:
    """(reliable, transient_local) for a subscription matching every publisher in
    ``publishers`` (rclpy TopicEndpointInfo); reliable and volatile when none is known."""
    if not publishers:
        return True, False
    profiles = [p.qos_profile for p in publishers]
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in profiles)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in profiles)
    return reliable, latched


def offered_profiles(publishers: list[Any]) -> list[dict[str, Any]]:
    """The publishers' QoS in rosbag2's metadata form."""
    out = []
    for info in publishers:
        q = info.qos_profile
        out.append(
            {
                "history": "keep_all" if q.history.name.lower() == "keep_all" else "keep_last",
                "depth": int(q.depth),
                "reliability": _policy_name(q.reliability),
                "durability": _policy_name(q.durability),
                "deadline": _duration(q.deadline),
                "lifespan": _duration(q.lifespan),
                "liveliness": _policy_name(q.liveliness),
                "liveliness_lease_duration": _duration(q.liveliness_lease_duration),
                "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions),
            }
        )
    return out


def _policy_name(policy: Any) -> str:
    return str(policy.name).lower()


def _duration(duration: Any) -> dict[str, int]:
    nanoseconds = int(duration.nanoseconds)
    if nanoseconds <= 0 or nanoseconds >= 2**63 - 1:
        return dict(INFINITE)  # unspecified or infinite: rosbag2 writes rmw's infinite
    return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}


@dataclass
class _Recording:
    type_name: str
    subscription: Any = None
    qos: tuple[bool, bool] | None = None  # (reliable, transient_local) subscribed with
    informed: bool = False  # chosen from publisher information
    recent: deque[bytes] = field(default_factory=lambda: deque(maxlen=LATCHED_MEMORY))
    redelivered: set[bytes] = field(default_factory=set)  # may arrive once more
    redelivery_until: float = 0.0  # (steady clock) after a latched re-subscription


class BagRecorderNode(NodeWithoutPublisherEvents):
    """Records raw messages of discovered topics."""

    def __init__(self) -> None:
        super().__init__("bag_recorder")
        self._values = declare_parameters(self, SPECS)
        self.writer = BagWriter(
            str(self._values["output"]),
            compression=str(self._values["compression"]),
            max_bag_size=int(self._values["max_bag_size"]),
            max_bag_duration_s=float(self._values["max_bag_duration_s"]),
            metadata_period_s=float(self._values["metadata_period_s"]),
        )
        wanted = [t for t in self._values["topics"] if t]
        self._wanted = set(wanted) if wanted else None
        self._recorded: dict[str, _Recording | None] = {}
        self.counters = {"resubscribed": 0, "duplicates_dropped": 0, "unrecordable": 0}
        for entry in self._values["typed_topics"]:
            if entry:
                topic, _, type_name = entry.partition(":")
                self._record(topic, type_name)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        self.create_timer(
            float(self._values["discovery_period_s"]), guarded(self, self._discover, self.counters)
        )
        diagnostics_timer(self, self._publish_diagnostics, self.counters)
        unknown_parameters(self)
        log_startup(self, f"recording to {self.writer.path}")

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if self._wanted is not None and topic not in self._wanted:
                continue
            if topic in ("/parameter_events", "/rosout") and self._wanted is None:
                continue
            if topic not in self._recorded:
                self._record(topic, types[0])
                continue
            recording = self._recorded[topic]
            if recording is not None and not recording.informed:
                self._adapt(topic, recording)

    def _record(self, topic: str, type_name: str) -> None:
        """Subscribe (raw) to ``topic`` with its publishers' QoS; it joins the bag with its
        first message, when the publishers' offered QoS is known too."""
        try:
            message_class(type_name)
            if type_name not in self.writer.typestore.types:
                raise KeyError(f"message type {type_name} is not in the Jazzy typestore")
        except (ImportError, AttributeError, KeyError, ValueError) as error:
            self.get_logger().warning(f"cannot record {topic}: {error}")
            self.counters["unrecordable"] += 1
            self._recorded[topic] = None
            return
        publishers = self.get_publishers_info_by_topic(topic)
        recording = _Recording(type_name, informed=bool(publishers))
        self._recorded[topic] = recording
        self._subscribe(topic, recording, adapted_qos(publishers))

    def _adapt(self, topic: str, recording: _Recording) -> None:
        """Publishers have appeared for a topic subscribed blind: match their QoS."""
        publishers = self.get_publishers_info_by_topic(topic)
        if not publishers:
            return
        recording.informed = True
        qos = adapted_qos(publishers)
        if qos != recording.qos:
            self.counters["resubscribed"] += 1
            self.destroy_subscription(recording.subscription)
            if qos[1]:  # transient local: the publishers deliver their history again
                recording.redelivered = set(recording.recent)
                recording.redelivery_until = time.monotonic() + REDELIVERY_WINDOW_S
            self._subscribe(topic, recording, qos)

    def _subscribe(self, topic: str, recording: _Recording, qos: tuple[bool, bool]) -> None:
        reliable, latched = qos
        profile = QoSProfile(
            depth=RECORD_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        recording.qos = qos
        cls = message_class(recording.type_name)

        def record(data: bytes, recorded_topic: str = topic) -> None:
            self._write(recorded_topic, data)

        recording.subscription = self.create_subscription(cls, topic, record, profile, raw=True)

    def _write(self, topic: str, data: bytes) -> None:
        recording = self._recorded.get(topic)
        if recording is not None:
            # Digests matter only while a latched re-subscription may still come (the topic
            # was subscribed blind) or its re-delivery is due: not on every image.
            redelivery = bool(recording.redelivered) and (
                time.monotonic() <= recording.redelivery_until
            )
            if not recording.informed or redelivery:
                digest = hashlib.blake2b(data, digest_size=16).digest()
                if redelivery and digest in recording.redelivered:
                    # recorded before the re-subscription, delivered again from the history
                    recording.redelivered.discard(digest)
                    self.counters["duplicates_dropped"] += 1
                    return
                recording.recent.append(digest)
            if topic not in self.writer.counts:  # its first message: publishers are known
                profiles = offered_profiles(self.get_publishers_info_by_topic(topic))
                self.writer.add_topic(topic, recording.type_name, profiles or None)
        self.writer.write(topic, self.get_clock().now().nanoseconds, data)

    def _publish_diagnostics(self) -> None:
        bad = self.counters["callback_errors"] + self.counters["unrecordable"]
        level = DiagnosticStatus.OK if bad == 0 else DiagnosticStatus.WARN
        values = {**self.counters, "messages": sum(self.writer.counts.values())}
        values.update({f"count {t}": n for t, n in sorted(self.writer.counts.items())})
        self._diagnostics.publish(
            diagnostic_array(self, "recorder", level, str(self.writer.path), values)
        )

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
