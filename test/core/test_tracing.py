"""Tick tracing (dexgrip_ros/tracing.py): off by default, stamps per stream, lifts cut by tick."""

import json
import os

import pytest

from dexgrip_ros.errors import UserError
from dexgrip_ros.tracing import ENV, FORMAT, Tracer, read_traces, split_runs


def test_off_without_the_environment_variable(monkeypatch, tmp_path):
    monkeypatch.delenv(ENV, raising=False)
    tr = Tracer("sim_node")
    assert not tr.enabled
    tr.stamp("taxels/thumb", 0)
    assert tr.streams == {} and tr.flush() is None
    assert list(tmp_path.iterdir()) == []


def test_an_unusable_directory_is_one_line(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV, str(tmp_path / "missing"))
    with pytest.raises(UserError, match=f"^{ENV}=.*not a writable directory") as exc:
        Tracer("sim_node")
    assert "\n" not in str(exc.value)


def test_stamps_written_and_read_back_as_lifts(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV, str(tmp_path))
    tr = Tracer("controller_node")
    for tick in [0, 1, 2, 0, 1]:           # two lifts: the tick restarts at the reset
        tr.stamp("command", tick)
    tr.stamp("other", 5)
    path = tr.flush()
    assert path == tmp_path / f"controller_node-{os.getpid()}.json"
    doc = json.loads(path.read_text())
    assert doc["format"] == FORMAT and doc["node"] == "controller_node"
    stamps = [t for _, t in doc["streams"]["command"]]
    assert stamps == sorted(stamps)        # one monotonic clock
    traces = read_traces(tmp_path)
    assert set(traces) == {"controller_node/command", "controller_node/other"}
    runs = traces["controller_node/command"]
    assert [sorted(r) for r in runs] == [[0, 1, 2], [0, 1]]
    assert runs[0][0] == pytest.approx(stamps[0] * 1e-9)
    assert not list(tmp_path.glob("*.tmp"))


def test_split_runs_cuts_where_the_tick_stops_rising():
    assert split_runs([]) == []
    assert split_runs([(0, 1), (1, 2), (1, 3), (2, 4), (0, 5)]) == [
        {0: 1, 1: 2}, {1: 3, 2: 4}, {0: 5}]


@pytest.mark.parametrize("content, why", [
    ("{not json", "unreadable"),
    (json.dumps({"format": "other/1", "node": "x", "streams": {}}), "format 'other/1'"),
    (json.dumps({"format": FORMAT, "node": "x"}), "unreadable"),
    (json.dumps({"format": FORMAT, "node": "x", "streams": {"a": [["z", 1]]}}), "unreadable"),
])
def test_a_file_that_is_not_a_trace_is_one_line(tmp_path, content, why):
    (tmp_path / "x-1.json").write_text(content)
    with pytest.raises(UserError, match=f"trace file .*x-1.json: .*{why}") as exc:
        read_traces(tmp_path)
    assert "\n" not in str(exc.value)


def test_one_stream_in_two_files_is_refused(tmp_path):
    for pid in (1, 2):
        (tmp_path / f"sim_node-{pid}.json").write_text(json.dumps(
            {"format": FORMAT, "node": "sim_node", "streams": {"taxels/thumb": [[0, 1]]}}))
    with pytest.raises(UserError, match="also in another file"):
        read_traces(tmp_path)


def test_tracing_sets_a_fresh_directory_for_the_block_and_restores(monkeypatch):
    from dexgrip_ros.tracing import tracing

    monkeypatch.setenv(ENV, "/somewhere/else")
    with tracing() as tdir:
        assert tdir.is_dir() and os.environ[ENV] == str(tdir)
        tr = Tracer("sim_node")                # built inside: traces into it
        tr.stamp("taxels/thumb", 0)
        tr.flush()
        assert list(read_traces(tdir)) == ["sim_node/taxels/thumb"]
    assert not tdir.exists() and os.environ[ENV] == "/somewhere/else"
    monkeypatch.delenv(ENV)
    with tracing(False) as none:
        assert none is None and ENV not in os.environ
    assert ENV not in os.environ
    with pytest.raises(RuntimeError), tracing():
        raise RuntimeError("a failing block")
    assert ENV not in os.environ                # restored on the way out of an error too
