"""Open a bag (directory or ``.mcap`` file), describe it, iterate its raw messages.

Every problem with the input is a :class:`UserError` with one line: a missing
path, a file that is not MCAP, a file cut short (no summary: run
``dexgrip bag repair``), a damaged chunk (it fails its CRC, does not decompress
or its records do not parse: every chunk read is checked; the command stops and
names ``dexgrip bag repair``, which keeps the other chunks), a topic filter
naming a topic the bag lacks, a type whose schema cannot be decoded.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import io
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.summary import Summary
from zstandard import ZstdError

from dexgrip_ros.bags import qos as qos_yaml
from dexgrip_ros.bags.writer import METADATA_FILE
from dexgrip_ros.errors import UserError

MAGIC = b"\x89MCAP0\r\n"
# what a damaged file raises inside the mcap reader: its own errors, struct and
# decoding errors, a length field too large for a read (OverflowError), a chunk
# that does not decompress (zstandard.ZstdError; lz4.frame raises RuntimeError, and
# MemoryError for a frame header claiming an absurd size)
READ_ERRORS = (McapError, struct.error, EOFError, ValueError, KeyError, IndexError,
               UnicodeDecodeError, OverflowError, ZstdError, RuntimeError, MemoryError)


def mcap_file(path: str | Path) -> Path:
    """The MCAP file of a bag given as its directory or as the file itself."""
    path = Path(path)
    if not path.exists():
        raise UserError(f"bag not found: '{path}'")
    if path.is_file():
        return path
    meta = path / METADATA_FILE
    if meta.is_file():
        try:
            doc = yaml.safe_load(meta.read_text(encoding="utf-8"))
            files = doc["rosbag2_bagfile_information"]["relative_file_paths"]
        except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError):
            raise UserError(f"'{meta}' is not rosbag2 metadata") from None
        if not (isinstance(files, list) and all(isinstance(f, str) and f for f in files)):
            raise UserError(f"'{meta}': relative_file_paths must be a list of file names, "
                            f"got {files!r:.80}")
        if len(files) != 1:
            raise UserError(f"bag '{path}' has {len(files)} files; one is supported")
        if (path / files[0]).is_file():
            return path / files[0]
    found = sorted(path.glob("*.mcap"))
    if len(found) != 1:
        raise UserError(f"'{path}' is not a bag: expected one .mcap file in it, "
                        f"found {len(found)}")
    return found[0]


def check_magic(path: Path) -> None:
    """UserError unless ``path`` starts with the MCAP magic."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(MAGIC))
    except OSError as exc:
        raise UserError(f"cannot read '{path}': {exc.strerror}") from None
    if head != MAGIC:
        raise UserError(f"'{path}' is not an MCAP file")


@dataclass
class Bag:
    """An open, complete bag: its file and the MCAP summary."""

    path: Path
    summary: Summary
    reader: SeekingReader
    stream: io.BufferedReader

    def close(self) -> None:
        self.stream.close()

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def topics(self) -> dict[str, str]:
        """Topic name → type name."""
        return {c.topic: self._type(c.schema_id) for c in self.summary.channels.values()}

    def _type(self, schema_id: int) -> str:
        schema = self.summary.schemas.get(schema_id)
        return schema.name if schema is not None else ""

    def type_hash(self, topic: str) -> str:
        """The recorded ``topic_type_hash`` (RIHS01_...) of a topic, '' if none was recorded."""
        for channel in self.summary.channels.values():
            if channel.topic == topic:
                return channel.metadata.get("topic_type_hash", "")
        raise UserError(f"topic '{topic}' is not in the bag")

    def qos_profiles(self, topic: str) -> list[dict[str, Any]]:
        for channel in self.summary.channels.values():
            if channel.topic == topic:
                return qos_yaml.load(channel.metadata.get("offered_qos_profiles", ""))
        raise UserError(f"topic '{topic}' is not in the bag")

    def select(self, topics: Iterable[str] | None) -> list[str] | None:
        """Validate a topic filter (names, leading '/' optional); None = every topic."""
        if topics is None:
            return None
        known = self.topics
        chosen = []
        for name in topics:
            full = name if name.startswith("/") else "/" + name
            if full not in known:
                raise UserError(f"topic '{name}' is not in the bag (it has: "
                                f"{', '.join(sorted(known))})")
            chosen.append(full)
        return chosen

    @property
    def start_ns(self) -> int:
        stats = self.summary.statistics
        return stats.message_start_time if stats and stats.message_count else 0

    @property
    def end_ns(self) -> int:
        stats = self.summary.statistics
        return stats.message_end_time if stats and stats.message_count else 0

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[tuple[str, int, int, bytes]]:
        """(topic, log_time_ns, publish_time_ns, cdr bytes) in log-time order.

        ``start_ns`` and ``end_ns``: log times, the end excluded.
        """
        chosen = self.select(topics)
        try:
            for _schema, channel, msg in self.reader.iter_messages(
                    topics=chosen, starting_at=start_ns, ending_before=end_ns,
                    log_time_order=True):
                yield channel.topic, msg.log_time, msg.publish_time, msg.data
        except READ_ERRORS as exc:
            raise UserError(f"'{self.path}' is damaged ({exc}): "
                            f"try 'dexgrip bag repair'") from None

    def decoded(self, topics: Iterable[str] | None = None
                ) -> Iterator[tuple[str, int, Any]]:
        """(topic, log_time_ns, message) decoded from the bag's own schemas (``mcap_ros2``)."""
        from mcap_ros2.decoder import DecoderFactory

        factory = DecoderFactory()
        decoders: dict[int, Any] = {}
        chosen = self.select(topics)
        try:
            for schema, channel, msg in self.reader.iter_messages(topics=chosen):
                decoder = decoders.get(channel.id)
                if decoder is None:
                    decoder = _decoder(factory, schema, channel)
                    decoders[channel.id] = decoder
                yield channel.topic, msg.log_time, decoder(msg.data)
        except READ_ERRORS as exc:
            raise UserError(f"'{self.path}' is damaged ({exc}): "
                            f"try 'dexgrip bag repair'") from None


def _decoder(factory, schema, channel):
    name = schema.name if schema is not None else "(no schema)"
    if schema is None or not schema.data:
        raise UserError(f"topic {channel.topic}: type {name} has no definition in the bag")
    try:
        # the vendored rosidl parser prints its complaint before raising: keep it off stderr
        with contextlib.redirect_stderr(io.StringIO()):
            decoder = factory.decoder_for(channel.message_encoding, schema)
    except Exception as exc:  # noqa: BLE001 - the parser's errors have no common base
        raise UserError(f"topic {channel.topic}: cannot decode type {name} "
                        f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
                        ) from None
    if decoder is None:
        raise UserError(f"topic {channel.topic}: no decoder for encoding "
                        f"'{channel.message_encoding}'")

    def decode(data: bytes):
        try:
            return decoder(data)
        except Exception as exc:  # noqa: BLE001 - a CDR underrun raises whatever it hits
            raise UserError(f"topic {channel.topic}: a message does not decode as {name} "
                            f"({type(exc).__name__})") from None
    return decode


def open_bag(path: str | Path) -> Bag:
    """Open a complete bag; UserError naming what is wrong otherwise."""
    file = mcap_file(path)
    check_magic(file)
    stream = open(file, "rb")  # noqa: SIM115 (Bag.close closes it)
    try:
        stream.seek(-len(MAGIC), io.SEEK_END)
        tail = stream.read(len(MAGIC))
        stream.seek(0)
        if tail != MAGIC:
            raise UserError(f"'{file}' is truncated (the recording did not finish): "
                            f"run 'dexgrip bag repair {Path(path)}'")
        # every chunk read is checked against its CRC: a damaged chunk that still
        # decompresses is an error, not garbage bytes handed on
        reader = SeekingReader(stream, validate_crcs=True)
        try:
            summary = reader.get_summary()
        except READ_ERRORS as exc:
            raise UserError(f"'{file}' has a damaged summary ({exc}): "
                            f"run 'dexgrip bag repair {Path(path)}'") from None
        if summary is None:
            raise UserError(f"'{file}' has no summary: run 'dexgrip bag repair {Path(path)}'")
    except BaseException:
        stream.close()
        raise
    return Bag(file, summary, reader, stream)


# -- info ---------------------------------------------------------------------------
def info(path: str | Path) -> dict[str, Any]:
    """What ``ros2 bag info`` shows, as a dict."""
    with open_bag(path) as bag:
        summary = bag.summary
        stats = summary.statistics
        counts = dict(stats.channel_message_counts) if stats else {}
        compressions = sorted({c.compression or "none" for c in summary.chunk_indexes})
        distro = ""
        try:
            records = list(bag.reader.iter_metadata())
        except READ_ERRORS:  # a damaged metadata record: the distro is unknown
            records = []
        for meta in records:
            if meta.name == "rosbag2":
                try:
                    distro = yaml.safe_load(meta.metadata.get("serialized_metadata", "")
                                            ).get("ros_distro", "")
                except (yaml.YAMLError, AttributeError):
                    distro = ""
        topics = []
        for channel in sorted(summary.channels.values(), key=lambda c: c.topic):
            topics.append({
                "name": channel.topic, "type": bag._type(channel.schema_id),
                "count": int(counts.get(channel.id, 0)),
                "serialization_format": channel.message_encoding,
                "offered_qos_profiles": qos_yaml.load(
                    channel.metadata.get("offered_qos_profiles", ""))})
        root = Path(path)
        files = [bag.path]
        # the bag's own files: not what else lies in its directory (a repair's .orig)
        size = sum(p.stat().st_size for p in files + [root / METADATA_FILE] if p.is_file())
        return {
            "path": str(root), "files": [f.name for f in files], "size_bytes": size,
            "storage_id": "mcap", "ros_distro": distro,
            "start_ns": bag.start_ns, "end_ns": bag.end_ns,
            "duration_s": (bag.end_ns - bag.start_ns) * 1e-9,
            "message_count": int(stats.message_count) if stats else 0,
            "chunk_count": len(summary.chunk_indexes), "compression": compressions,
            "compressed_bytes": sum(c.compressed_size for c in summary.chunk_indexes),
            "uncompressed_bytes": sum(c.uncompressed_size for c in summary.chunk_indexes),
            "topics": topics,
        }


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n} B"  # pragma: no cover


def _stamp(ns: int) -> str:
    t = dt.datetime.fromtimestamp(ns // 1_000_000_000, dt.UTC)
    return f"{t:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000:09d} ({ns // 1_000_000_000}." \
           f"{ns % 1_000_000_000:09d})"


def format_info(d: dict[str, Any]) -> str:
    """The layout of ``ros2 bag info``."""
    pad = " " * 19
    lines = [f"Files:             {', '.join(d['files'])}",
             f"Bag size:          {_size(d['size_bytes'])}",
             f"Storage id:        {d['storage_id']}",
             f"ROS Distro:        {d['ros_distro'] or 'unknown'}",
             f"Duration:          {d['duration_s']:.9f}s",
             f"Start:             {_stamp(d['start_ns'])}",
             f"End:               {_stamp(d['end_ns'])}",
             f"Messages:          {d['message_count']}",
             f"Compression:       {'/'.join(d['compression']) or 'none'} (MCAP chunks: "
             f"{d['chunk_count']}, {_size(d['uncompressed_bytes'])} -> "
             f"{_size(d['compressed_bytes'])})"]
    for i, t in enumerate(d["topics"]):
        head = "Topic information: " if i == 0 else pad
        lines.append(f"{head}Topic: {t['name']} | Type: {t['type']} | Count: {t['count']} | "
                     f"Serialization Format: {t['serialization_format']}")
    if not d["topics"]:
        lines.append("Topic information: ")
    return "\n".join(lines)
