"""A scripted lift recorded by recorder_node, read back by independent libraries, replayed.

One lift (sim_node in lockstep + afferent_node, driven tick by tick from this
process with the scripted profile) is recorded by two recorders: one started
by ``dexgrip record`` and stopped with SIGINT (a complete bag), one
recorder_node killed with SIGKILL mid-lift (repaired afterwards). The tests
then read the bags with ``rosbags`` and ``mcap_ros2``, and replay the taxel
streams into a fresh afferent_node.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from dexgrip_interfaces.msg import AfferentSpikes

from dexgrip_ros import topics
from dexgrip_ros.cli import main as dexgrip
from dexgrip_ros.control.scripted import lift_command
from dexgrip_ros.core.materials import load_materials
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.lockstep import LockstepClient, spike_stream, taxel_stream
from dexgrip_ros.msgconv import from_field, seconds

from .conftest import SHORT_LEASE_PROFILE, Graph

TICKS = 130           # 1.3 s of the script: preload, load, lift-off, the object in the air
KILL_AT = 70          # tick at which the second recorder gets SIGKILL
SEED = 3
DEXGRIP = [sys.executable, "-m", "dexgrip_ros.cli"]


def _recorder_ready(node, name: str, wanted: list[str]) -> bool:
    return all(any(ep.node_name == name for ep in node.get_subscriptions_info_by_topic(t))
               for t in wanted)


#: the nodes this module's graph starts that publish (the recorders record them)
PUBLISHERS = ("sim_node", "afferent_node")


def _cdr_topics(node) -> list[str]:
    """Every topic a node of this graph publishes, as the graph shows it.

    Only this graph's publishers: a node of an earlier test in the same domain (a
    killed process stays in the graph until its DDS lease runs out) may still show
    topics no recorder here will ever match (seen with test/nodes run before this
    module in one pytest call: controller_node's action topics, its wrench topics).
    """
    out = []
    for name, _types in node.get_topic_names_and_types():
        if any(ep.node_name in PUBLISHERS for ep in node.get_publishers_info_by_topic(name)):
            out.append(name)
    return out


@pytest.fixture(scope="module")
def lift(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lift")
    g = Graph(tmp)
    try:
        g.start("dexgrip_ros.sim_node", "--ros-args", "-p", "lockstep:=true", "-p", "rows:=3",
                "-p", "cols:=19", "-p", "object.material:=plastic", "-p", f"seed:={SEED}")
        g.start("dexgrip_ros.afferent_node", "--ros-args", "-p", f"seed:={SEED}")
        # one recorder started the user's way (dexgrip record), one as a node (below)
        recorder = g.start("dexgrip_ros.cli", "record", "-o", str(tmp / "lift"))
        # A SIGKILLed participant stays in everyone's graph until its DDS lease runs out
        # (20 s by default), where later tests' "is my reader matched yet" checks would
        # count it: this one announces a 1 s lease.
        (tmp / "lease.xml").write_text(SHORT_LEASE_PROFILE)
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(tmp / "lease.xml")
        try:
            killed = g.start("dexgrip_ros.recorder_node", "--ros-args", "-r",
                             "__node:=recorder_killed", "-p", f"output:={tmp / 'killed'}",
                             "-p", "chunk_size:=16384", "-p", "flush_period_s:=0.1")
        finally:
            del os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"]
        node = g.node
        client = LockstepClient(node, g.executor)
        client.wait_ready(timeout=60)      # sim_node and afferent_node matched, both ways
        # both recorders subscribed to everything the nodes publish (and to our command)
        assert g.spin_until(lambda: all(
            _recorder_ready(node, r, _cdr_topics(node) + ["/" + topics.GRIP_COMMAND])
            for r in ("recorder_node", "recorder_killed")), timeout=30), _cdr_topics(node)
        g.spin_until(lambda: False, timeout=1.0)  # matching settles in both directions
        spec = ObjectSpec.from_dict({"material": "plastic"}, load_materials())
        for k in range(TICKS):
            client.step(lift_command(k * 0.01, spec))
            if k == KILL_AT:
                killed.proc.send_signal(signal.SIGKILL)
        taxels = {d: client.received[taxel_stream(d)] for d in topics.DIGITS}
        spikes = {d: client.received[spike_stream(d)] for d in topics.DIGITS}
        g.spin_until(lambda: False, timeout=0.5)  # the last messages reach the recorder
        assert g.spin_until(lambda: "recorder_killed" not in node.get_node_names(), timeout=15)
        assert recorder.stop(signal.SIGTERM) == 0, recorder.output()  # as a launcher stops it
        killed.stop()
        yield {"dir": tmp / "lift", "killed": tmp / "killed", "taxels": taxels,
               "spikes": spikes, "graph": g, "recorder_log": recorder.output()}
    finally:
        # Leave no node behind in the domain (a process that had to be killed stays
        # visible until its DDS lease expires) for the next tests' reader counts.
        for proc in g.procs:
            proc.stop()
        g.spin_until(lambda: not {"sim_node", "afferent_node", "recorder_node",
                                  "recorder_killed"} & set(g.node.get_node_names()), timeout=25)
        g.close()


def _rosbags_read(path: Path) -> tuple[dict, dict, dict]:
    """(types, counts, messages by topic) read with rosbags' AnyReader from the bag's schemas."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    msgs: dict[str, list] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        for conn, _t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return types, counts, msgs


def test_recorded_lift_reads_back_in_rosbags_and_mcap_ros2(lift):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    meta = __import__("yaml").safe_load((lift["dir"] / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    expected = {t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
                for t in info["topics_with_message_count"]}
    # discovered at run time: the sim's, the afferents' and our command's topics
    for d in topics.DIGITS:
        assert expected[f"/tactile/{d}/taxels"] == ("dexgrip_interfaces/msg/TaxelArray", TICKS)
        assert expected[f"/tactile/{d}/spikes"] == ("dexgrip_interfaces/msg/AfferentSpikes",
                                                    TICKS)
    assert expected["/grip/command"] == ("dexgrip_interfaces/msg/GripCommand", TICKS)
    assert expected["/clock"][1] == TICKS and expected["/sim/scene_reset"][1] == 1

    types, counts, msgs = _rosbags_read(lift["dir"])
    assert {t: (types[t], counts[t]) for t in types} == expected
    assert {t: len(m) for t, m in msgs.items() if m} == {t: c for t, (_, c) in expected.items()
                                                         if c}
    for d in topics.DIGITS:  # our own types decoded from the bag's schemas, values intact
        got, sent = msgs[f"/tactile/{d}/taxels"], lift["taxels"][d]
        assert [m.tick for m in got] == list(range(TICKS))
        assert np.array_equal(np.concatenate([m.normal_n for m in got]),
                              np.concatenate([from_field(m.normal_n, np.float32) for m in sent]))
        assert np.array_equal(np.concatenate([m.spike_unit for m in msgs[f"/tactile/{d}/spikes"]]),
                              np.concatenate([from_field(m.spike_unit, np.uint32)
                                              for m in lift["spikes"][d]]))
    assert max(m.grip_force_n for m in msgs["/grip/command"]) > 1.0

    mcap_counts: dict[str, int] = {}
    with open(lift["dir"] / info["relative_file_paths"][0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg" and schema.data
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
            assert "reliability:" in ch.metadata["offered_qos_profiles"]
        [record] = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert "serialized_metadata" in record.metadata
        for _s, channel, _m, decoded in reader.iter_decoded_messages():
            mcap_counts[channel.topic] = mcap_counts.get(channel.topic, 0) + 1
            if channel.topic == "/tactile/thumb/taxels":
                assert decoded.rows == 3 and decoded.cols == 19
    assert mcap_counts == {t: c for t, (_, c) in expected.items() if c}


def test_qos_of_each_publisher_recorded(lift):
    from dexgrip_ros.bags.reader import open_bag

    with open_bag(lift["dir"]) as bag:
        assert bag.qos_profiles("/tactile/thumb/taxels")[0]["reliability"] == "reliable"
        assert bag.qos_profiles("/vision/percept")[0]["durability"] == "transient_local"
        assert bag.qos_profiles("/tactile/thumb/taxels")[0]["durability"] == "volatile"


def test_bag_info_cli(lift, capsys):
    assert dexgrip(["bag", "info", str(lift["dir"]), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    by_name = {t["name"]: t for t in doc["topics"]}
    assert by_name["/tactile/finger/taxels"]["count"] == TICKS
    assert doc["compression"] == ["zstd"] and doc["size_bytes"] > 0
    assert dexgrip(["bag", "info", str(lift["dir"])]) == 0
    text = capsys.readouterr().out
    assert (f"Topic: /tactile/thumb/spikes | Type: dexgrip_interfaces/msg/AfferentSpikes | "
            f"Count: {TICKS} | Serialization Format: cdr") in text


def test_sigkilled_recording_readable_after_repair(lift, capsys):
    bag = lift["killed"]
    assert not (bag / "metadata.yaml").exists()  # it never closed
    assert dexgrip(["bag", "info", str(bag)]) == 2
    err = capsys.readouterr().err
    assert "bag repair" in err and len(err.strip().splitlines()) == 1
    assert dexgrip(["bag", "repair", str(bag), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["truncated"] is True
    types, counts, msgs = _rosbags_read(bag)
    ticks = [m.tick for m in msgs["/tactile/thumb/taxels"]]
    # every complete chunk up to the kill, in order, no gaps: it flushed every 0.1 s
    assert ticks == list(range(len(ticks))) and 10 <= len(ticks) <= KILL_AT + 2
    assert counts["/tactile/thumb/taxels"] == len(ticks)
    assert types["/tactile/thumb/taxels"] == "dexgrip_interfaces/msg/TaxelArray"


def _replay_into(lift, streams: list[str], ns: str, got: dict) -> None:
    """``dexgrip replay`` of the recorded lift's ``streams``, remapped under ``ns``, until
    every digit's list in ``got`` holds TICKS messages (or the player ends)."""
    from dexgrip_ros.bags.reader import open_bag

    g = lift["graph"]
    with open_bag(lift["dir"]) as bag:  # skip the recorder's idle start (--start, in ms)
        first = next(bag.messages(["/tactile/thumb/taxels"]))[1]
        skip_s = (first - bag.start_ns) // 1_000_000 / 1000
    # at half the recorded pace, which the nodes kept up with while recording (a replay
    # has no flow control: a subscriber stalled for 100 messages loses the oldest);
    # --delay: the subscriber's side of the match settles too (0.5 s lost the first
    # message once under load). The estimator node once lost ticks 1-18 here: its first
    # spike callback imported the afferent model (scipy, numba; 9 s at load 10) while
    # the replay filled its reader's history; reading spikes no longer imports it.
    player = subprocess.Popen([*DEXGRIP, "replay", str(lift["dir"]), "--start", f"{skip_s}",
                               "--rate", "0.5", "--delay", "5.0", "--topics", *streams,
                               "--remap", *(f"{t}:={ns}{t}" for t in streams),
                               "--wait-for-subscribers", "30"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=os.environ)
    try:
        g.spin_until(lambda: all(len(got[d]) >= TICKS for d in topics.DIGITS)
                     or player.poll() is not None, timeout=90)
        g.spin_until(lambda: all(len(got[d]) >= TICKS for d in topics.DIGITS), timeout=5)
        _out, err = player.communicate(timeout=30)
    finally:
        if player.poll() is None:  # never leave it publishing into the next tests' graph
            player.kill()
            player.wait()
    assert player.returncode == 0, err


def test_replayed_taxels_reproduce_the_recorded_spikes(lift):
    from dexgrip_ros.bags.reader import open_bag

    g = lift["graph"]
    # in its own namespace, fed by the replay alone (remapped): nothing else listens there,
    # so --wait-for-subscribers waits for exactly this node
    aff = g.start("dexgrip_ros.afferent_node", "--ros-args", "-p", f"seed:={SEED}",
                  "-r", "__ns:=/replayed")
    got = {d: [] for d in topics.DIGITS}
    subs = [g.node.create_subscription(AfferentSpikes, f"/replayed/tactile/{d}/spikes",
                                       got[d].append, topics.STREAM_QOS) for d in topics.DIGITS]
    # our readers matched to the afferent node's writers (a volatile sample published
    # before the match is lost to us), then a moment for the other direction to settle
    assert g.spin_until(lambda: all(sub.get_publisher_count() > 0 for sub in subs),
                        timeout=60), aff.output()
    g.spin_until(lambda: False, timeout=1.0)
    _replay_into(lift, [f"/tactile/{d}/taxels" for d in topics.DIGITS], "/replayed", got)
    aff.stop()
    with open_bag(lift["dir"]) as bag:
        recorded = {d: [m for _t, _l, m in bag.decoded([f"/tactile/{d}/spikes"])]
                    for d in topics.DIGITS}
    for d in topics.DIGITS:
        assert len(got[d]) == len(recorded[d]) == TICKS, (d, len(got[d]), aff.output())
        total = 0
        for new, old in zip(got[d], recorded[d], strict=True):
            stamp = old.header.stamp
            assert seconds(new.header.stamp) == stamp.sec + stamp.nanosec * 1e-9
            assert list(new.spike_unit) == list(old.spike_unit)
            assert list(new.spike_bin) == list(old.spike_bin)
            total += len(new.spike_unit)
        assert total > 100, f"{d}: a lift makes spikes ({total})"


def test_a_recorded_lift_replayed_into_a_fresh_estimator_node_gives_the_same_estimates(lift):
    """Issue 11: rerun the estimators on a recording; the core on the live streams agrees."""
    from dexgrip_interfaces.msg import SlipEstimate

    from dexgrip_ros.estimation.online import OnlineEstimators
    from dexgrip_ros.msgconv import slip_from_msg, slip_to_msg, spikes_from_msg, taxels_from_msg

    g = lift["graph"]
    ns = "/replayed_est"
    est = g.start("dexgrip_ros.estimator_node", "--ros-args", "-r", f"__ns:={ns}")
    got = {d: [] for d in topics.DIGITS}
    subs = [g.node.create_subscription(SlipEstimate, f"{ns}/{topics.slip_estimate(d)}",
                                       got[d].append, topics.STREAM_QOS) for d in topics.DIGITS]
    assert g.spin_until(lambda: all(sub.get_publisher_count() > 0 for sub in subs),
                        timeout=60), est.output()
    g.spin_until(lambda: False, timeout=1.0)
    _replay_into(lift, [f"/tactile/{d}/{kind}" for d in topics.DIGITS
                        for kind in ("taxels", "spikes")], ns, got)
    est.stop()
    core = OnlineEstimators()
    want = []
    for k in range(TICKS):
        for d in topics.DIGITS:
            want += core.add_taxels(taxels_from_msg(lift["taxels"][d][k]))
            want += core.add_spikes(*spikes_from_msg(lift["spikes"][d][k]))
    for d in topics.DIGITS:
        mine = [slip_from_msg(slip_to_msg(e)) for e in want
                if e.digit == d and not hasattr(e, "mu")]
        assert [slip_from_msg(m) for m in got[d]] == mine, (d, est.output())
        assert len(mine) == TICKS and max(e.share for e in mine) > 0.0


def test_grip_lift_figure_from_the_bag(lift, tmp_path, capsys):
    png = tmp_path / "lift.png"
    assert dexgrip(["plot", str(lift["dir"]), "-o", str(png), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert png.stat().st_size > 30_000 and d["digits"] == ["finger", "thumb"]
    assert d["duration_s"] == pytest.approx(TICKS * 0.01, abs=0.011)
    assert 0.005 < d["lift_height_m"] < 0.05      # lifted from 0.65 s at 0.1 m/s
    assert all(d["peak_grip_n"][g] > 1.0 and d["peak_load_n"][g] > 0.2 for g in d["digits"])
    assert all(n > 100 for n in d["spikes"].values())


def test_bench_analysis_of_the_recorded_lift(lift):
    from dexgrip_ros.bags.bench import analyse

    r = analyse(lift["dir"])
    assert r["dropped"] == {f"/tactile/{d}/{k}": 0 for d in topics.DIGITS
                            for k in ("taxels", "spikes")}
    assert r["sim_s"] == pytest.approx((TICKS - 1) * 0.01)
    assert 0 < r["mb_per_sim_s"] < 10
