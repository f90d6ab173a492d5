"""Write a bag: a directory with one chunked, compressed MCAP file and ``metadata.yaml``.

The layout is rosbag2's (storage ``mcap``, metadata version 9), so ``ros2 bag``,
``rosbags``, Foxglove and PlotJuggler open it as their own:

- the MCAP header has profile ``ros2``; each topic is a channel with message
  encoding ``cdr`` and the metadata ``offered_qos_profiles`` (YAML) and
  ``topic_type_hash``; each type is a schema of encoding ``ros2msg`` holding
  the full concatenated definition (:mod:`.definitions`);
- closing the bag writes the ``rosbag2`` metadata record (key
  ``serialized_metadata``), the summary and index (by the ``mcap`` writer) and
  ``metadata.yaml`` next to the MCAP file.

While a :class:`BagWriter` is open it holds an exclusive ``flock`` on its MCAP
file, so a tool that rewrites a bag in place (``dexgrip bag repair``) can tell
the bag is being recorded and refuse (the recorder would go on writing to the
replaced file). A killed recorder's lock goes with its process.

Messages go into chunks of ``chunk_size`` bytes; :meth:`BagWriter.flush` closes
the chunk in progress and hands everything to the OS, so a writer killed
without closing loses at most what came after its last flush
(``dexgrip bag repair`` then rebuilds summary, index and metadata).
"""

from __future__ import annotations

import fcntl
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType, Writer

from dexgrip_ros import __version__
from dexgrip_ros.bags import qos as qos_yaml
from dexgrip_ros.bags.definitions import DefinitionNotFound, full_definition
from dexgrip_ros.errors import UserError

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_ID = "mcap"
PROFILE = "ros2"
ROS_DISTRO = "jazzy"
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}
DEFAULT_CHUNK_SIZE = 1024 * 1024
CHUNK_SIZE_MIN, CHUNK_SIZE_MAX = 1024, 1 << 30


@dataclass
class TopicRecord:
    """One recorded topic: its channel, what rosbag2 keeps about it, its count."""

    name: str
    type: str
    channel_id: int
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0


def bag_metadata(topics: list[TopicRecord], file_name: str, start_ns: int, end_ns: int,
                 ros_distro: str = ROS_DISTRO) -> dict[str, Any]:
    """rosbag2's ``BagMetadata`` (version 9) for one MCAP file, as a plain dict."""
    count = sum(t.message_count for t in topics)
    start = start_ns if count else 0
    duration = max(end_ns - start_ns, 0) if count else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_ID,
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type,
                                "serialization_format": t.serialization_format,
                                "offered_qos_profiles": t.offered_qos_profiles,
                                "type_description_hash": t.type_description_hash},
             "message_count": t.message_count} for t in topics],
        # chunk compression is inside the MCAP file: rosbag2 compresses nothing on top
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": {},
        "ros_distro": ros_distro,
    }


def dump_metadata(metadata: dict[str, Any]) -> str:
    return yaml.safe_dump(metadata, sort_keys=False, default_flow_style=False)


def write_metadata_file(directory: Path, metadata: dict[str, Any]) -> None:
    """``metadata.yaml`` of a bag directory, replaced atomically."""
    path = directory / METADATA_FILE
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(dump_metadata({"rosbag2_bagfile_information": metadata}), encoding="utf-8")
    os.replace(tmp, path)


def make_bag_directory(directory: Path) -> None:
    """Create an empty bag directory; UserError if it exists or cannot be made."""
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise UserError(f"output '{directory}' already exists (bags are never overwritten)")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create bag directory '{directory}': {exc.strerror}") from None
    if not os.access(directory, os.W_OK):
        raise UserError(f"bag directory '{directory}' is not writable")


class BagWriter:
    """Writes one bag. Not thread-safe: call it from one thread (the recorder's executor)."""

    def __init__(self, directory: str | os.PathLike, compression: str = "zstd",
                 chunk_size: int = DEFAULT_CHUNK_SIZE, mcap_path: Path | None = None,
                 file_name: str | None = None, metadata_file: bool = True) -> None:
        if compression not in COMPRESSIONS:
            raise UserError(f"compression must be one of {', '.join(COMPRESSIONS)}, "
                            f"got '{compression}'")
        if not (isinstance(chunk_size, int) and CHUNK_SIZE_MIN <= chunk_size <= CHUNK_SIZE_MAX):
            raise UserError(f"chunk size must be 1 KiB .. 1 GiB, got {chunk_size!r}")
        self.directory = Path(directory)
        #: whether this writer made its directory (:meth:`discard` then removes it)
        self.created_directory = False
        if mcap_path is None:  # a new bag (repair passes the file it rewrites into)
            self.created_directory = not self.directory.exists()
            make_bag_directory(self.directory)
            mcap_path = self.directory / f"{self.directory.resolve().name}_0.mcap"
        #: the MCAP file's name in metadata.yaml (repair writes a temporary file first)
        self.file_name = file_name or mcap_path.name
        self.mcap_path = mcap_path
        self.compression = compression
        self.metadata_file = metadata_file
        try:
            self._stream = open(mcap_path, "wb")  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise UserError(f"cannot write '{mcap_path}': {exc.strerror}") from None
        try:  # held until the file is closed: in-place rewriters (bag repair) refuse meanwhile
            fcntl.flock(self._stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            self._stream.close()
            why = "another process holds it" if isinstance(exc, BlockingIOError) else exc.strerror
            raise UserError(f"cannot lock '{mcap_path}': {why}") from None
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile=PROFILE, library=f"dexgrip {__version__}")
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, TopicRecord] = {}
        self._by_channel: dict[int, TopicRecord] = {}
        self.start_ns: int | None = None
        self.end_ns = 0
        self.closed = False

    # -- topics ---------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles: list[dict[str, Any]],
                  type_hash: str = "", definition: str | None = None) -> TopicRecord:
        """Register a topic (once); returns its record.

        ``definition`` defaults to the full text from the ament index; a type
        without one gets an empty schema (its messages are still recorded,
        readers cannot decode them).
        """
        if name in self.topics:
            return self.topics[name]
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            if definition is None:
                try:
                    definition = full_definition(type_name)
                except DefinitionNotFound:
                    definition = ""
            schema_id = self._writer.register_schema(type_name, "ros2msg",
                                                     definition.encode("utf-8"))
            self._schemas[type_name] = schema_id
        channel_id = self._writer.register_channel(
            name, "cdr", schema_id,
            {"offered_qos_profiles": qos_yaml.dump(offered_qos_profiles),
             "topic_type_hash": type_hash})
        record = TopicRecord(name, type_name, channel_id, list(offered_qos_profiles), type_hash)
        self.topics[name] = record
        self._by_channel[channel_id] = record
        return record

    # -- messages -------------------------------------------------------------------
    def write(self, topic: TopicRecord, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message of ``topic``."""
        self._writer.add_message(topic.channel_id, int(log_time_ns), bytes(data),
                                 int(log_time_ns if publish_time_ns is None else publish_time_ns))
        topic.message_count += 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = int(log_time_ns)
        self.end_ns = max(self.end_ns, int(log_time_ns))

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    def flush(self) -> None:
        """Close the chunk in progress and hand every byte so far to the OS."""
        if not self.closed:
            self._writer.flush()

    def metadata(self) -> dict[str, Any]:
        return bag_metadata(list(self.topics.values()), self.file_name, self.start_ns or 0,
                            self.end_ns)

    def abort(self) -> None:
        """Close the file as it is (no summary, no metadata.yaml)."""
        if not self.closed:
            self.closed = True
            try:
                self._stream.close()
            except OSError:      # the buffered tail could not be written (a full disk)
                pass

    def discard(self) -> None:
        """Abort and remove what this writer wrote.

        Its file, and its directory if it made it: a failed conversion leaves nothing
        that would make a re-run refuse.
        """
        self.abort()
        self.mcap_path.unlink(missing_ok=True)
        if self.created_directory:
            try:
                self.directory.rmdir()
            except OSError:      # something else was put in it meanwhile: left as it is
                pass

    def close(self) -> dict[str, Any]:
        """Write the ``rosbag2`` record, the summary and ``metadata.yaml``; returns the metadata."""
        if self.closed:
            return self.metadata()
        meta = self.metadata()
        self._writer.add_metadata("rosbag2", {"serialized_metadata": dump_metadata(meta)})
        self._writer.finish()
        self._stream.close()
        self.closed = True
        if self.metadata_file:
            write_metadata_file(self.directory, meta)
        return meta
