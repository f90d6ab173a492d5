"""recorder_node: every topic of the graph, as raw CDR, into an MCAP bag (rosbag2 layout).

Topics are discovered at run time (every ``discovery_period_s``), so topics
that appear later (a node started after the recorder, a new estimate) are
picked up; nothing here knows the graph's topic list. Each topic is
subscribed with ``raw=True`` (no deserialisation: the bytes go to the bag as
they came off the wire) once it has a publisher, with the QoS that hears all
of its publishers (reliable if they all are, transient local if they all
are, as rosbag2 does), and its publishers' offered QoS go into the bag so
replay can offer the same.

What it takes (ROS parameters, fixed at start):
  ``output`` (string): bag directory to create ('' = ``rosbag2_<date>-<time>``
  in the working directory); it must not exist yet (or be empty).
  ``topics`` / ``exclude`` (string arrays): topic names or shell patterns
  (``/tactile/*/taxels``) to record (empty = all) and to leave out.
  ``include_hidden`` (bool): also record hidden topics (``/_...``).
  ``compression`` (``zstd``, ``lz4`` or ``none``) and ``chunk_size`` (bytes):
  MCAP chunking. ``flush_period_s``: a chunk is closed and written at least
  this often, so a recorder killed with SIGKILL loses at most that much
  (``dexgrip bag repair`` makes the rest readable).
  ``queue_depth``: subscription history per topic (keep-last).
  ``discovery_period_s``: how often the graph is scanned for new topics.

SIGINT or SIGTERM closes the bag complete (summary, index, ``metadata.yaml``).
A full disk (or another write error) stops the recorder with one line and exit
code 1; its bag is then as after a SIGKILL (``dexgrip bag repair``).

"""

from __future__ import annotations

import datetime as dt
import errno
import os
import sys
import time

from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from dexgrip_ros.bags.filters import TopicFilter
from dexgrip_ros.bags.ros import message_class, offered_profile, reader_qos
from dexgrip_ros.bags.writer import (
    CHUNK_SIZE_MAX,
    CHUNK_SIZE_MIN,
    COMPRESSIONS,
    DEFAULT_CHUNK_SIZE,
    BagWriter,
)
from dexgrip_ros.errors import UserError
from dexgrip_ros.nodeutil import float_param, int_param, plain_param, run_nodes

#: the range of ``flush_period_s`` [s] (``dexgrip record --flush-period`` checks it too)
FLUSH_PERIOD_S = (0.05, 60.0)
#: after this long, include entries that match no topic are reported (once)
UNMATCHED_WARN_S = 5.0


def default_bag_name(now: dt.datetime | None = None) -> str:
    """rosbag2's default bag directory name."""
    return f"rosbag2_{(now or dt.datetime.now()):%Y_%m_%d-%H_%M_%S}"


class RecorderNode(Node):
    """Discovers topics, subscribes raw, writes every message to the bag."""

    NAME = "recorder_node"

    def __init__(self, **kwargs) -> None:
        super().__init__(self.NAME, **kwargs)
        p = self.declare_parameter
        p("output", "", plain_param("bag directory to create ('' = rosbag2_<date>-<time>)",
                                    read_only=True))
        p("topics", Parameter.Type.STRING_ARRAY, plain_param(
            "topic names or shell patterns to record (empty = every topic)", read_only=True))
        p("exclude", Parameter.Type.STRING_ARRAY, plain_param(
            "topic names or shell patterns not to record", read_only=True))
        p("include_hidden", False, plain_param("also record hidden topics", read_only=True))
        p("compression", "zstd", plain_param(
            f"MCAP chunk compression: {', '.join(COMPRESSIONS)}", read_only=True))
        p("chunk_size", DEFAULT_CHUNK_SIZE, int_param("MCAP chunk size [bytes]", CHUNK_SIZE_MIN,
                                                      CHUNK_SIZE_MAX, read_only=True))
        p("flush_period_s", 1.0, float_param("longest time between chunk writes", *FLUSH_PERIOD_S,
                                             True, "s"))
        p("queue_depth", 1000, int_param("subscription history per topic", 1, 100000,
                                         read_only=True))
        p("discovery_period_s", 0.2, float_param("how often new topics are looked for",
                                                 0.01, 60.0, True, "s"))
        gp = self.get_parameter
        self.filter = TopicFilter(self._strings("topics"), self._strings("exclude"),
                                  bool(gp("include_hidden").value))
        self.depth = int(gp("queue_depth").value)
        output = gp("output").value or default_bag_name()
        self.bag = BagWriter(output, compression=gp("compression").value,
                             chunk_size=int(gp("chunk_size").value))
        self._recording: dict[str, object] = {}
        self._ignored: set[str] = set()
        self._unmatched_warned = False
        self._cpu0 = time.process_time()
        self._wall0 = time.monotonic()
        # wall-clock periods even under use_sim_time: in lockstep /clock only moves once
        # the simulator ticks, and discovery must come before the first tick
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(gp("flush_period_s").value),
                          lambda: self._guarded(self.bag.flush), clock=steady)
        self.create_timer(float(gp("discovery_period_s").value), self.discover, clock=steady)
        self.get_logger().info(f"recording to {os.path.abspath(output)}")

    def _strings(self, name: str) -> list[str]:
        try:
            param = self.get_parameter(name)
        except ParameterUninitializedException:  # declared by type, not given
            return []
        if param.type_ != Parameter.Type.STRING_ARRAY:
            raise UserError(f"parameter '{name}' must be a list of strings")
        return [v for v in param.value if v]

    # -- discovery -------------------------------------------------------------------
    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher and no subscription yet."""
        graph = self.get_topic_names_and_types()
        if not self._unmatched_warned and time.monotonic() - self._wall0 > UNMATCHED_WARN_S:
            self._unmatched_warned = True
            missing = self.filter.unmatched(name for name, _ in graph)
            if missing:  # most likely a misspelt name; it is still recorded if it appears
                self.get_logger().warning(f"no topic matches {', '.join(missing)} yet")
        for name, types in graph:
            if name in self._recording or name in self._ignored or not self.filter(name):
                continue
            if len(types) != 1:
                self._ignore(name, f"it has {len(types)} types ({', '.join(types)})")
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # QoS are those of its publishers: wait for one
            try:
                msg_type = message_class(types[0])
            except UserError as exc:
                self._ignore(name, str(exc))
                continue
            profiles = [offered_profile(ep.qos_profile) for ep in publishers]
            topic = self.bag.add_topic(name, types[0], profiles,
                                       str(publishers[0].topic_type_hash))

            def on_message(data: bytes, info: dict, topic=topic) -> None:
                self._guarded(self.bag.write, topic, data, self.get_clock().now().nanoseconds,
                              int(info.get("source_timestamp", 0)) or None)

            self._recording[name] = self.create_subscription(
                msg_type, name, on_message, reader_qos(profiles, self.depth), raw=True)
            self.get_logger().info(f"recording {name} ({types[0]})")

    def _guarded(self, write, *args) -> None:
        """A write to the bag; a full disk or an I/O error stops the recorder in one line.

        The file is closed as it is (the chunks written so far stay readable after
        ``dexgrip bag repair``); the UserError ends the spin (exit code 1).
        """
        if self.bag.closed:
            return
        try:
            write(*args)
        except OSError as exc:
            self.bag.abort()
            why = "the disk is full" if exc.errno == errno.ENOSPC else exc.strerror
            raise UserError(f"recorder_node: bag {os.path.abspath(self.bag.directory)}: {why}; "
                            "recording stopped, 'dexgrip bag repair' makes the chunks "
                            "written so far readable") from None

    def _ignore(self, name: str, why: str) -> None:
        self._ignored.add(name)
        self.get_logger().warning(f"not recording {name}: {why}")

    # -- shutdown ----------------------------------------------------------------------
    def cpu_share(self) -> float:
        """CPU time of this process over wall time since the recorder started."""
        wall = time.monotonic() - self._wall0
        return (time.process_time() - self._cpu0) / wall if wall > 0 else 0.0

    def destroy_node(self) -> None:
        """Close the bag complete (summary, index, metadata.yaml) before the node goes."""
        bag = getattr(self, "bag", None)
        if bag is not None and not bag.closed:
            for sub in list(self._recording.values()):
                self.destroy_subscription(sub)
            meta = bag.close()
            # stderr, not the ROS log: after SIGINT the context (and /rosout) is gone
            print(f"recorder_node: bag closed: {meta['message_count']} messages on "
                  f"{len(meta['topics_with_message_count'])} topics in {bag.directory} "
                  f"(CPU {100 * self.cpu_share():.1f} %)", file=sys.stderr, flush=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dexgrip_ros recorder_node``."""
    # rclpy's EventsExecutor fails on raw subscriptions ("SystemError: null argument
    # to internal routine" in spin_once): the recorder spins the SingleThreadedExecutor.
    from rclpy.executors import SingleThreadedExecutor

    return run_nodes([RecorderNode], args, executor_factory=SingleThreadedExecutor)


if __name__ == "__main__":
    raise SystemExit(main())
