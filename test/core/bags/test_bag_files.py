"""The bag core without ROS: definitions, QoS YAML, writer, reader, repair, and bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from dexgrip_ros.bags import qos
from dexgrip_ros.bags.definitions import (
    SEPARATOR,
    DefinitionNotFound,
    dependencies,
    full_definition,
    msg_text,
)
from dexgrip_ros.bags.filters import TopicFilter
from dexgrip_ros.bags.reader import info, open_bag
from dexgrip_ros.bags.repair import repair
from dexgrip_ros.bags.writer import BagWriter
from dexgrip_ros.cli import main as dexgrip
from dexgrip_ros.errors import UserError

TAXELS = "dexgrip_interfaces/msg/TaxelArray"
SAMPLE = Path(__file__).resolve().parents[3] / "bags" / "scripted_lift"


def taxel(k: int) -> dict:
    return {"header": {"stamp": {"sec": 1, "nanosec": k * 10_000_000}, "frame_id": "thumb_pad"},
            "tick": k,
            "digit": "thumb", "rows": 1, "cols": 2, "pitch_m": 1e-3, "sample_period_s": 1e-3,
            "num_samples": 1, "normal_n": [0.5 * k, 1.0], "shear_x_n": [0.0, 0.1],
            "shear_y_n": [0.2, 0.0]}


def write_bag(path: Path, n: int = 100, chunk_size: int = 4096, snapshot_at: int | None = None,
              compression: str = "zstd") -> Path | None:
    """A bag of ``n`` TaxelArrays encoded by mcap_ros2 from our schema; returns a copy of
    the MCAP file taken right after a flush at message ``snapshot_at`` (a killed recording)."""
    from mcap_ros2._dynamic import serialize_dynamic

    encode = serialize_dynamic(TAXELS, full_definition(TAXELS))[TAXELS]
    writer = BagWriter(path, compression=compression, chunk_size=chunk_size)
    topic = writer.add_topic("/tactile/thumb/taxels", TAXELS, [qos.profile()])
    snapshot = None
    for k in range(n):
        writer.write(topic, encode(taxel(k)), 1_000_000_000 + k * 10_000_000)
        if k == snapshot_at:
            writer.flush()
            snapshot = path.parent / "snapshot.mcap"
            shutil.copy(path / writer.file_name, snapshot)
    writer.close()
    return snapshot


def rosbags_messages(path: Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, list] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn, _t, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


# -- definitions --------------------------------------------------------------------------
def test_full_definition_in_rosbag2_layout():
    text = full_definition(TAXELS)
    rule = "=" * 80 + "\n"  # rosbag2's separator, spelt out (not our constant)
    expected = (msg_text(TAXELS) + "\n" + rule + "MSG: std_msgs/Header\n"
                + msg_text("std_msgs/msg/Header") + "\n" + rule
                + "MSG: builtin_interfaces/Time\n" + msg_text("builtin_interfaces/msg/Time"))
    assert text == expected and SEPARATOR == rule


def test_dependencies_recursive_sorted_once():
    files = {"p/A": "# q/Ignored x\nB[] b\nq/D d\nuint8 K = 1\nstring<=5 s\n",
             "p/B": "q/D d\nfloat64 x\n", "q/D": "builtin_interfaces/Time t\n",
             "builtin_interfaces/Time": "int32 sec\n"}
    assert dependencies(files["p/A"], "p") == ["p/B", "q/D"]
    text = full_definition("p/msg/A", source=lambda name: files[name.replace("/msg/", "/")])
    assert [line for line in text.splitlines() if line.startswith("MSG:")] == [
        "MSG: p/B", "MSG: q/D", "MSG: builtin_interfaces/Time"]


def test_unknown_type_has_no_definition():
    with pytest.raises(DefinitionNotFound, match="no_such_pkg"):
        full_definition("no_such_pkg/msg/Thing")
    with pytest.raises(DefinitionNotFound, match="no definition"):
        full_definition("std_msgs/msg/NoSuchType")


# -- QoS and filters --------------------------------------------------------------------------
def test_qos_yaml_round_trip_and_adaptation():
    offered = [qos.profile("reliable", "transient_local"), qos.profile("best_effort", "volatile")]
    assert qos.load(qos.dump(offered)) == offered
    assert offered[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert qos.adapt(offered) == ("best_effort", "volatile")
    assert qos.adapt(offered[:1]) == ("reliable", "transient_local")
    assert qos.adapt([qos.profile("reliable", "volatile")]) == ("reliable", "volatile")
    with pytest.raises(UserError):
        qos.load("{not: a list}")


def test_topic_filter():
    f = TopicFilter(["tactile/*/taxels", "/clock"], exclude=["/tactile/finger/*"])
    assert f("/tactile/thumb/taxels") and f("clock")
    assert not f("/tactile/finger/taxels") and not f("/object/pose")
    assert not TopicFilter()("/_hidden/topic") and TopicFilter(include_hidden=True)("/_h")
    assert f.unmatched(["/clock"]) == ["/tactile/*/taxels"]
    with pytest.raises(UserError, match="not a topic name"):
        TopicFilter(["bad topic"])


# -- write, read, repair ---------------------------------------------------------------------
def test_written_bag_reads_back_in_rosbags_and_our_reader(tmp_path):
    write_bag(tmp_path / "bag", n=100)
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    info_ = meta["rosbag2_bagfile_information"]
    assert info_["version"] == 9 and info_["message_count"] == 100
    assert info_["relative_file_paths"] == ["bag_0.mcap"]
    assert info_["duration"]["nanoseconds"] == 99 * 10_000_000
    msgs = rosbags_messages(tmp_path / "bag")["/tactile/thumb/taxels"]
    assert [m.tick for m in msgs] == list(range(100))
    assert list(msgs[7].normal_n) == [3.5, 1.0] and msgs[7].header.frame_id == "thumb_pad"
    d = info(tmp_path / "bag")
    assert d["message_count"] == 100 and d["compression"] == ["zstd"] and d["chunk_count"] > 1
    assert d["topics"][0]["count"] == 100 and d["topics"][0]["type"] == TAXELS
    with open_bag(tmp_path / "bag") as bag:
        decoded = [m for _t, _l, m in bag.decoded()]
    assert [m.tick for m in decoded] == list(range(100))


def test_lz4_bag(tmp_path):
    write_bag(tmp_path / "bag", n=20, compression="lz4")
    assert info(tmp_path / "bag")["compression"] == ["lz4"]
    assert len(rosbags_messages(tmp_path / "bag")["/tactile/thumb/taxels"]) == 20


def test_cut_recording_is_repaired_up_to_its_last_flush(tmp_path):
    snapshot = write_bag(tmp_path / "full", n=100, snapshot_at=60)
    bag = tmp_path / "cut"
    bag.mkdir()
    data = snapshot.read_bytes()
    (bag / "cut_0.mcap").write_bytes(data + data[-100:-37])  # and half a record after it
    with pytest.raises(UserError, match="bag repair"):
        info(bag)
    result = repair(bag)
    assert result["truncated"] and result["message_count"] == 61
    msgs = rosbags_messages(bag)["/tactile/thumb/taxels"]
    assert [m.tick for m in msgs] == list(range(61))
    assert info(bag)["topics"][0]["count"] == 61
    # the channel's QoS came through the rewrite
    with open_bag(bag) as b:
        assert b.qos_profiles("/tactile/thumb/taxels") == [qos.profile()]
    assert (bag / "cut_0.mcap.orig").read_bytes() == data + data[-100:-37]  # the original
    lone = tmp_path / "lone" / "x.mcap"  # a bare file: no metadata.yaml beside it
    lone.parent.mkdir()
    lone.write_bytes(data)
    assert repair(lone)["message_count"] == 61
    assert sorted(p.name for p in lone.parent.iterdir()) == ["x.mcap", "x.mcap.orig"]


def test_a_complete_bag_is_left_untouched(tmp_path, capsys):
    write_bag(tmp_path / "bag", n=50)
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in (tmp_path / "bag").iterdir()}
    assert dexgrip(["bag", "repair", str(tmp_path / "bag")]) == 0
    assert "nothing to repair" in capsys.readouterr().out
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in (tmp_path / "bag").iterdir()}
    assert after == before


def test_repair_refuses_a_bag_being_recorded(tmp_path, capsys):
    import subprocess
    import sys

    write_bag(tmp_path / "done", n=5)
    writer = BagWriter(tmp_path / "live", chunk_size=1024)  # a recording in progress
    topic = writer.add_topic("/x", "std_msgs/msg/Header", [qos.profile()])
    for k in range(40):
        writer.write(topic, b"\x00" * 64, 1_000 + k)
    writer.flush()
    mcap = tmp_path / "live" / writer.file_name
    before = mcap.read_bytes()
    _fails(["bag", "repair", str(tmp_path / "live")], capsys, "bag is being recorded")
    assert mcap.read_bytes() == before and sorted(p.name for p in mcap.parent.iterdir()) == [
        mcap.name]
    # another process sees the lock too (what a separate 'dexgrip bag repair' does)
    probe = ("import fcntl, sys\n"
             "f = open(sys.argv[1], 'rb')\n"
             "try:\n    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)\n"
             "except BlockingIOError:\n    sys.exit(3)\n")
    assert subprocess.run([sys.executable, "-c", probe, str(mcap)]).returncode == 3
    writer.write(topic, b"\x00" * 64, 2_000)
    writer.close()                                     # the lock goes with the file
    assert subprocess.run([sys.executable, "-c", probe, str(mcap)]).returncode == 0
    assert dexgrip(["bag", "repair", str(tmp_path / "live")]) == 0
    assert "nothing to repair" in capsys.readouterr().out
    assert info(tmp_path / "live")["message_count"] == 41


def test_a_sound_file_missing_only_its_metadata_yaml_gets_it_back(tmp_path, capsys):
    write_bag(tmp_path / "bag", n=20)
    meta = tmp_path / "bag" / "metadata.yaml"
    expected = yaml.safe_load(meta.read_text())
    mcap = (tmp_path / "bag" / "bag_0.mcap").read_bytes()
    meta.unlink()
    assert dexgrip(["bag", "repair", str(tmp_path / "bag")]) == 0
    assert "metadata.yaml, which was missing, written" in capsys.readouterr().out
    assert yaml.safe_load(meta.read_text()) == expected
    assert (tmp_path / "bag" / "bag_0.mcap").read_bytes() == mcap   # the file untouched
    assert sorted(p.name for p in (tmp_path / "bag").iterdir()) == ["bag_0.mcap",
                                                                    "metadata.yaml"]


def _damaged_sample(tmp_path: Path, summary: bool = True, at: float | int = 1 / 3,
                    flip: int = 0xFF) -> Path:
    """The sample bag with one byte of a middle chunk flipped (without summary and
    metadata.yaml: a recording cut short at the end of its data section)."""
    bag = tmp_path / "damaged"
    shutil.copytree(SAMPLE, bag)
    mcap = bag / "scripted_lift_0.mcap"
    data = bytearray(mcap.read_bytes())
    if not summary:
        with open_bag(SAMPLE) as b:
            end = max(c.chunk_start_offset + c.chunk_length for c in b.summary.chunk_indexes)
        data = data[:end]
        (bag / "metadata.yaml").unlink()
    data[at if isinstance(at, int) else int(len(data) * at)] ^= flip
    mcap.write_bytes(bytes(data))
    return bag


def _sample_chunk_counts() -> tuple[int, list[int]]:
    """The sample's message count and its chunks' message counts, from its index."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    counts = []
    with open_bag(SAMPLE) as b:
        for c in sorted(b.summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            b.stream.seek(c.chunk_start_offset + 9)  # past the opcode and the length
            chunk = Chunk.read(ReadDataStream(b.stream))
            counts.append(sum(isinstance(r, Message) for r in breakup_chunk(chunk)))
        return int(b.summary.statistics.message_count), counts


@pytest.mark.parametrize("summary", [True, False], ids=["chunk-index", "scan"])
def test_repair_skips_only_the_damaged_chunk(tmp_path, capsys, summary):
    total, per_chunk = _sample_chunk_counts()
    bag = _damaged_sample(tmp_path, summary=summary)
    original = (bag / "scripted_lift_0.mcap").read_bytes()
    if not summary:
        with pytest.raises(UserError, match="truncated"):
            open_bag(bag)
    assert dexgrip(["bag", "repair", str(bag)]) == 0
    out = capsys.readouterr().out
    kept = info(bag)["message_count"]
    # exactly one chunk's messages are missing (a middle one), every other chunk is kept
    assert total - kept in per_chunk[1:-1] and kept > max(per_chunk)
    assert (f"kept {kept} of {'' if summary else 'at least '}{total} messages "
            f"(1 chunk unreadable)") in out, out
    assert "every complete chunk" not in out
    assert (bag / "scripted_lift_0.mcap.orig").read_bytes() == original
    assert len(rosbags_messages(bag)["/tactile/thumb/taxels"]) < 250
    # a second run finds nothing to repair and keeps the one .orig
    assert dexgrip(["bag", "repair", str(bag)]) == 0
    assert "nothing to repair" in capsys.readouterr().out


def test_repair_resynchronises_after_a_damaged_record_length(tmp_path, capsys):
    # no summary, and the second chunk's own length field damaged: the scan must find
    # the chunks after it by resynchronising, not stop there
    total, per_chunk = _sample_chunk_counts()
    with open_bag(SAMPLE) as b:
        second = sorted(c.chunk_start_offset for c in b.summary.chunk_indexes)[1]
    bag = _damaged_sample(tmp_path, summary=False, at=0, flip=0)
    mcap = bag / "scripted_lift_0.mcap"
    data = bytearray(mcap.read_bytes())
    data[second + 4] ^= 0x5A
    mcap.write_bytes(bytes(data))
    result = repair(bag)
    assert result["unreadable_chunks"] == 0 and not result["exact"]
    # the later chunks are read; topics whose channel record was in the lost chunk are not
    assert result["message_count"] > sum(per_chunk[:2])
    assert result["message_count"] <= total - per_chunk[1]


def test_repair_refuses_over_an_earlier_original(tmp_path, capsys):
    bag = _damaged_sample(tmp_path)
    (bag / "scripted_lift_0.mcap.orig").write_bytes(b"earlier")
    before = (bag / "scripted_lift_0.mcap").read_bytes()
    _fails(["bag", "repair", str(bag)], capsys, "exists")
    assert (bag / "scripted_lift_0.mcap.orig").read_bytes() == b"earlier"
    assert (bag / "scripted_lift_0.mcap").read_bytes() == before
    assert sorted(p.name for p in bag.iterdir()) == [
        "metadata.yaml", "scripted_lift_0.mcap", "scripted_lift_0.mcap.orig"]


# -- bad input: one line, exit 2 -------------------------------------------------------------
def _fails(argv, capsys, match: str) -> None:
    assert dexgrip(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("dexgrip: error: ") and match in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_bad_bags_fail_with_one_line(tmp_path, capsys):
    _fails(["bag", "info", str(tmp_path / "missing")], capsys, "bag not found")
    (tmp_path / "text.mcap").write_text("hello, not a bag\n")
    _fails(["bag", "info", str(tmp_path / "text.mcap")], capsys, "not an MCAP file")
    _fails(["bag", "repair", str(tmp_path / "text.mcap")], capsys, "not an MCAP file")
    (tmp_path / "empty").mkdir()
    _fails(["bag", "info", str(tmp_path / "empty")], capsys, "not a bag")
    write_bag(tmp_path / "bag", n=30)
    mcap = tmp_path / "bag" / "bag_0.mcap"
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    _fails(["bag", "info", str(cut)], capsys, "truncated")
    _fails(["replay", str(cut)], capsys, "truncated")
    _fails(["plot", str(cut), "-o", str(tmp_path / "x.png")], capsys, "truncated")


def test_unknown_topic_and_bad_options(tmp_path, capsys):
    write_bag(tmp_path / "bag", n=10)
    _fails(["replay", str(tmp_path / "bag"), "--topics", "/nope"], capsys,
           "topic '/nope' is not in the bag")
    _fails(["replay", str(tmp_path / "bag"), "--rate", "0"], capsys, "--rate")
    _fails(["replay", str(tmp_path / "bag"), "--start", "5"], capsys, "past the bag's end")
    _fails(["replay", str(tmp_path / "bag"), "--remap", "/a/b"], capsys, "--remap expects")


@pytest.mark.parametrize("args, match", [
    (["--remap", "foo bar:=x"], "'foo bar' is not a topic name"),
    (["--remap", "/a:=/b:=/c"], "--remap expects FROM:=TO"),
    (["--remap", "/clock:=1abc"], "'1abc' is not a topic name"),
    (["--remap", "a//b:=/x"], "--remap: rcl refuses the rules a//b:=/x"),  # rcl's own check
    (["--start", "1e300"], "--start must be in"),
    (["--duration", "1e300"], "--duration must be in"),
    (["--rate", "1e-300"], "--rate must be in"),
    (["--rate", "1e300"], "--rate must be in"),
    (["--wait-for-subscribers", "-1"], "--wait-for-subscribers must be in"),
    (["--wait-for-subscribers", "nan"], "--wait-for-subscribers must be in"),
    (["--wait-for-subscribers", "inf"], "--wait-for-subscribers must be in"),
    (["--loop", "--start", "0.055", "--duration", "0.001"], "nothing to loop over"),  # empty
    (["--loop", "--start", "0.09"], "nothing to loop over"),  # the last instant only
], ids=["remap-space", "remap-twice", "remap-digit", "remap-rcl", "start-huge", "duration-huge",
        "rate-tiny", "rate-huge", "wait-negative", "wait-nan", "wait-inf", "loop-empty",
        "loop-instant"])
def test_bad_replay_options_fail_in_one_line(tmp_path, capsys, args, match):
    write_bag(tmp_path / "bag", n=10)   # messages at 1.00, 1.01, ... 1.09 s
    _fails(["replay", str(tmp_path / "bag"), *args], capsys, match)


def _bag_with_type(path: Path, type_name: str, definition: str) -> None:
    writer = BagWriter(path)
    topic = writer.add_topic("/strange", type_name, [qos.profile()], definition=definition)
    writer.write(topic, b"\x00\x01\x00\x00" + b"\x00" * 8, 1)
    writer.close()


def test_undecodable_or_uninstalled_types(tmp_path, capsys):
    # our type's name, but a schema that does not parse
    _bag_with_type(tmp_path / "broken", TAXELS, "float64[ x\n")
    _fails(["plot", str(tmp_path / "broken"), "-o", str(tmp_path / "p.png")], capsys,
           f"cannot decode type {TAXELS}")
    _bag_with_type(tmp_path / "foreign", "foo_msgs/msg/Bar", "float64 x\n")
    _fails(["replay", str(tmp_path / "foreign")], capsys,
           "message type foo_msgs/msg/Bar is not installed")
    with open_bag(tmp_path / "foreign") as bag:  # decodable from its schema nonetheless
        assert [m.x for _t, _l, m in bag.decoded()] == [0.0]
    _bag_with_type(tmp_path / "nodef", "foo_msgs/msg/Baz", "")
    with open_bag(tmp_path / "nodef") as bag, pytest.raises(UserError, match="no definition"):
        list(bag.decoded())


def test_unwritable_output(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    with pytest.raises(UserError, match="cannot create bag directory"):
        BagWriter(tmp_path / "file" / "bag")
    write_bag(tmp_path / "bag", n=5)
    with pytest.raises(UserError, match="already exists"):
        BagWriter(tmp_path / "bag")
    with pytest.raises(UserError, match="compression"):
        BagWriter(tmp_path / "new", compression="gzip")
    _fails(["plot", str(tmp_path / "bag"), "-o", str(tmp_path / "file" / "lift.png")], capsys,
           "cannot write")
    _fails(["record", "-o", str(tmp_path / "file" / "bag")], capsys,
           "cannot create bag directory")
    _fails(["record", "-o", str(tmp_path / "bag")], capsys, "already exists")
    _fails(["record", "-o", str(tmp_path / "r"), "--topics", "two words"], capsys,
           "not a topic name")


@pytest.mark.parametrize("args, match", [
    (["--flush-period", "0"], "--flush-period must be in [0.05, 60] s"),
    (["--flush-period", "nan"], "--flush-period must be in"),
    (["--flush-period", "inf"], "--flush-period must be in"),
    (["--flush-period", "61"], "--flush-period must be in"),
    (["--chunk-size", "10"], "--chunk-size must be in [1024, 1073741824]"),
    (["--chunk-size", str(2 << 30)], "--chunk-size must be in"),
], ids=["flush-0", "flush-nan", "flush-inf", "flush-61", "chunk-10", "chunk-2GiB"])
def test_bad_record_options_exit_2_naming_the_option(tmp_path, capsys, args, match):
    _fails(["record", "-o", str(tmp_path / "r"), *args], capsys, match)
    assert not (tmp_path / "r").exists()   # refused before the bag directory is made


def test_info_json_and_text(tmp_path, capsys):
    write_bag(tmp_path / "bag", n=12)
    assert dexgrip(["bag", "info", str(tmp_path / "bag"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["topics"][0]["name"] == "/tactile/thumb/taxels" and d["message_count"] == 12
    assert dexgrip(["bag", "info", str(tmp_path / "bag")]) == 0
    text = capsys.readouterr().out
    assert "Storage id:        mcap" in text and "Messages:          12" in text
    assert ("Topic information: Topic: /tactile/thumb/taxels | Type: "
            f"{TAXELS} | Count: 12 | Serialization Format: cdr") in text
    assert "Duration:          0.110000000s" in text


def test_plot_series_from_taxel_sums(tmp_path, capsys):
    from dexgrip_ros.bags.plot import frame_at, lift_series

    write_bag(tmp_path / "bag", n=20)
    f = lift_series(tmp_path / "bag")["forces"]["thumb"]
    assert f["grip"].tolist() == [0.5 * k + 1.0 for k in range(20)]
    assert f["load"] == pytest.approx([0.1 * 5**0.5] * 20, rel=1e-6)  # |(0.1, 0.2)| N
    assert f["t"][3] == pytest.approx(1.03)   # header stamps, not receive times
    series = lift_series(tmp_path / "bag")
    assert frame_at(series, "thumb", 0.07).tolist() == [[0.5 * 7, 1.0]]  # [row][col]
    png = tmp_path / "out" / "lift.png"
    assert dexgrip(["plot", str(tmp_path / "bag"), "-o", str(png), "--json",
                    "--at", "0.0,0.1"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert png.stat().st_size > 10_000 and d["digits"] == ["thumb"]
    assert d["peak_grip_n"]["thumb"] == pytest.approx(10.5)
    _fails(["plot", str(tmp_path / "bag"), "-o", str(png), "--at", "5"], capsys,
           "outside the recorded")


def test_sample_bag_reads_back():
    bag = Path(__file__).resolve().parents[3] / "bags" / "scripted_lift"
    msgs = rosbags_messages(bag)
    for d in ("thumb", "finger"):
        assert [m.tick for m in msgs[f"/tactile/{d}/taxels"]] == list(range(250))
        assert len(msgs[f"/tactile/{d}/spikes"]) == 250
    # one percept per scene (the node's start scene, then the lift's reset), latched
    assert len(msgs["/vision/percept"]) == len(msgs["/sim/scene_reset"]) >= 1
    assert msgs["/vision/percept"][-1].material == "plastic"
    assert len(msgs["/sim/ground_truth/object"]) == 250


def test_replay_window_and_schedule():
    from dexgrip_ros.bags.replay import schedule, window

    assert window(1_000_000_000, 3_000_000_000, 0.5, 1.0) == (1_500_000_000, 2_500_000_000)
    assert window(1_000_000_000, 3_000_000_000, 1.5, 10.0) == (2_500_000_000, 3_000_000_000)
    assert window(1_000_000_000, 3_000_000_000, 0.0, None) == (1_000_000_000, 3_000_000_000)
    with pytest.raises(UserError, match="past the bag's end"):
        window(1_000_000_000, 3_000_000_000, 2.5, None)
    assert schedule([1_000_000_000, 1_500_000_000, 2_000_000_000], 1_000_000_000, 2.0) == [
        0.0, 0.25, 0.5]


# -- damaged chunks: the readers stop in one line ---------------------------------------------
# byte 1191858 of the sample: its chunk no longer decompresses (zstandard.ZstdError);
# a third of the way in, 0xff: it decompresses, only its CRC tells
@pytest.mark.parametrize("flip", [(1191858, 0x01), (1 / 3, 0xFF)], ids=["zstd-error", "crc-only"])
def test_reading_commands_on_a_damaged_chunk_fail_in_one_line(tmp_path, capsys, flip):
    at, x = flip
    bag = _damaged_sample(tmp_path, at=at, flip=x)
    _fails(["replay", str(bag)], capsys, "is damaged")
    _fails(["plot", str(bag), "-o", str(tmp_path / "lift.png")], capsys, "is damaged")
    assert not (tmp_path / "lift.png").exists()
    out = tmp_path / "filtered"
    for _ in range(2):  # nothing half-written is left behind: a re-run says the same
        _fails(["bag", "filter", str(bag), str(out)], capsys, "is damaged")
        assert not out.exists()
    made = tmp_path / "made"  # an empty directory given as output stays, empty
    made.mkdir()
    _fails(["bag", "filter", str(bag), str(made)], capsys, "is damaged")
    assert made.is_dir() and not any(made.iterdir())


def test_damaged_records_inside_a_chunk_are_read_errors(tmp_path):
    # a chunk without CRC (uncompressed, CRC field 0) whose records' lengths are damaged
    # (the top bit flipped: OverflowError inside mcap), or any byte of a message record
    import struct

    write_bag(tmp_path / "b", n=4, compression="none", chunk_size=1 << 20)
    mcap = tmp_path / "b" / "b_0.mcap"
    data = bytearray(mcap.read_bytes())
    with open_bag(tmp_path / "b") as b:
        (c,) = b.summary.chunk_indexes
    start = c.chunk_start_offset
    data[start + 9 + 24:start + 9 + 28] = bytes(4)     # uncompressed_crc = 0: not checked
    records = start + 9 + 8 + 8 + 8 + 4 + 4 + 0 + 8    # past the chunk's fixed fields
    offsets, at = [], records
    while at < start + c.chunk_length:                 # each inner record: opcode, length
        (length,) = struct.unpack_from("<Q", data, at + 1)
        offsets.append((data[at], at))
        at += 9 + length
    flips = [at + 8 for _op, at in offsets]            # the top byte of every length
    flips += [i for op, at in offsets if op == 5 for i in range(at, at + 30)]  # messages
    failed = 0
    for i in flips:
        d = bytearray(data)
        d[i] ^= 0x80
        mcap.write_bytes(bytes(d))
        try:
            with open_bag(tmp_path / "b") as b:
                list(b.messages())
        except UserError:
            failed += 1
    assert failed >= len(offsets)


@pytest.mark.parametrize("offset", [4, 12], ids=["RuntimeError", "MemoryError"])
def test_a_damaged_lz4_chunk_is_a_read_error(tmp_path, offset):
    # lz4.frame raises RuntimeError on a frame that does not decode, MemoryError on a
    # header whose content size came out huge
    write_bag(tmp_path / "b", n=30, compression="lz4", chunk_size=1 << 20)
    mcap = tmp_path / "b" / "b_0.mcap"
    data = bytearray(mcap.read_bytes())
    with open_bag(tmp_path / "b") as b:
        (c,) = b.summary.chunk_indexes
    # the chunk's compressed data start after opcode, length, 32 bytes of fixed fields,
    # "lz4" (length-prefixed) and the data length: bytes of the lz4 frame's header
    data[c.chunk_start_offset + 9 + 32 + 4 + 3 + 8 + offset] ^= 0xFF
    mcap.write_bytes(bytes(data))
    with pytest.raises(UserError, match="is damaged"), open_bag(tmp_path / "b") as b:
        list(b.messages())


# -- the command line ---------------------------------------------------------------------------
def test_repeated_list_options_add_up():
    from dexgrip_ros.cli import build_parser

    parse = build_parser().parse_args
    a = parse(["record", "-o", "r", "--exclude", "/rosout", "--exclude", "/x", "/y",
               "--topics", "/a", "--topics", "/b"])
    assert a.exclude == ["/rosout", "/x", "/y"] and a.topics == ["/a", "/b"]
    a = parse(["bag", "filter", "in", "out", "--exclude", "/a", "--exclude", "/b",
               "--topics", "/c", "--topics", "/d"])
    assert a.exclude == ["/a", "/b"] and a.topics == ["/c", "/d"]
    a = parse(["replay", "bag", "--topics", "/a", "--topics", "/b", "--remap", "/a:=/x",
               "--remap", "/b:=/y"])
    assert a.topics == ["/a", "/b"] and a.remap == ["/a:=/x", "/b:=/y"]
    a = parse(["bag", "filter", "in", "out"])  # unset: every topic, nothing excluded
    assert not a.topics and not a.exclude
    assert parse(["record"]).exclude is None and parse(["replay", "b"]).remap is None


def test_metadata_file_list_must_be_file_names(tmp_path, capsys):
    write_bag(tmp_path / "bag", n=3)
    meta = tmp_path / "bag" / "metadata.yaml"
    doc = yaml.safe_load(meta.read_text())
    for bad in (5, "bag_0.mcap", [5], [None], {"a": 1}):
        doc["rosbag2_bagfile_information"]["relative_file_paths"] = bad
        meta.write_text(yaml.safe_dump(doc))
        _fails(["bag", "info", str(tmp_path / "bag")], capsys,
               "relative_file_paths must be a list of file names")


def test_bench_record_keep_must_be_a_directory(tmp_path, capsys):
    (tmp_path / "afile").write_text("")
    _fails(["bench", "record", "--keep", str(tmp_path / "afile")], capsys,
           "cannot make that directory")


@pytest.mark.parametrize("bag", ["2026", "a #b/bag", "yes", "[x]", "{a: 1}", "1e3"])
def test_bench_record_passes_the_bag_path_as_a_string(bag):
    # what rcl makes of the recorder's -p argument: the path as given, a string
    import rclpy
    from rclpy.context import Context

    from dexgrip_ros.bags.bench import recorder_params

    context = Context()
    rclpy.init(context=context, args=["--ros-args", *recorder_params(Path(bag))])
    try:
        node = rclpy.create_node("bench_args_check", context=context,
                                 automatically_declare_parameters_from_overrides=True)
        assert node.get_parameter("output").value == bag
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_repair_of_randomly_damaged_bags_gives_a_readable_bag(tmp_path):
    # bit flips, cuts and overwritten stretches anywhere past the magic: repair either
    # refuses in one line or leaves a bag that reads, holding what it says it kept
    import random

    write_bag(tmp_path / "src", n=60, chunk_size=2048)
    src = (tmp_path / "src" / "src_0.mcap").read_bytes()
    rng = random.Random(1)
    for trial in range(60):
        d = bytearray(src)
        if trial % 3 == 0:
            for _ in range(rng.randint(1, 3)):
                d[rng.randrange(8, len(d))] ^= 1 << rng.randrange(8)
        elif trial % 3 == 1:
            d = d[:rng.randrange(9, len(d))]
        else:
            i, n = rng.randrange(8, len(d)), rng.randint(1, 40)
            d[i:i + n] = bytes(rng.randrange(256) for _ in range(n))
        bag = tmp_path / f"t{trial}"
        bag.mkdir()
        (bag / "t_0.mcap").write_bytes(bytes(d))
        try:
            result = repair(bag)
        except UserError:
            continue
        with open_bag(bag) as b:
            assert sum(1 for _ in b.messages()) == result["message_count"] <= 60


def test_a_chunk_too_short_for_its_fields_is_unreadable():
    import struct

    from dexgrip_ros.bags.repair import _decode_chunk

    # 40 bytes: the fixed fields, "zstd", and 4 of the data length's 8
    body = struct.pack("<QQQII", 0, 0, 10, 0, 4) + b"zstd" + bytes(4)
    assert _decode_chunk(body) is None and _decode_chunk(body[:20]) is None
