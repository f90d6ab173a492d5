"""``dexgrip bag repair``: make a damaged bag, or one whose recording was cut short, readable.

A recorder killed with SIGKILL (or a full disk, a power cut) leaves an MCAP
file without summary, index or footer, and no ``metadata.yaml``; a bad disk or
a copy gone wrong leaves a chunk that fails its CRC or does not decompress.
Each chunk is read on its own and checked (CRC, decompression, its records):

- from the summary's chunk index, when the file has a summary whose CRC holds;
- else by scanning the records from the start; a record that does not parse
  (a damaged length, an unknown opcode) is skipped by resynchronising on the
  next record that parses as a chunk and passes its CRC.

Only the unreadable chunks are left out. What was read (schemas, channels
with their QoS, messages) is written into a complete bag in the same place:
summary, chunk and message indexes, the ``rosbag2`` metadata record and (for a
bag directory) ``metadata.yaml``. The original file is kept beside it as
``<file>.orig`` (never overwritten: a repair refuses while one exists). A bag
that is complete and undamaged (every record and CRC checks) is left untouched
(a bag directory missing only its ``metadata.yaml`` gets it back from the file's
``rosbag2`` record). A bag whose recorder is still
running (it holds an exclusive ``flock`` on the file) is refused.
"""

from __future__ import annotations

import fcntl
import io
import os
import shutil
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, MessageIndex, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.summary import Summary

from dexgrip_ros.bags import qos as qos_yaml
from dexgrip_ros.bags.reader import MAGIC, READ_ERRORS, check_magic, mcap_file
from dexgrip_ros.bags.writer import METADATA_FILE, BagWriter, TopicRecord, write_metadata_file
from dexgrip_ros.errors import UserError

ORIG_SUFFIX = ".orig"
_HEAD = 9                      # opcode (1) + record length (8)
_FOOTER = _HEAD + 20           # summary start (8), summary offset start (8), summary CRC (4)
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4  # start/end time, uncompressed size and CRC, compression length
_COMPRESSIONS = ("", "zstd", "lz4")
_MAX_UNCOMPRESSED = 1 << 32    # a chunk header claiming more is damaged
_SCAN_BLOCK = 1 << 20


def lock_exclusive(handle: io.IOBase, path: Path) -> None:
    """Take the non-blocking exclusive ``flock`` the recorder holds on its bag file.

    UserError (one line) when another process holds it: the bag is being recorded,
    and rewriting it now would lose what the recorder writes next.
    """
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise UserError(f"'{path}': bag is being recorded (its recorder holds the file's "
                        f"lock); stop the recorder first") from None
    except OSError as exc:
        raise UserError(f"cannot lock '{path}': {exc.strerror}") from None


@dataclass
class _Found:
    """What a read of the file found, besides the records it hands over."""

    unreadable_chunks: int = 0
    lost_messages: int = 0          # in unreadable chunks, from their message indexes
    exact: bool = True              # lost_messages counts every message that was lost
    cut_at: int | None = None       # byte offset where the file stops making sense
    expected: int | None = None     # the summary's message count, when it has one
    skipped_spans: int = 0          # stretches skipped by resynchronising


def repair(path: str | Path, compression: str = "zstd") -> dict[str, Any]:
    """Rewrite the bag at ``path`` from its readable chunks; returns what was kept."""
    source = mcap_file(path)
    check_magic(source)
    directory = source.parent
    is_dir = Path(path).is_dir()
    orig = source.with_name(source.name + ORIG_SUFFIX)
    size = source.stat().st_size
    try:
        handle = open(source, "rb")  # noqa: SIM115 (closed below; holds the lock)
    except OSError as exc:
        raise UserError(f"cannot read '{source}': {exc.strerror}") from None
    with handle:
        lock_exclusive(handle, source)
        intact = _intact(handle, size)
        wrote_metadata = False
        if intact and is_dir and not (directory / METADATA_FILE).is_file():
            # a recorder stopped between closing the file and writing metadata.yaml: the
            # file's own rosbag2 record is that metadata
            meta = _rosbag2_record(handle, source.name)
            if meta is not None:
                write_metadata_file(directory, meta)
                wrote_metadata = True
            intact = meta is not None
        if intact:
            from dexgrip_ros.bags.reader import info

            d = info(path)
            return {"path": str(path), "file": source.name, "original_bytes": size,
                    "repaired": False, "metadata_written": wrote_metadata,
                    "truncated": False, "stopped_at": None,
                    "message_count": d["message_count"], "expected_count": d["message_count"],
                    "exact": True, "unreadable_chunks": 0, "original": None,
                    "topics": {t["name"]: t["count"] for t in d["topics"]}}
        if orig.exists():
            raise UserError(f"'{orig}' exists (the original kept by an earlier repair): "
                            f"move it away first")
        if not os.access(directory, os.W_OK):
            raise UserError(f"bag directory '{directory}' is not writable")
        tmp = source.with_name(source.name + ".repair")
        # metadata.yaml belongs to a bag directory, not next to a lone .mcap file
        writer = BagWriter(directory, compression=compression, mcap_path=tmp,
                           file_name=source.name, metadata_file=False)
        found = _Found()
        try:
            topics: dict[int, TopicRecord] = {}
            schemas: dict[int, Schema] = {}
            for record in _records(handle, size, found):
                if isinstance(record, Schema):
                    schemas.setdefault(record.id, record)
                elif isinstance(record, Channel):
                    if record.id not in topics:
                        topics[record.id] = _add_channel(writer, record, schemas)
                elif isinstance(record, Message):
                    if record.channel_id in topics:
                        writer.write(topics[record.channel_id], record.data,
                                     record.log_time, record.publish_time)
                    else:                   # its channel was in an unreadable chunk
                        found.lost_messages += 1
            meta = writer.close()
        except BaseException:
            writer.abort()
            tmp.unlink(missing_ok=True)
            raise
        # keep the original under a second name first: the bag's name never goes missing
        try:
            os.link(source, orig)
        except FileExistsError:
            tmp.unlink(missing_ok=True)
            raise UserError(f"'{orig}' exists: move it away first") from None
        except OSError:          # no hard links on this file system
            shutil.copy2(source, orig)
        os.replace(tmp, source)
    if is_dir:
        write_metadata_file(directory, meta)
    kept = meta["message_count"]
    expected = found.expected if found.expected is not None else kept + found.lost_messages
    return {"path": str(path), "file": source.name, "original_bytes": size,
            "repaired": True, "truncated": found.cut_at is not None,
            "stopped_at": found.cut_at, "message_count": kept,
            "expected_count": max(expected, kept),
            "exact": found.expected is not None or found.exact,
            "unreadable_chunks": found.unreadable_chunks, "original": str(orig),
            "topics": {t["topic_metadata"]["name"]: t["message_count"]
                       for t in meta["topics_with_message_count"]}}


def describe(result: dict[str, Any]) -> str:
    """One line on what a repair did (``dexgrip bag repair``'s output)."""
    n, m = result["message_count"], result["expected_count"]
    if not result["repaired"]:
        return (f"nothing to repair (complete and undamaged: {n} messages on "
                f"{len(result['topics'])} topics); "
                + ("metadata.yaml, which was missing, written from the file's rosbag2 record"
                   if result.get("metadata_written") else "left untouched"))
    k = result["unreadable_chunks"]
    counts = (f"kept {n} of {m} messages" if result["exact"]
              else f"kept {n} of at least {m} messages" if m > n
              else f"kept {n} messages, an unknown number lost")
    state = (f"cut short at byte {result['stopped_at']}" if result["truncated"]
             else "damaged" if k else "damaged outside its chunks (index, summary)")
    return (f"{state}: {counts} ({k} chunk{'' if k == 1 else 's'} unreadable) on "
            f"{len(result['topics'])} topics; summary, index and metadata rewritten; "
            f"the original is kept as {result['original']}")


# -- checking ------------------------------------------------------------------------
def _rosbag2_record(handle: io.BufferedReader, file_name: str) -> dict[str, Any] | None:
    """The ``rosbag2`` metadata record of a sound file, if it describes this one file."""
    import yaml
    from mcap.reader import SeekingReader

    try:
        handle.seek(0)
        for record in SeekingReader(handle).iter_metadata():
            if record.name == "rosbag2":
                meta = yaml.safe_load(record.metadata.get("serialized_metadata", ""))
                if isinstance(meta, dict) and meta.get("relative_file_paths") == [file_name]:
                    return meta
    except (*READ_ERRORS, yaml.YAMLError):
        return None
    return None


def _intact(handle: io.BufferedReader, size: int) -> bool:
    """Every record parses, every CRC (chunks, data section, summary) holds, a footer ends it."""
    handle.seek(0)
    try:
        for _ in StreamReader(handle, validate_crcs=True).records:
            pass
        return _summary(handle, size) is not None
    except READ_ERRORS:
        return False


def _summary(handle: io.BufferedReader, size: int) -> Summary | None:
    """The summary, if the file ends in a footer and the summary's CRC holds; else None."""
    from mcap.reader import SeekingReader

    if size < len(MAGIC) * 2 + _FOOTER:
        return None
    handle.seek(size - len(MAGIC) - _FOOTER)
    tail = handle.read(_FOOTER + len(MAGIC))
    if tail[-len(MAGIC):] != MAGIC or tail[0] != Opcode.FOOTER:
        return None
    summary_start, _offsets, crc = struct.unpack("<QQI", tail[_HEAD:_FOOTER])
    if not len(MAGIC) <= summary_start < size - len(MAGIC) - _FOOTER:
        return None
    if crc != 0:
        handle.seek(summary_start)
        covered = handle.read(size - len(MAGIC) - 4 - summary_start)
        if zlib.crc32(covered) != crc:
            return None
    try:
        handle.seek(0)
        summary = SeekingReader(handle).get_summary()
    except READ_ERRORS:
        return None
    return summary


# -- reading ---------------------------------------------------------------------------
def _records(handle: io.BufferedReader, size: int, found: _Found) -> Iterator[Any]:
    """Schemas, channels and messages of every readable chunk (and outside chunks)."""
    summary = _summary(handle, size)
    if summary is not None:
        found.expected = (int(summary.statistics.message_count)
                          if summary.statistics is not None else None)
        yield from summary.schemas.values()   # the summary repeats them: a chunk that
        yield from summary.channels.values()  # held them may be the damaged one
        if summary.chunk_indexes:
            yield from _from_index(handle, size, summary, found)
            return
    found.expected = None
    yield from _scan(handle, size, found)


def _from_index(handle, size: int, summary: Summary, found: _Found) -> Iterator[Any]:
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        records = None
        if index.chunk_start_offset + index.chunk_length <= size:
            handle.seek(index.chunk_start_offset)
            records = _chunk_records(handle.read(index.chunk_length))
        if records is None:
            found.unreadable_chunks += 1
            continue
        yield from records


def _chunk_records(raw: bytes) -> list | None:
    """The records of the chunk record ``raw`` (opcode and length first), None if damaged."""
    if len(raw) < _HEAD or raw[0] != Opcode.CHUNK:
        return None
    (length,) = struct.unpack_from("<Q", raw, 1)
    if length != len(raw) - _HEAD:
        return None
    return _decode_chunk(raw[_HEAD:])


def _decode_chunk(body: bytes) -> list | None:
    if len(body) < _CHUNK_FIXED + 8:
        return None
    uncompressed_size = struct.unpack_from("<Q", body, 16)[0]
    (comp_len,) = struct.unpack_from("<I", body, 28)
    if uncompressed_size > _MAX_UNCOMPRESSED or comp_len > 4 \
            or len(body) < _CHUNK_FIXED + comp_len + 8 \
            or bytes(body[32:32 + comp_len]).decode("latin-1") not in _COMPRESSIONS:
        return None
    (data_len,) = struct.unpack_from("<Q", body, 32 + comp_len)
    if data_len != len(body) - (_CHUNK_FIXED + comp_len + 8):
        return None
    try:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
        return breakup_chunk(chunk, validate_crc=True)
    except READ_ERRORS:
        return None


def _parse(opcode: int, body: bytes):
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    if opcode == Opcode.MESSAGE_INDEX:
        return MessageIndex.read(stream)
    return None


def _scan(handle, size: int, found: _Found) -> Iterator[Any]:
    """Records in file order; a damaged stretch is skipped up to the next readable chunk."""
    pos = len(MAGIC)
    bad_chunk_at: int | None = None   # the unreadable chunk just passed (its indexes follow)
    while pos < size:
        record = None
        ok = pos + _HEAD <= size
        if ok:
            handle.seek(pos)
            opcode, length = struct.unpack("<BQ", handle.read(_HEAD))
            end = pos + _HEAD + length
            ok = Opcode.HEADER <= opcode <= Opcode.DATA_END and end <= size
        if ok and opcode == Opcode.FOOTER:
            return
        if ok:
            body = handle.read(length)
            if opcode == Opcode.CHUNK:
                records = _decode_chunk(body)
                if records is None:
                    found.unreadable_chunks += 1
                    bad_chunk_at = pos
                else:
                    bad_chunk_at = None
                    yield from records
                pos = end
                continue
            if opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.MESSAGE_INDEX):
                try:
                    record = _parse(opcode, body)
                except READ_ERRORS:
                    ok = False
        if not ok:
            # resynchronise on the next chunk; an unreadable chunk's own length may be
            # what is damaged, so look from inside it
            start = (bad_chunk_at if bad_chunk_at is not None else pos) + 1
            nxt = _next_chunk(handle, start, size)
            found.exact = False   # the messages of the stretch skipped are not counted
            if nxt is None:
                found.cut_at = pos
                return
            found.skipped_spans += 1
            bad_chunk_at = None
            pos = nxt
            continue
        if isinstance(record, MessageIndex):
            if bad_chunk_at is not None:
                found.lost_messages += len(record.records)
        else:
            bad_chunk_at = None
            if record is not None:
                yield record
        pos = end
    if pos >= size:
        found.cut_at = size   # no footer: the recording was cut short
        found.exact = False


def _next_chunk(handle, start: int, size: int) -> int | None:
    """Offset of the first record at or after ``start`` that reads as a whole, sound chunk."""
    off = start
    while off < size:
        handle.seek(off)
        block = handle.read(_SCAN_BLOCK)
        i = block.find(bytes([Opcode.CHUNK]))
        while i >= 0:
            q = off + i
            length = _chunk_length(handle, q, size)
            if length is not None:
                handle.seek(q)
                if _chunk_records(handle.read(_HEAD + length)) is not None:
                    return q
            i = block.find(bytes([Opcode.CHUNK]), i + 1)
        off += len(block)
    return None


def _chunk_length(handle, q: int, size: int) -> int | None:
    """The record length of a chunk at ``q`` if its header is consistent and fits the file."""
    handle.seek(q)
    head = handle.read(_HEAD + _CHUNK_FIXED + 4 + 8)
    if len(head) < _HEAD + _CHUNK_FIXED + 8 or head[0] != Opcode.CHUNK:
        return None
    (length,) = struct.unpack_from("<Q", head, 1)
    (comp_len,) = struct.unpack_from("<I", head, _HEAD + 28)
    if q + _HEAD + length > size or comp_len > 4 or len(head) < _HEAD + 32 + comp_len + 8:
        return None
    if head[_HEAD + 32:_HEAD + 32 + comp_len].decode("latin-1") not in _COMPRESSIONS:
        return None
    (data_len,) = struct.unpack_from("<Q", head, _HEAD + 32 + comp_len)
    return length if data_len == length - (_CHUNK_FIXED + comp_len + 8) else None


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
