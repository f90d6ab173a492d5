"""``dexgrip replay``: republish a bag's raw messages with their original timing and QoS.

Each topic gets a publisher of its recorded type offering the QoS its
publishers offered when it was recorded (reliability, durability, deadline,
lifespan, liveliness; keep-last ``depth``), and every message goes out as the
CDR bytes that were recorded, at ``log time / rate`` after the start. With
``clock`` a ``/clock`` (rosgraph_msgs/Clock) carries the bag's time, so nodes
with ``use_sim_time`` follow the replay; the bag's own ``/clock``, if
recorded, is then not replayed (there would be two clocks). ``remap`` takes
ROS remapping rules (``/tactile/thumb/taxels:=/other/taxels``) to replay a
topic under another name.

The timing schedule (:func:`schedule`) is plain Python; only :func:`replay`
touches rclpy.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from dexgrip_ros.bags.reader import open_bag
from dexgrip_ros.errors import UserError

CLOCK_TOPIC = "/clock"


#: --rate bounds: beyond them the schedule's times leave what a sleep or a stamp holds
RATE_MIN, RATE_MAX = 1e-3, 1e3
#: --start / --duration bound (s): a bag's log times are nanoseconds in 64 bits
TIME_MAX_S = 1e9
#: --wait-for-subscribers / --delay bound (s)
WAIT_MAX_S = 3600.0


def check_options(rate: float, start_s: float, duration_s: float | None, clock_hz: float,
                  wait_for_subscribers_s: float = 0.0, delay_s: float = 0.0) -> None:
    """UserError naming the option unless every value is finite and in range."""
    if not (math.isfinite(rate) and RATE_MIN <= rate <= RATE_MAX):
        raise UserError(f"--rate must be in [{RATE_MIN:g}, {RATE_MAX:g}], got {rate:g}")
    if not (math.isfinite(start_s) and 0 <= start_s <= TIME_MAX_S):
        raise UserError(f"--start must be in [0, {TIME_MAX_S:g}] s, got {start_s:g}")
    if duration_s is not None and not (math.isfinite(duration_s)
                                       and 0 < duration_s <= TIME_MAX_S):
        raise UserError(f"--duration must be in (0, {TIME_MAX_S:g}] s, got {duration_s:g}")
    if not (math.isfinite(clock_hz) and 0 < clock_hz <= 10000):
        raise UserError(f"--clock-hz must be in (0, 10000], got {clock_hz:g}")
    if not (math.isfinite(wait_for_subscribers_s) and 0 <= wait_for_subscribers_s <= WAIT_MAX_S):
        raise UserError(f"--wait-for-subscribers must be in [0, {WAIT_MAX_S:g}] s, "
                        f"got {wait_for_subscribers_s:g}")
    if not (math.isfinite(delay_s) and 0 <= delay_s <= WAIT_MAX_S):
        raise UserError(f"--delay must be in [0, {WAIT_MAX_S:g}] s, got {delay_s:g}")


def check_remap(rule: str) -> None:
    """UserError unless ``rule`` is ``FROM:=TO`` with two valid topic names.

    ``FROM`` may carry a node-name prefix (``node:FROM``), as in ROS remapping rules.
    """
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_topic_name import validate_topic_name

    parts = rule.split(":=")
    if len(parts) != 2 or not parts[0] or not parts[1]:
        raise UserError(f"--remap expects FROM:=TO, got '{rule}'")
    source = parts[0].split(":", 1)[-1]
    for name in (source, parts[1]):
        try:
            validate_topic_name(name)
        except InvalidTopicNameException as exc:
            why = str(exc).splitlines()[0].removeprefix("Invalid topic name: ").rstrip(":")
            raise UserError(f"--remap '{rule}': '{name}' is not a topic name ({why})") from None


def window(bag_start_ns: int, bag_end_ns: int, start_s: float,
           duration_s: float | None) -> tuple[int, int]:
    """[first, last] log time (ns) to replay; UserError when it lies past the bag's end."""
    first = bag_start_ns + int(round(start_s * 1e9))
    if first > bag_end_ns:
        raise UserError(f"--start {start_s:g} s is past the bag's end "
                        f"({(bag_end_ns - bag_start_ns) * 1e-9:.3f} s)")
    last = bag_end_ns if duration_s is None else min(bag_end_ns,
                                                     first + int(round(duration_s * 1e9)))
    return first, last


def schedule(log_times_ns: Iterable[int], first_ns: int, rate: float) -> list[float]:
    """Seconds after the replay starts at which each message is due."""
    return [(t - first_ns) * 1e-9 / rate for t in log_times_ns]


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Keep what C code writes on file descriptor 2 off the terminal.

    It is written out afterwards unless an exception was raised (the caller's
    one-line error then says what went wrong).
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        failed = True
        try:
            yield
            failed = False
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if not failed:
                tmp.seek(0)
                sys.stderr.write(tmp.read().decode("utf-8", "replace"))


def replay(bag_path: str | Path, rate: float = 1.0, clock: bool = False,
           topics: list[str] | None = None, loop: bool = False, start_s: float = 0.0,
           duration_s: float | None = None, wait_for_subscribers_s: float = 0.0,
           clock_hz: float = 100.0, depth: int = 1000, progress: bool = True,
           remap: list[str] | None = None, delay_s: float = 0.0) -> dict[str, Any]:
    """Replay a bag (once, or until interrupted with ``loop``); returns counts per topic."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.context import Context
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock

    from dexgrip_ros.bags.ros import message_class, writer_qos
    from dexgrip_ros.cliutil import progress as progress_bar
    from dexgrip_ros.msgconv import to_time

    check_options(rate, start_s, duration_s, clock_hz, wait_for_subscribers_s, delay_s)
    ros_args = []
    for rule in remap or []:  # ROS remapping rules for the replayed topics
        check_remap(rule)
        ros_args += ["-r", rule]
    with open_bag(bag_path) as bag:
        chosen = bag.select(topics) or sorted(bag.topics)
        if clock:
            chosen = [t for t in chosen if t != CLOCK_TOPIC]
        types = {t: bag.topics[t] for t in chosen}
        classes = {t: message_class(types[t]) for t in chosen}  # UserError if not installed
        profiles = {t: bag.qos_profiles(t) for t in chosen}
        hashes = {t: bag.type_hash(t) for t in chosen}
        first, last = window(bag.start_ns, bag.end_ns, start_s, duration_s)
        messages = [(topic, log) + (data,) for topic, log, _pub, data in
                    bag.messages(chosen, start_ns=first, end_ns=last + 1)]
    if loop and (not messages or last == first):  # each pass would take no time: a spin
        raise UserError(f"--loop: the window replayed ({(last - first) * 1e-9:g} s from "
                        f"--start {start_s:g} s) holds {len(messages)} messages; "
                        f"nothing to loop over")

    context = Context()
    try:
        with _quiet_stderr():  # rcl logs its complaint before raising: one line is ours
            rclpy.init(context=context, args=["--ros-args", *ros_args] if ros_args else [])
    except RCLError as exc:
        raise UserError(f"--remap: rcl refuses the rules {' '.join(remap or [])} "
                        f"({str(exc).splitlines()[0][:200]})") from None
    node = rclpy.create_node("dexgrip_replay", context=context)
    counts = dict.fromkeys(chosen, 0)
    try:
        pubs = {t: node.create_publisher(classes[t], t, writer_qos(profiles[t], depth))
                for t in chosen}
        clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, 10) if clock else None
        for t, pub in pubs.items():  # recorded bytes only make sense as the same type
            installed = {str(ep.topic_type_hash)
                         for ep in node.get_publishers_info_by_topic(pub.topic_name)
                         if ep.node_name == node.get_name()}
            if hashes[t].startswith("RIHS") and installed and hashes[t] not in installed:
                raise UserError(f"topic {t}: the bag's {types[t]} differs from the installed "
                                f"one (type hash {hashes[t][:15]}... vs "
                                f"{sorted(installed)[0][:15]}...): its messages would not "
                                f"decode")
        if wait_for_subscribers_s > 0:
            deadline = time.monotonic() + wait_for_subscribers_s
            while time.monotonic() < deadline and not all(
                    p.get_subscription_count() > 0 for p in pubs.values()):
                time.sleep(0.01)
            missing = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
            if missing:
                print(f"dexgrip replay: no subscriber on {', '.join(missing)} after "
                      f"{wait_for_subscribers_s:g} s; replaying anyway", file=sys.stderr)
        time.sleep(delay_s)  # the subscribers' side of the matching settles too
        due = schedule((m[1] for m in messages), first, rate)
        tick = 1.0 / clock_hz
        t0 = next_clock = 0.0

        def wait_until(at: float) -> None:
            """Sleep until ``at`` s after the pass began, publishing /clock meanwhile."""
            nonlocal next_clock
            while True:
                now = time.monotonic() - t0
                if clock_pub is not None and now >= next_clock:
                    clock_pub.publish(Clock(clock=to_time((first + now * rate * 1e9) * 1e-9)))
                    next_clock += tick
                wait = at - now
                if wait <= 0:
                    return
                # the clock's next tick may already be due (a slow publish): no sleep
                time.sleep(min(1.0, max(0.0, min(wait, next_clock - now))
                               if clock_pub is not None else wait))

        while True:
            t0 = time.monotonic()
            next_clock = 0.0
            items = zip(messages, due, strict=True)
            for (topic, _log, data), at in progress_bar(items, total=len(messages),
                                                       desc="replay") if progress else items:
                wait_until(at)
                pubs[topic].publish(data)
                counts[topic] += 1
            if not loop:
                break
            wait_until((last - first) * 1e-9 / rate)  # a pass lasts the whole window
        for pub in pubs.values():  # reliable subscribers get the tail before we go
            pub.wait_for_all_acked(Duration(seconds=5))
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return {"bag": str(bag_path), "rate": rate, "published": counts,
            "message_count": sum(counts.values()),
            "bag_time_s": (last - first) * 1e-9}
