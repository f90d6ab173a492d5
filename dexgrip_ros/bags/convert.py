"""``dexgrip bag filter``: a new bag with some of another's topics (``ros2 bag convert``'s job).

Every kept message is copied as recorded (the CDR bytes, log and publish times), every
kept topic with its type, schema text, type hash and offered QoS profiles, so the new
bag reads, replays and plots as the old one did, minus the topics left out. Used, for
example, to keep a sample bag small (the per-taxel streams are most of a recording).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from dexgrip_ros.bags.filters import TopicFilter
from dexgrip_ros.bags.reader import READ_ERRORS, open_bag
from dexgrip_ros.bags.writer import BagWriter
from dexgrip_ros.errors import UserError


def filter_bag(source: str | Path, output: str | Path, topics: Iterable[str] = (),
               exclude: Iterable[str] = (), compression: str = "zstd") -> dict[str, Any]:
    """Copy ``source``'s topics that pass the filter into the new bag ``output``.

    ``topics``: names or patterns to keep (empty: all); ``exclude``: names or patterns
    to leave out. UserError if nothing would be kept, or on a bad bag or output; a
    failure part-way (a damaged chunk) removes the output written so far.
    """
    keep = TopicFilter(topics, exclude, include_hidden=True)
    with open_bag(source) as bag:
        chosen = [t for t in sorted(bag.topics) if keep(t)]
        if not chosen:
            raise UserError(f"bag filter: no topic of '{source}' passes the filter (it has: "
                            f"{', '.join(sorted(bag.topics))})")
        writer = BagWriter(output, compression=compression)
        try:
            records = {}
            try:
                for schema, channel, msg in bag.reader.iter_messages(topics=chosen,
                                                                     log_time_order=True):
                    rec = records.get(channel.topic)
                    if rec is None:
                        rec = records[channel.topic] = writer.add_topic(
                            channel.topic, schema.name, bag.qos_profiles(channel.topic),
                            bag.type_hash(channel.topic),
                            definition=schema.data.decode("utf-8", "replace"))
                    writer.write(rec, msg.data, msg.log_time, msg.publish_time)
            except READ_ERRORS as exc:
                raise UserError(f"'{source}' is damaged ({exc}): try 'dexgrip bag "
                                "repair'") from None
            for t in chosen:                        # topics without messages stay listed
                if t not in records:
                    writer.add_topic(t, bag.topics[t], bag.qos_profiles(t), bag.type_hash(t))
        except BaseException:  # a damaged chunk, Ctrl-C: no half-written output is left
            writer.discard()
            raise
        meta = writer.close()
    return {"source": str(source), "output": str(output), "topics": chosen,
            "message_count": sum(r.message_count for r in writer.topics.values()),
            "metadata": meta}
