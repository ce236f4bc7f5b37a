"""Rebuild a bag's ``metadata.yaml`` from its MCAP files, as ``ros2 bag reindex`` does.

``python -m spherical_vpc_ros.bag.reindex DIR``

Each ``*.mcap`` file of DIR is read as a stream up to its last complete record. A file
that was never finished (the recorder was killed: no summary, a truncated last chunk) is
rewritten as a complete MCAP file holding every message up to the last completed chunk;
the unfinished original is kept beside it as ``<file>.unfinished`` (never deleted). Then
``metadata.yaml`` is written from the files' schemas, channels and messages.
"""

from __future__ import annotations

import argparse
import re
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer as McapWriter

from spherical_vpc_ros.bag.writer import (
    LIBRARY,
    FileRecord,
    TopicRecord,
    bag_metadata,
    qos_profile,
)


@dataclass
class _Scan:
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    complete: bool = False  # the file ended with a footer (it was finished)


def _scan(path: Path) -> _Scan:
    """Every complete record of ``path``, stopping at the first that is cut short."""
    scan = _Scan()
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Schema):
                    scan.schemas[record.id] = record
                elif isinstance(record, Channel):
                    scan.channels[record.id] = record
                elif isinstance(record, Message):
                    scan.messages.append(record)
            scan.complete = True
        except (McapError, EOFError, ValueError, OSError, struct.error):
            pass  # the unfinished tail (a truncated chunk or record)
    if scan.complete:
        try:  # finished files must also have a readable summary
            with open(path, "rb") as stream:
                scan.complete = make_reader(stream).get_summary() is not None
        except (McapError, EOFError, ValueError, OSError, struct.error):
            scan.complete = False
    return scan


def _recover(path: Path, scan: _Scan) -> None:
    """Rewrite ``path`` as a finished MCAP file of ``scan``; keep the original beside it."""
    kept = path.with_name(path.name + ".unfinished")
    path.replace(kept)
    with open(path, "wb") as stream:
        writer = McapWriter(stream)
        writer.start(profile="ros2", library=LIBRARY)
        schema_ids = {
            s.id: writer.register_schema(s.name, s.encoding, s.data) for s in scan.schemas.values()
        }
        channel_ids = {
            c.id: writer.register_channel(
                c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), c.metadata
            )
            for c in scan.channels.values()
        }
        for m in scan.messages:
            if m.channel_id in channel_ids:
                writer.add_message(
                    channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence
                )
        writer.finish()


def _file_index(path: Path) -> int:
    match = re.search(r"_(\d+)\.mcap$", path.name)
    return int(match.group(1)) if match else 0


def reindex(directory: str | Path) -> dict[str, Any]:
    """Recover unfinished MCAP files of ``directory`` and rewrite its metadata.yaml."""
    directory = Path(directory)
    paths = sorted(directory.glob("*.mcap"), key=lambda p: (_file_index(p), p.name))
    if not paths:
        raise FileNotFoundError(f"{directory} holds no .mcap file")
    topics: dict[str, TopicRecord] = {}
    files: list[FileRecord] = []
    recovered: list[str] = []
    for path in paths:
        scan = _scan(path)
        stats = FileRecord(path)
        if not scan.complete:
            _recover(path, scan)
            recovered.append(path.name)
        for channel in scan.channels.values():
            if channel.topic not in topics:
                schema = scan.schemas.get(channel.schema_id)
                text = channel.metadata.get("offered_qos_profiles", "")
                qos = yaml.safe_load(text) if text else None
                topics[channel.topic] = TopicRecord(
                    channel.topic,
                    schema.name if schema is not None else "",
                    qos if isinstance(qos, list) else [qos_profile()],
                    channel.metadata.get("topic_type_hash", ""),
                )
        for message in scan.messages:
            owner = scan.channels.get(message.channel_id)
            if owner is None:
                continue
            topics[owner.topic].count += 1
            stats.count += 1
            t = message.log_time
            stats.start_ns = t if stats.start_ns is None else min(stats.start_ns, t)
            stats.end_ns = t if stats.end_ns is None else max(stats.end_ns, t)
        files.append(stats)
    metadata = bag_metadata(directory, files, topics.values())
    (directory / "metadata.yaml").write_text(yaml.safe_dump(metadata))
    return {
        "files": len(files),
        "recovered": recovered,
        "messages": sum(f.count for f in files),
    }


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("directory", type=Path)
    args = parser.parse_args(argv)
    try:
        result = reindex(args.directory)
    except FileNotFoundError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    recovered = ", ".join(result["recovered"]) or "none"
    print(f"{result['files']} file(s), {result['messages']} messages; recovered: {recovered}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
