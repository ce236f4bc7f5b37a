"""Write serialized ROS 2 messages to a rosbag2 bag with MCAP storage, as rosbag2 does.

The layout is what ``ros2 bag record -s mcap`` on Jazzy produces: ``<dir>/metadata.yaml``
(version 9, ``ros_distro: jazzy``, each topic's ``offered_qos_profiles``) and
``<dir>/<dir name>_<k>.mcap`` files (the ``ros2`` MCAP profile: ``ros2msg`` schemas from the
Jazzy type store, ``cdr`` messages, zstd-compressed chunks). Files are split by size or by
duration if asked. ``metadata.yaml`` is rewritten every ``metadata_period_s`` while
recording, so a recorder killed mid-run leaves a bag that lists what it had written;
:mod:`.reindex` rebuilds the metadata (and recovers an unfinished MCAP file) afterwards.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from spherical_vpc_ros.bag.typestore import jazzy_typestore

#: rmw's "infinite" duration as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}
METADATA_VERSION = 9
LIBRARY = "spherical_vpc_ros"


def qos_profile(
    *, reliable: bool = True, transient_local: bool = False, depth: int = 10
) -> dict[str, Any]:
    """One offered QoS profile in rosbag2's metadata form (version 9: policy names)."""
    return {
        "history": "keep_last",
        "depth": depth,
        "reliability": "reliable" if reliable else "best_effort",
        "durability": "transient_local" if transient_local else "volatile",
        "deadline": dict(INFINITE),
        "lifespan": dict(INFINITE),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


@dataclass
class TopicRecord:
    """A topic of the bag: what metadata.yaml says of it, and its MCAP ids in this file."""

    name: str
    msgtype: str
    qos: list[dict[str, Any]]
    type_hash: str
    count: int = 0
    schema_id: int = 0
    channel_id: int = 0  # in the current file


@dataclass
class FileRecord:
    """One MCAP file of the bag: its message time span and count."""

    path: Path
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0


class BagWriter:
    """Adds topics on first use and writes CDR bytes with nanosecond timestamps."""

    def __init__(
        self,
        path: str | Path,
        *,
        compression: str = "zstd",
        chunk_size: int = 1 << 20,
        max_bag_size: int = 0,
        max_bag_duration_s: float = 0.0,
        metadata_period_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(
                f"bag directory {self.path} exists: refusing to overwrite it; "
                "choose a new output directory"
            )
        if compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression {compression!r}: allowed 'zstd', 'lz4' or 'none'")
        self.path.mkdir(parents=True)
        self.typestore = jazzy_typestore()
        self._compression = {
            "zstd": CompressionType.ZSTD,
            "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE,
        }[compression]
        self._chunk_size = int(chunk_size)
        self._max_size = int(max_bag_size)
        self._max_duration_ns = int(max_bag_duration_s * 1e9)
        self._metadata_period = float(metadata_period_s)
        self._topics: dict[str, TopicRecord] = {}
        self._files: list[FileRecord] = []
        self._stream: IO[bytes] | None = None
        self._mcap: McapWriter | None = None
        self._last_metadata = time.monotonic()
        self.closed = False
        self._open_file()
        self.write_metadata()  # a bag from the start: killed at once, it still lists its file

    # ---------------------------------------------------------------- public
    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {name: topic.count for name, topic in self._topics.items()}

    def add_topic(
        self, topic: str, msgtype: str, qos_profiles: list[dict[str, Any]] | None = None
    ) -> None:
        """Register ``topic`` with type ``pkg/msg/Type`` (must be in the Jazzy typestore)
        and the QoS profiles its publishers offered (default: one reliable, volatile)."""
        if topic in self._topics:
            return
        if msgtype not in self.typestore.types:
            raise KeyError(f"message type {msgtype} is not in the Jazzy typestore")
        entry = TopicRecord(
            topic,
            msgtype,
            list(qos_profiles) if qos_profiles else [qos_profile()],
            self.typestore.hash_rihs01(msgtype),
        )
        self._topics[topic] = entry
        self._register(entry)

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Write one serialized message (log time = publish time = ``timestamp_ns``)."""
        entry = self._topics[topic]
        current = self._files[-1]
        if self._split_due(current, int(timestamp_ns)):
            self._next_file()
            current = self._files[-1]
        assert self._mcap is not None
        t = int(timestamp_ns)
        self._mcap.add_message(entry.channel_id, t, bytes(data), t, sequence=entry.count)
        entry.count += 1
        current.count += 1
        current.start_ns = t if current.start_ns is None else min(current.start_ns, t)
        current.end_ns = t if current.end_ns is None else max(current.end_ns, t)
        if time.monotonic() - self._last_metadata >= self._metadata_period:
            self.write_metadata()

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml (idempotent)."""
        if self.closed:
            return
        self._close_file()
        self.write_metadata()
        self.closed = True

    def write_metadata(self) -> None:
        """(Re)write metadata.yaml from what has been written so far (atomically)."""
        self._last_metadata = time.monotonic()
        text = yaml.safe_dump(bag_metadata(self.path, self._files, self._topics.values()))
        partial = self.path / "metadata.yaml.partial"
        partial.write_text(text)
        partial.replace(self.path / "metadata.yaml")

    # ---------------------------------------------------------------- files
    def _split_due(self, current: FileRecord, t_ns: int) -> bool:
        if current.count == 0:
            return False
        if self._max_size and self._stream is not None and self._stream.tell() >= self._max_size:
            return True
        start = current.start_ns
        return bool(
            self._max_duration_ns and start is not None and t_ns - start >= self._max_duration_ns
        )

    def _open_file(self) -> None:
        path = self.path / f"{self.path.name}_{len(self._files)}.mcap"
        self._stream = open(path, "wb")  # noqa: SIM115 (closed in _close_file)
        self._mcap = McapWriter(
            self._stream, chunk_size=self._chunk_size, compression=self._compression
        )
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._files.append(FileRecord(path))
        for entry in self._topics.values():
            self._register(entry)

    def _close_file(self) -> None:
        if self._mcap is not None and self._stream is not None:
            self._mcap.finish()
            self._stream.close()
        self._mcap = self._stream = None

    def _next_file(self) -> None:
        self._close_file()
        self._open_file()
        self.write_metadata()

    def _register(self, entry: TopicRecord) -> None:
        assert self._mcap is not None
        text, _ = self.typestore.generate_msgdef(entry.msgtype, ros_version=2)
        entry.schema_id = self._mcap.register_schema(entry.msgtype, "ros2msg", text.encode())
        entry.channel_id = self._mcap.register_channel(
            entry.name,
            "cdr",
            entry.schema_id,
            {
                "offered_qos_profiles": yaml.safe_dump(entry.qos).rstrip("\n"),
                "topic_type_hash": entry.type_hash,
            },
        )


def bag_metadata(
    directory: Path, files: list[FileRecord], topics: Iterable[TopicRecord]
) -> dict[str, Any]:
    """rosbag2's metadata.yaml content for ``files`` and ``topics``."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    end = max(ends) if ends else start
    return {
        "rosbag2_bagfile_information": {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": end - start},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(f.count for f in files),
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": t.qos,
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": t.count,
                }
                for t in topics
            ],
            "compression_format": "",  # (chunks are compressed inside MCAP, not by rosbag2)
            "compression_mode": "",
            "relative_file_paths": [f.path.name for f in files],
            "files": [
                {
                    "path": f.path.name,
                    "starting_time": {"nanoseconds_since_epoch": f.start_ns or start},
                    "duration": {"nanoseconds": (f.end_ns or start) - (f.start_ns or start)},
                    "message_count": f.count,
                }
                for f in files
            ],
            "custom_data": {},
            "ros_distro": "jazzy",
        }
    }
