"""Read a rosbag2 (MCAP or SQLite) bag into numpy series for summaries, plots and replay."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Reader

from spherical_vpc_ros.bag.typestore import jazzy_typestore
from spherical_vpc_ros.core.message_fields import stamp_seconds


def topic_counts(path: str | Path) -> dict[str, tuple[str, int]]:
    """topic → (message type, message count) from the bag's metadata."""
    with Reader(path) as reader:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}


def messages(path: str | Path, topics: list[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time ns, deserialized message) in log-time order."""
    typestore = jazzy_typestore()
    with Reader(path) as reader:
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection, timestamp, raw in reader.messages(connections=connections):
            yield connection.topic, timestamp, typestore.deserialize_cdr(raw, connection.msgtype)


def encounter_series(path: str | Path) -> dict[str, np.ndarray]:
    """Truth positions (ENU), object, J_OPT, modes and solve times from a demo bag."""
    truth, objects, costs, modes = [], [], [], []
    for topic, t_ns, msg in messages(
        path, ["/sim/truth", "/sim/object", "/vpc/cost", "/vpc/mode"]
    ):
        t = t_ns * 1e-9
        if topic == "/sim/truth":
            p = msg.pose.pose.position
            truth.append((stamp_seconds(msg.header.stamp), p.x, p.y, p.z))
        elif topic == "/sim/object":
            objects.append(
                (stamp_seconds(msg.header.stamp), msg.point.x, msg.point.y, msg.point.z)
            )
        elif topic == "/vpc/cost":
            costs.append((t, msg.data))
        else:
            modes.append((t, msg.data))
    return {
        "truth": np.array(truth).reshape(-1, 4),
        "object": np.array(objects).reshape(-1, 4),
        "cost": np.array(costs).reshape(-1, 2),
        "mode_times": np.array([m[0] for m in modes]),
        "modes": np.array([m[1] for m in modes]),
    }
