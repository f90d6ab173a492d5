"""``dexgrip bag repair``: make a bag whose recording was cut short readable again.

A recorder killed with SIGKILL (or a full disk, a power cut) leaves an MCAP
file without summary, index or footer, and no ``metadata.yaml``. Every
complete chunk before the cut is intact: this reads the file sequentially up
to the first record that is incomplete or fails its CRC, and rewrites what it
read (schemas, channels with their QoS, messages) into a complete bag in the
same place: summary, chunk and message indexes, the ``rosbag2`` metadata record
and (for a bag directory) ``metadata.yaml``. A complete bag is rewritten unchanged in content.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from dexgrip_ros.bags import qos as qos_yaml
from dexgrip_ros.bags.reader import READ_ERRORS, check_magic, mcap_file
from dexgrip_ros.bags.writer import BagWriter, TopicRecord
from dexgrip_ros.errors import UserError


def repair(path: str | Path, compression: str = "zstd") -> dict[str, Any]:
    """Rewrite the bag at ``path`` from its readable records; returns what was kept."""
    source = mcap_file(path)
    check_magic(source)
    directory = source.parent
    if not os.access(directory, os.W_OK):
        raise UserError(f"bag directory '{directory}' is not writable")
    tmp = source.with_name(source.name + ".repair")
    # metadata.yaml belongs to a bag directory, not next to a lone .mcap file
    writer = BagWriter(directory, compression=compression, mcap_path=tmp, file_name=source.name,
                       metadata_file=Path(path).is_dir())
    schemas: dict[int, Schema] = {}
    topics: dict[int, TopicRecord] = {}
    stopped = None
    size = source.stat().st_size
    try:
        with open(source, "rb") as handle:
            try:
                for record in StreamReader(handle, validate_crcs=True).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        topics[record.id] = _add_channel(writer, record, schemas)
                    elif isinstance(record, Message) and record.channel_id in topics:
                        writer.write(topics[record.channel_id], record.data,
                                     record.log_time, record.publish_time)
            except READ_ERRORS as exc:
                stopped = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        meta = writer.close()
    except BaseException:
        writer.abort()
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, source)
    return {"path": str(path), "file": source.name, "original_bytes": size,
            "truncated": stopped is not None, "stopped_at": stopped,
            "message_count": meta["message_count"],
            "topics": {t["topic_metadata"]["name"]: t["message_count"]
                       for t in meta["topics_with_message_count"]}}


def _add_channel(writer: BagWriter, channel: Channel, schemas: dict[int, Schema]) -> TopicRecord:
    schema = schemas.get(channel.schema_id)
    type_name = schema.name if schema is not None else ""
    definition = schema.data.decode("utf-8", "replace") if schema is not None else ""
    try:
        profiles = qos_yaml.load(channel.metadata.get("offered_qos_profiles", ""))
    except UserError:
        profiles = []
    return writer.add_topic(channel.topic, type_name, profiles,
                            channel.metadata.get("topic_type_hash", ""), definition=definition)
