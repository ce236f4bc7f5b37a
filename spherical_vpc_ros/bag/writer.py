"""Write serialized ROS 2 messages to a rosbag2 directory with MCAP storage.

The layout is what ``ros2 bag record -s mcap`` produces: ``<dir>/metadata.yaml`` and
``<dir>/<dir name>_0.mcap``, with every connection's message definition (Jazzy typestore),
so ``ros2 bag info`` on a real install, rosbags and MCAP tools all open it.
"""

from __future__ import annotations

from pathlib import Path

from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer

from spherical_vpc_ros.bag.typestore import jazzy_typestore


class BagWriter:
    """Adds topics on first use and writes CDR bytes with nanosecond timestamps."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"bag {self.path} exists; choose a new output directory")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.typestore = jazzy_typestore()
        self._writer = Writer(self.path, version=8, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Register ``topic`` with type ``pkg/msg/Type`` (must be in the Jazzy typestore)."""
        if topic in self._connections:
            return
        if msgtype not in self.typestore.types:
            raise KeyError(f"message type {msgtype} is not in the Jazzy typestore")
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore
        )
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Write one serialized message."""
        self._writer.write(self._connections[topic], int(timestamp_ns), data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml (idempotent)."""
        if not self.closed:
            self._writer.close()
            self.closed = True
