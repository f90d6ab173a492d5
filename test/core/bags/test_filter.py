"""dexgrip bag filter: a bag with some of another's topics, everything else kept as recorded."""

from pathlib import Path

from dexgrip_ros.bags.reader import info, open_bag
from dexgrip_ros.cli import main as dexgrip

SAMPLE = Path(__file__).resolve().parents[3] / "bags" / "scripted_lift"


def test_filter_keeps_the_chosen_topics_bytes_times_and_qos(tmp_path, capsys):
    out = tmp_path / "small"
    assert dexgrip(["bag", "filter", str(SAMPLE), str(out), "--exclude", "/tactile/*/taxels",
                    "/sim/ground_truth/*", "--json"]) == 0
    capsys.readouterr()
    src, dst = info(SAMPLE), info(out)
    kept = {t["name"] for t in dst["topics"]}
    assert "/tactile/thumb/spikes" in kept and "/grip/command" in kept
    assert not {n for n in kept if n.endswith("/taxels") or "ground_truth" in n}
    counts = {t["name"]: t["count"] for t in src["topics"]}
    assert all(t["count"] == counts[t["name"]] for t in dst["topics"])
    with open_bag(SAMPLE) as a, open_bag(out) as b:
        for topic in ("/tactile/finger/spikes", "/grip/command"):
            assert list(a.messages([topic])) == list(b.messages([topic]))   # bytes and times
            assert a.qos_profiles(topic) == b.qos_profiles(topic)
            assert a.type_hash(topic) == b.type_hash(topic)
    from rosbags.highlevel import AnyReader  # an independent reader decodes it
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([out], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        conn = next(c for c in reader.connections if c.topic == "/tactile/thumb/spikes")
        _, _, raw = next(reader.messages(connections=[conn]))
        assert reader.deserialize(raw, conn.msgtype).digit == "thumb"


def test_filter_refuses_an_empty_selection_and_an_existing_output(tmp_path, capsys):
    assert dexgrip(["bag", "filter", str(SAMPLE), str(tmp_path / "x"), "--topics", "/nope"]) == 2
    assert "no topic" in capsys.readouterr().err
    (tmp_path / "there").mkdir()
    (tmp_path / "there" / "keep.txt").write_text("mine")
    assert dexgrip(["bag", "filter", str(SAMPLE), str(tmp_path / "there")]) == 2
    assert "exists" in capsys.readouterr().err


def test_the_grip_lift_figure_bands_the_controllers_phases():
    from dexgrip_ros.bags.plot import phase_spans

    states = [(0.0, "approach"), (0.01, "approach"), (0.02, "preload"), (0.03, "preload"),
              (0.04, "load"), (0.05, "done")]
    assert phase_spans(states) == [("approach", 0.0, 0.02), ("preload", 0.02, 0.04),
                                   ("load", 0.04, 0.05), ("done", 0.05, 0.05)]
    assert phase_spans([]) == []
